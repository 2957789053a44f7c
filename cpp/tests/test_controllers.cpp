// ctest: fal/fhan/TD, GOB and LESO on a double integrator, force projection, every
// controller on the nominal plant, the safety of step(), and no allocation in step().
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>

#include "cartpush/adrc.hpp"
#include "cartpush/controllers.hpp"
#include "cartpush/force_projection.hpp"
#include "cartpush/local_plant.hpp"
#include "check.hpp"

// Counts every heap allocation in this process.
static std::atomic<long> g_allocations{0};
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace cartpush;

namespace {

constexpr double kDt = 1.0 / 3000.0;

void test_fal() {
  CHECK_NEAR(fal(0.25, 0.5, 0.5), 0.25 / std::sqrt(0.5), 1e-15);  // linear zone
  CHECK_NEAR(fal(-4.0, 0.5, 0.5), -2.0, 1e-15);                  // power zone
  CHECK_NEAR(fal(0.5, 0.5, 0.5), std::sqrt(0.5), 1e-15);          // continuous at delta
  CHECK_NEAR(fal(0.3, 1.0, 0.5), 0.3, 1e-15);                    // sigma = 1 is linear
}

void test_td_reaches_a_step_without_overshoot() {
  TrackingDifferentiator td;
  td.r = 20.0;
  td.reset(0.0);
  double peak = 0.0, t_reach = -1.0;
  for (int k = 0; k < 3 * 3000; ++k) {
    td.step(0.5, kDt);
    peak = std::max(peak, td.z1);
    if (t_reach < 0 && std::abs(td.z1 - 0.5) < 1e-9 && std::abs(td.z2) < 1e-9) t_reach = k * kDt;
  }
  std::printf("TD: reached the 0.5 step at t = %.3f s (time-optimal 2 sqrt(0.5/20) = %.3f s), peak %.12f\n", t_reach,
              2 * std::sqrt(0.5 / 20.0), peak);
  CHECK(t_reach > 0.0 && t_reach < 0.40);  // finite time, near the bang-bang optimum 0.316 s
  CHECK(peak <= 0.5 + td.r * kDt * kDt);   // no overshoot beyond one step's acceleration quantum r h^2
  CHECK_NEAR(td.z1, 0.5, 1e-12);
}

// Double integrator z'' = b_true u + d(t) with the observer given a wrong b, and a PD law
// with disturbance feed-forward closing the loop. Returns the worst relative error of the
// estimate of the total disturbance xi = d + (b_true - b) u after `settle` seconds.
template <class Disturbance>
double observer_error(bool geometric, Disturbance d, double settle, double duration) {
  ExtendedStateObserver o;
  o.geometric = geometric;
  if (!geometric) o.sigma1 = o.sigma2 = o.sigma3 = 1.0;
  o.b = 1.0;
  const double b_true = 1.4;  // 40 % more responsive than the model
  double z = 0.3, w = 0.0, u = 0.0, worst = 0.0;
  o.reset(z, w);
  for (int k = 0; k < static_cast<int>(duration / kDt); ++k) {
    const double t = k * kDt;
    // the estimate at time t against the total disturbance acting over the last step
    const double xi = d(t - kDt) + (b_true - o.b) * u;
    if (t > settle) worst = std::max(worst, std::abs(o.d_hat - xi) / std::abs(xi));
    u = (-9.0 * std::sin(z) - 6.0 * o.w_hat - o.xi()) / o.b;
    o.step(z, u, kDt);
    w += kDt * (b_true * u + d(t));
    z += kDt * w;
  }
  return worst;
}

void test_observers_find_the_disturbance() {
  auto constant = [](double) { return 1.5; };
  auto slow = [](double t) { return 2.0 + 0.5 * std::sin(2 * kPi * 0.02 * t); };
  for (bool geometric : {true, false}) {
    const double e_const = observer_error(geometric, constant, 5.0, 20.0);
    const double e_slow = observer_error(geometric, slow, 10.0, 60.0);
    std::printf("%s: worst relative error of xi_hat, constant %.4f, slowly varying %.4f\n",
                geometric ? "GOB" : "LESO", e_const, e_slow);
    CHECK(e_const < 0.05);
    CHECK(e_slow < 0.05);
  }
}

void test_geometric_error_and_wrap() {
  ExtendedStateObserver o;
  o.reset(0.2, 0.0);
  for (double dth : {-2.5, -0.7, 0.0, 0.4, 3.0}) CHECK_NEAR(o.error(0.2 + dth), std::sin(dth), 1e-15);
  // theta turning at 2 rad/s through +pi, measured wrapped to (-pi, pi].
  ExtendedStateObserver gob, leso;
  leso.geometric = false;
  leso.sigma1 = leso.sigma2 = leso.sigma3 = 1.0;
  const double w = 2.0;
  double theta = 2.5;
  gob.reset(theta, w);
  leso.reset(theta, w);
  double gob_worst = 0.0, leso_worst = 0.0, gob_xi = 0.0;
  for (int k = 0; k < 3000; ++k) {  // 1 s: crosses pi at t = 0.32 s
    gob.step(theta, 0.0, kDt);
    leso.step(theta, 0.0, kDt);
    theta = wrap_angle(theta + kDt * w);
    gob_worst = std::max(gob_worst, std::abs(wrap_angle(gob.z_hat - theta)));
    leso_worst = std::max(leso_worst, std::abs(leso.z_hat - theta));
    gob_xi = std::max(gob_xi, std::abs(gob.d_hat));
  }
  std::printf("wrap: GOB worst angle error %.2e rad, |xi| <= %.2e; linear ESO worst %.3f rad\n", gob_worst, gob_xi,
              leso_worst);
  CHECK(gob_worst < 1e-6);
  CHECK(gob_xi < 1e-6);
  CHECK(leso_worst > 1.0);  // the linear error sees the 2 pi jump
}

void test_force_projection(const DualArmModel& model) {
  std::srand(3);
  auto r = [] { return std::rand() / double(RAND_MAX) - 0.5; };
  for (int n = 0; n < 50; ++n) {
    const Psi psi(0.6 * r(), 0.8 * r(), 0.45 + 0.1 * r(), 0.4);
    Vector6d q;
    if (!psi_to_q(model, psi, -1, 1, q).ok()) continue;
    const Eigen::Matrix3d jl = model.arm(Side::kLeft).jacobian(q.head<3>());
    const Eigen::Matrix3d jr = model.arm(Side::kRight).jacobian(q.tail<3>());
    const Eigen::Matrix3d vl = virtual_jacobian(psi, Side::kLeft), vr = virtual_jacobian(psi, Side::kRight);
    const Eigen::Vector3d tau_theta(r(), r(), r()), dz(r(), r(), r());
    Vector6d dq;  // joint rates consistent with dz at fixed L
    dq.head<3>() = jl.inverse() * vl * dz;
    dq.tail<3>() = jr.inverse() * vr * dz;
    for (double eta : {0.5, 0.0, 1.0, 0.3}) {
      const Vector6d tau = project_force(tau_theta, eta, jl, jr, vl, vr);
      CHECK_NEAR(tau.dot(dq), tau_theta.dot(dz), 1e-12);  // virtual work
      CHECK_NEAR(tau.head<3>().dot(dq.head<3>()), eta * tau_theta.dot(dz), 1e-12);
      if (eta == 0.0) CHECK(tau.head<3>().norm() == 0.0);
      if (eta == 1.0) CHECK(tau.tail<3>().norm() == 0.0);
    }
  }
}

// Closed loop on the nominal plant for `seconds`; returns the final |z - z_d| (inf on failure).
double regulate(Controller& c, LocalPlant& plant, const Reference& ref, const Eigen::Vector3d& d, double seconds) {
  c.reset(plant.measurement());
  for (int k = 0; k < static_cast<int>(seconds / kDt); ++k) {
    const Vector6d& tau = c.step(plant.measurement(), ref, kDt);
    if (!plant.step(tau, d, kDt)) return INFINITY;
  }
  Eigen::Vector3d e = plant.z() - ref.z;
  e[0] = wrap_angle(e[0]), e[1] = wrap_angle(e[1]);
  return e.norm();
}

void test_every_controller_regulates(const DualArmModel& model) {
  const Eigen::Vector3d inertia(10.0, 5.0, 20.0), damping(2.0, 1.0, 5.0);
  Reference ref;
  ref.z = Eigen::Vector3d(0.0, 0.0, 0.45);
  for (const std::string& name : controller_names()) {
    auto c = make_controller(name, model);
    LocalPlant plant(model, inertia, damping, 0.4);
    CHECK(plant.reset(Eigen::Vector3d(0.25, -0.2, 0.5)));
    // 10 s: DPD's outer integral loop is slow by design (the lag the paper reports)
    const double err = regulate(*c, plant, ref, Eigen::Vector3d::Zero(), 10.0);
    std::printf("%-5s regulates the nominal plant: |z - z_d| = %.2e after 10 s\n", name.c_str(), err);
    CHECK(err < 5e-3);
    CHECK(c->nonfinite_count() == 0 && c->invalid_state_count() == 0);
  }
  // With a constant disturbance only the observer-based controllers remove the offset.
  const Eigen::Vector3d d(0.8, -0.5, 0.3);
  double err_gob, err_pd;
  {
    auto c = make_controller("gob", model);
    LocalPlant plant(model, inertia, damping, 0.4);
    plant.reset(Eigen::Vector3d(0.0, 0.0, 0.45));
    err_gob = regulate(*c, plant, ref, d, 8.0);
  }
  {
    auto c = make_controller("pd", model);
    LocalPlant plant(model, inertia, damping, 0.4);
    plant.reset(Eigen::Vector3d(0.0, 0.0, 0.45));
    err_pd = regulate(*c, plant, ref, d, 8.0);
  }
  std::printf("constant disturbance: |e| gob %.2e, pd %.2e\n", err_gob, err_pd);
  CHECK(err_gob < 2e-3);
  CHECK(err_pd > 10 * err_gob);
}

void test_step_safety(const DualArmModel& model) {
  auto c = make_controller("gob", model);
  LocalPlant plant(model, Eigen::Vector3d(10, 5, 20), Eigen::Vector3d(2, 1, 5), 0.4);
  plant.reset(Eigen::Vector3d(0.3, 0.0, 0.45));
  c->reset(plant.measurement());
  Reference ref;
  ref.z = Eigen::Vector3d(0.0, 0.0, 0.45);
  const Vector6d good = c->step(plant.measurement(), ref, kDt);
  Measurement bad = plant.measurement();
  bad.q[2] = NAN;
  CHECK(c->step(bad, ref, kDt) == good);  // last safe command held
  Reference bad_ref = ref;
  bad_ref.z[0] = INFINITY;
  CHECK(c->step(plant.measurement(), bad_ref, kDt) == good);
  CHECK(c->step(plant.measurement(), ref, -1.0) == good);
  CHECK(c->nonfinite_count() == 3);
  Measurement outside = plant.measurement();
  outside.q[1] = 3.0;  // beyond the elbow limit
  CHECK(c->step(outside, ref, kDt) == good);
  CHECK(c->invalid_state_count() == 1);
  // saturation is last: a huge gain gives commands exactly at the torque limits
  auto pd = make_controller("pd", model, {{"kp", 1e6}});
  pd->reset(plant.measurement());
  const Vector6d tau = pd->step(plant.measurement(), ref, kDt);
  CHECK((tau.cwiseAbs() - model.effort_limit()).cwiseAbs().maxCoeff() < 1e-12);
}

void test_parameters_validated(const DualArmModel& model) {
  auto expect_error = [&](const std::string& name, const ParameterList& p, const std::string& msg) {
    std::string got;
    try {
      make_controller(name, model, p);
    } catch (const std::invalid_argument& e) {
      got = e.what();
    }
    if (got != msg) std::printf("  expected \"%s\", got \"%s\"\n", msg.c_str(), got.c_str());
    CHECK(got == msg);
  };
  expect_error("gob", {{"l1", -1.0}}, "gob parameter l1 must be positive");
  expect_error("gob", {{"xi_min", 4.0}}, "gob parameter xi_min must be below xi_max");
  expect_error("pd", {{"kp", NAN}}, "pd parameter kp must be finite");
  expect_error("pd", {{"eta", 1.5}}, "pd parameter eta must be in [0, 1]");
  expect_error("mrac", {{"gain", 1.0}}, "unknown parameter 'gain' for controller 'mrac'");
  expect_error("lqr", {}, "unknown controller 'lqr' (choose from gob, leso, pd, pd+l, dpd, mrac)");
}

void test_step_does_not_allocate(const DualArmModel& model) {
  for (const std::string& name : controller_names()) {
    auto c = make_controller(name, model);
    LocalPlant plant(model, Eigen::Vector3d(10, 5, 20), Eigen::Vector3d(2, 1, 5), 0.4);
    plant.reset(Eigen::Vector3d(0.2, 0.1, 0.45));
    c->reset(plant.measurement());
    Reference ref;
    ref.z = Eigen::Vector3d(-0.2, 0.0, 0.5);
    const long before = g_allocations.load();
    for (int k = 0; k < 3000; ++k) plant.step(c->step(plant.measurement(), ref, kDt), Eigen::Vector3d::Zero(), kDt);
    const long n = g_allocations.load() - before;
    if (n) std::printf("%s: %ld allocations in 3000 steps\n", name.c_str(), n);
    CHECK(n == 0);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::printf("usage: test_controllers ROBOT.urdf\n");
    return 2;
  }
  const DualArmModel model(argv[1]);
  test_fal();
  test_td_reaches_a_step_without_overshoot();
  test_observers_find_the_disturbance();
  test_geometric_error_and_wrap();
  test_force_projection(model);
  test_every_controller_regulates(model);
  test_step_safety(model);
  test_parameters_validated(model);
  test_step_does_not_allocate(model);
  return cartpush::test::finish("test_controllers");
}
