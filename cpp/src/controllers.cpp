#include "cartpush/controllers.hpp"

#include <cmath>
#include <stdexcept>

#include "cartpush/force_projection.hpp"

namespace cartpush {

namespace {

template <class Derived>
bool all_finite(const Eigen::MatrixBase<Derived>& v) {
  return v.allFinite();
}

// Shortest equivalent of `target` relative to `from` for angles.
double near_angle(double target, double from) { return from + wrap_angle(target - from); }

}  // namespace

// ---------------------------------------------------------------- Controller

Controller::Controller(const DualArmModel& model, std::string name)
    : model_(model), data_(model), name_(std::move(name)) {
  expose("eta", &eta_, Sign::kNonNegative);
}

void Controller::expose(const char* name, double* field, Sign sign, ParameterRange tune) {
  table_.push_back({name, field, sign, tune});
}

std::vector<TunableRange> Controller::tunable() const {
  std::vector<TunableRange> out;
  for (const Entry& e : table_)
    if (e.tune.hi > e.tune.lo) out.push_back({e.name, e.tune.lo, e.tune.hi});
  return out;
}

void Controller::validate() const {
  for (const Entry& e : table_) {
    if (!std::isfinite(*e.field)) throw std::invalid_argument(name_ + " parameter " + e.name + " must be finite");
    if (e.sign == Sign::kPositive && !(*e.field > 0.0)) {
      throw std::invalid_argument(name_ + " parameter " + e.name + " must be positive");
    }
    if (e.sign == Sign::kNonNegative && !(*e.field >= 0.0)) {
      throw std::invalid_argument(name_ + " parameter " + e.name + " must not be negative");
    }
  }
  if (!(eta_ >= 0.0 && eta_ <= 1.0)) throw std::invalid_argument(name_ + " parameter eta must be in [0, 1]");
}

void Controller::set_parameters(const ParameterList& overrides) {
  for (const auto& [key, value] : overrides) {
    bool found = false;
    for (Entry& e : table_) {
      if (e.name == key) {
        *e.field = value;
        found = true;
      }
    }
    if (!found) throw std::invalid_argument("unknown parameter '" + key + "' for controller '" + name_ + "'");
  }
  validate();
}

ParameterList Controller::parameters() const {
  ParameterList out;
  for (const Entry& e : table_) out.emplace_back(e.name, *e.field);
  return out;
}

const Vector6d& Controller::step(const Measurement& m, const Reference& ref, double dt, bool observe_command) {
  if (!all_finite(m.q) || !all_finite(m.dq) || !all_finite(ref.z) || !std::isfinite(ref.grasp_width) ||
      !std::isfinite(dt) || !(dt > 0.0)) {
    ++nonfinite_;
    return command_;  // the last safe command stays in place
  }
  compute_local_state(model_, data_, m.q, m.dq, local_);
  if (!local_.valid) {
    ++invalid_state_;
    return command_;
  }
  Vector6d tau;
  compute(m, ref, dt, tau);
  last_ref_ = ref;
  if (!all_finite(tau)) {
    ++nonfinite_;
  } else {
    // Saturation last: the motors' torque limits from the URDF.
    command_ = tau.cwiseMax(-model_.effort_limit()).cwiseMin(model_.effort_limit());
    impedance_.tau_ff = tau - pd_torque_;  // the motor adds its PD back, then saturates
  }
  if (observe_command) applied(command_, dt);
  return command_;
}

void Controller::observe(const Vector6d& applied_torque, double dt) {
  if (!local_.valid) return;  // step() found q out of its limits and counted it already
  if (!all_finite(applied_torque) || !std::isfinite(dt) || !(dt > 0.0)) {
    ++nonfinite_;
    return;
  }
  applied(applied_torque, dt);
}

void Controller::reset(const Measurement& m) {
  command_.setZero();
  pd_torque_.setZero();
  impedance_ = Impedance{};
  impedance_.q_d = m.q;
  q_target_ = m.q;
  nonfinite_ = invalid_state_ = unreachable_ref_ = 0;
  compute_local_state(model_, data_, m.q, m.dq, local_);
  if (local_.valid) {
    last_ref_.z = local_.psi.head<3>();
    last_ref_.grasp_width = local_.psi[3];
  }
  reset_state(m);
}

Vector6d Controller::joint_pd(const Measurement& m, const Eigen::Vector3d& z_d, const Eigen::Vector3d& dz_d,
                              double grasp_width, double kp, double kd) {
  Vector6d q_d;
  const Psi psi_d(z_d[0], z_d[1], z_d[2], grasp_width);
  if (psi_to_q(model_, psi_d, elbow_left_, elbow_right_, q_d).ok()) {
    q_target_ = q_d;
  } else {
    ++unreachable_ref_;
  }
  // dq_d = J^-1 Jv dz_d per arm (the grippers' velocity that moves z at dz_d).
  Vector6d dq_d;
  dq_d.head<3>() = local_.j_left.partialPivLu().solve(local_.jv_left * dz_d);
  dq_d.tail<3>() = local_.j_right.partialPivLu().solve(local_.jv_right * dz_d);
  Vector6d err;
  for (int i = 0; i < 6; ++i) err[i] = wrap_angle(q_target_[i] - m.q[i]);
  pd_torque_ = kp * err + kd * (dq_d - m.dq);
  impedance_.q_d = q_target_, impedance_.dq_d = dq_d, impedance_.kp = kp, impedance_.kd = kd;
  return pd_torque_;
}

Eigen::Vector3d Controller::local_force(const Vector6d& tau) const {
  return local_.jv_left.transpose() * local_.j_left.transpose().partialPivLu().solve(tau.head<3>()) +
         local_.jv_right.transpose() * local_.j_right.transpose().partialPivLu().solve(tau.tail<3>());
}

Vector6d Controller::project(const Eigen::Vector3d& tau_theta) const {
  return project_force(tau_theta, eta_, local_.j_left, local_.j_right, local_.jv_left, local_.jv_right);
}

// ---------------------------------------------------------------- ours: TD + GOB/LESO + fal feedback

namespace {

class DisturbanceRejection final : public Controller {
 public:
  DisturbanceRejection(const DualArmModel& model, bool geometric, const ParameterList& overrides)
      : Controller(model, geometric ? "gob" : "leso"), geometric_(geometric) {
    expose("td_r_theta", &td_r_theta_, Sign::kPositive, {10.0, 160.0});
    expose("td_r_radius", &td_r_radius_, Sign::kPositive);
    expose("l1", &l1_, Sign::kPositive, {3.0, 48.0});
    expose("l2", &l2_, Sign::kPositive, {12.0, 192.0});
    expose("l3", &l3_, Sign::kPositive, {15.0, 240.0});
    expose("sigma1", &sigma1_, Sign::kPositive);
    expose("delta1", &delta1_, Sign::kPositive);
    expose("sigma2", &sigma2_, Sign::kPositive);
    expose("delta2", &delta2_, Sign::kPositive);
    expose("sigma3", &sigma3_, Sign::kPositive);
    expose("delta3", &delta3_, Sign::kPositive);
    expose("xi_min", &xi_min_, Sign::kAny);
    expose("xi_max", &xi_max_, Sign::kAny);
    expose("leso_bandwidth_radius", &leso_bw_radius_, Sign::kPositive);
    expose("b_theta1", &b_[0], Sign::kPositive, {0.025, 0.4});
    expose("b_theta2", &b_[1], Sign::kPositive);
    expose("b_radius", &b_[2], Sign::kPositive);
    expose("beta1_theta", &beta1_theta_, Sign::kPositive, {2.0, 32.0});
    expose("beta2_theta", &beta2_theta_, Sign::kPositive, {1.0, 16.0});
    expose("beta1_radius", &beta1_radius_, Sign::kPositive);
    expose("beta2_radius", &beta2_radius_, Sign::kPositive);
    expose("fb_sigma1", &fb_sigma1_, Sign::kPositive);
    expose("fb_delta1", &fb_delta1_, Sign::kPositive);
    expose("fb_sigma2", &fb_sigma2_, Sign::kPositive);
    expose("fb_delta2", &fb_delta2_, Sign::kPositive);
    expose("kp_joint", &kp_joint_, Sign::kNonNegative, {0.5, 8.0});
    expose("kd_joint", &kd_joint_, Sign::kNonNegative, {0.075, 1.2});
    set_parameters(overrides);
    if (!(xi_min_ < xi_max_)) throw std::invalid_argument(name() + " parameter xi_min must be below xi_max");
    configure();
  }

  Eigen::Vector3d disturbance_estimate() const override {
    return {observer_[0].xi(), observer_[1].xi(), observer_[2].xi()};
  }
  Eigen::Vector3d shaped_reference() const override { return {td_[0].z1, td_[1].z1, td_[2].z1}; }

 private:
  void configure() {
    for (int i = 0; i < 3; ++i) {
      ExtendedStateObserver& o = observer_[i];
      const bool angle = i < 2;
      o.geometric = angle && geometric_;
      o.b = b_[i];
      o.xi_min = xi_min_;
      o.xi_max = xi_max_;
      if (angle) {
        o.l1 = l1_, o.l2 = l2_, o.l3 = l3_;
        // The GOB uses the paper's fal shaping; the LESO is the linear observer (sigma = 1).
        o.sigma1 = geometric_ ? sigma1_ : 1.0, o.delta1 = delta1_;
        o.sigma2 = geometric_ ? sigma2_ : 1.0, o.delta2 = delta2_;
        o.sigma3 = geometric_ ? sigma3_ : 1.0, o.delta3 = delta3_;
      } else {
        // R: linear ESO with its poles at -leso_bandwidth_radius (l = 3w, 3w^2, w^3).
        const double w = leso_bw_radius_;
        o.l1 = 3 * w, o.l2 = 3 * w * w, o.l3 = w * w * w;
        o.sigma1 = o.sigma2 = o.sigma3 = 1.0;
      }
      td_[i].r = angle ? td_r_theta_ : td_r_radius_;
    }
  }

  void reset_state(const Measurement&) override {
    for (int i = 0; i < 3; ++i) {
      td_[i].reset(local_.psi[i]);
      observer_[i].reset(local_.psi[i], local_.dz[i]);
    }
    tau_theta_.setZero();
  }

  void compute(const Measurement& m, const Reference& ref, double dt, Vector6d& tau) override {
    const Eigen::Vector3d z = local_.psi.head<3>();
    Eigen::Vector3d u_z;
    for (int i = 0; i < 3; ++i) {
      const bool angle = i < 2;
      td_[i].step(angle ? near_angle(ref.z[i], td_[i].z1) : ref.z[i], dt);
      double e, de;
      if (angle) {  // geometric error and its rate, sin(theta_bar_d - theta)
        const double diff = td_[i].z1 - z[i];
        e = std::sin(diff);
        de = std::cos(diff) * (td_[i].z2 - local_.dz[i]);
      } else {
        e = td_[i].z1 - z[i];
        de = td_[i].z2 - local_.dz[i];
      }
      const double beta1 = angle ? beta1_theta_ : beta1_radius_;
      const double beta2 = angle ? beta2_theta_ : beta2_radius_;
      u_z[i] = beta1 * fal(e, fb_sigma1_, fb_delta1_) + beta2 * fal(de, fb_sigma2_, fb_delta2_);
      tau_theta_[i] = (u_z[i] - observer_[i].xi()) / b_[i];
    }
    const Eigen::Vector3d z_bar(td_[0].z1, td_[1].z1, td_[2].z1);
    const Eigen::Vector3d dz_bar(td_[0].z2, td_[1].z2, td_[2].z2);
    tau = project(tau_theta_) + joint_pd(m, z_bar, dz_bar, ref.grasp_width, kp_joint_, kd_joint_);
  }

  // The observers see the generalized force of the whole command that was sent (joint PD
  // included, after saturation), so saturation does not wind the disturbance estimate up.
  void applied(const Vector6d& command, double dt) override {
    const Eigen::Vector3d f = local_force(command);
    for (int i = 0; i < 3; ++i) observer_[i].step(local_.psi[i], f[i], dt);
  }

  bool geometric_;
  // Paper values (Sec. "Adaptive Control Experiments") for the observer. TD speed, b and the
  // feedback gains are ours: chosen on the MuJoCo robot with the 120 Hz CAN hold (b_theta2 =
  // 0.2 let the wrists chatter at the hold's Nyquist rate), then fixed for every payload.
  double td_r_theta_ = 40.0, td_r_radius_ = 5.0;
  double l1_ = 12.0, l2_ = 48.0, l3_ = 60.0;
  double sigma1_ = 0.2, delta1_ = 0.5, sigma2_ = 0.2, delta2_ = 0.5, sigma3_ = 0.5, delta3_ = 0.7;
  double xi_min_ = -3.0, xi_max_ = 3.0;
  double leso_bw_radius_ = 20.0;
  Eigen::Vector3d b_ = Eigen::Vector3d(0.1, 0.3, 0.05);
  double beta1_theta_ = 8.0, beta2_theta_ = 4.0, beta1_radius_ = 4.0, beta2_radius_ = 4.0;
  double fb_sigma1_ = 0.5, fb_delta1_ = 0.1, fb_sigma2_ = 0.8, fb_delta2_ = 0.1;
  double kp_joint_ = 2.0, kd_joint_ = 0.3;

  TrackingDifferentiator td_[3];
  ExtendedStateObserver observer_[3];
  Eigen::Vector3d tau_theta_ = Eigen::Vector3d::Zero();
};

// ---------------------------------------------------------------- PD

class JointPD final : public Controller {
 public:
  JointPD(const DualArmModel& model, const ParameterList& overrides) : Controller(model, "pd") {
    expose("kp", &kp_, Sign::kPositive, {3.75, 60.0});
    expose("kd", &kd_, Sign::kNonNegative, {1.4, 22.0});
    set_parameters(overrides);
  }

 private:
  void reset_state(const Measurement&) override {}
  void compute(const Measurement& m, const Reference& ref, double, Vector6d& tau) override {
    tau = joint_pd(m, ref.z, Eigen::Vector3d::Zero(), ref.grasp_width, kp_, kd_);
  }
  double kp_ = 15.0, kd_ = std::sqrt(30.0);  // K_d = sqrt(2 M K_p), M = 1
};

// ---------------------------------------------------------------- PD+L

// Constant-velocity Kalman filter of one local coordinate: the velocity estimate of PD+L.
struct VelocityFilter {
  double q = 50.0;     // process noise (acceleration) spectral density
  double r = 1e-6;     // measurement variance
  double x = 0.0, v = 0.0;
  Eigen::Matrix2d p = Eigen::Matrix2d::Identity();
  bool angle = false;

  void reset(double z) { x = z, v = 0.0, p = Eigen::Matrix2d::Identity() * 1e-2; }
  void step(double z, double dt) {
    x += dt * v;  // predict
    Eigen::Matrix2d f;
    f << 1.0, dt, 0.0, 1.0;
    Eigen::Matrix2d qd;
    qd << dt * dt * dt / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt;
    p = f * p * f.transpose() + q * qd;
    const double innov = angle ? wrap_angle(z - x) : z - x;  // update
    const double s = p(0, 0) + r;
    const Eigen::Vector2d k = p.col(0) / s;
    x += k[0] * innov;
    v += k[1] * innov;
    p -= k * p.row(0);
  }
};

class JointPDLocal final : public Controller {
 public:
  JointPDLocal(const DualArmModel& model, const ParameterList& overrides) : Controller(model, "pd+l") {
    expose("kp_joint", &kp_joint_, Sign::kPositive, {1.25, 20.0});
    expose("kd_joint", &kd_joint_, Sign::kNonNegative, {0.8, 12.6});
    expose("kp_local", &kp_local_, Sign::kPositive, {5.0, 80.0});
    expose("kd_local", &kd_local_, Sign::kNonNegative, {1.6, 25.0});
    expose("filter_q", &filter_q_, Sign::kPositive);
    expose("filter_r", &filter_r_, Sign::kPositive);
    set_parameters(overrides);
    for (int i = 0; i < 3; ++i) filter_[i].q = filter_q_, filter_[i].r = filter_r_, filter_[i].angle = i < 2;
  }

 private:
  void reset_state(const Measurement&) override {
    for (int i = 0; i < 3; ++i) filter_[i].reset(local_.psi[i]);
  }
  void compute(const Measurement& m, const Reference& ref, double dt, Vector6d& tau) override {
    Eigen::Vector3d tau_theta;
    for (int i = 0; i < 3; ++i) {
      filter_[i].step(local_.psi[i], dt);
      const double e = i < 2 ? std::sin(ref.z[i] - local_.psi[i]) : ref.z[i] - local_.psi[i];
      tau_theta[i] = kp_local_ * e - kd_local_ * filter_[i].v;
    }
    tau = joint_pd(m, ref.z, Eigen::Vector3d::Zero(), ref.grasp_width, kp_joint_, kd_joint_) + project(tau_theta);
  }
  double kp_joint_ = 5.0, kd_joint_ = std::sqrt(10.0);
  double kp_local_ = 20.0, kd_local_ = 2.0 * std::sqrt(10.0);
  double filter_q_ = 50.0, filter_r_ = 1e-6;
  VelocityFilter filter_[3];
};

// ---------------------------------------------------------------- DPD

class DualLoopPD final : public Controller {
 public:
  DualLoopPD(const DualArmModel& model, const ParameterList& overrides) : Controller(model, "dpd") {
    expose("ki_local", &ki_, Sign::kPositive, {0.25, 4.0});
    expose("max_offset", &max_offset_, Sign::kPositive, {0.1, 0.6});
    expose("kp_joint", &kp_joint_, Sign::kPositive, {3.75, 60.0});
    expose("kd_joint", &kd_joint_, Sign::kNonNegative, {1.4, 22.0});
    set_parameters(overrides);
  }
  Eigen::Vector3d shaped_reference() const override { return z_c_; }

 private:
  void reset_state(const Measurement&) override {
    z_c_ = local_.psi.head<3>();
    offset_.setZero();

  }
  void compute(const Measurement& m, const Reference& ref, double dt, Vector6d& tau) override {
    // Outer loop: the local-coordinate error moves the commanded local position
    // z_c = z_d + offset (integral action, bounded); inner loop: the joint PD tracks
    // q_d = Psi_s^-1(z_c). The outer loop removes steady offsets, at the cost of lag.
    Eigen::Vector3d err;
    for (int i = 0; i < 3; ++i) err[i] = i < 2 ? wrap_angle(ref.z[i] - local_.psi[i]) : ref.z[i] - local_.psi[i];
    const Eigen::Vector3d unbounded = offset_ + dt * ki_ * err;
    offset_ = unbounded.cwiseMax(-max_offset_).cwiseMin(max_offset_);
    // The rate target is the offset's own rate: zero on an axis where the bound holds the
    // offset (sending k_i err there would be a steady D-term torque bias).
    Eigen::Vector3d dz_c = ki_ * err;
    for (int i = 0; i < 3; ++i)
      if (offset_[i] != unbounded[i]) dz_c[i] = 0.0;
    z_c_ = ref.z + offset_;
    tau = joint_pd(m, z_c_, dz_c, ref.grasp_width, kp_joint_, kd_joint_);
  }
  double ki_ = 1.0, max_offset_ = 0.3;
  double kp_joint_ = 15.0, kd_joint_ = std::sqrt(30.0);
  Eigen::Vector3d z_c_ = Eigen::Vector3d::Zero(), offset_ = Eigen::Vector3d::Zero();
};

// ---------------------------------------------------------------- MRAC

class ModelReferenceAdaptive final : public Controller {
 public:
  ModelReferenceAdaptive(const DualArmModel& model, const ParameterList& overrides) : Controller(model, "mrac") {
    expose("a_m", &a_m_, Sign::kPositive, {1.25, 20.0});
    expose("b_m", &b_m_, Sign::kPositive, {6.25, 100.0});
    expose("gamma_z", &gamma_z_, Sign::kNonNegative, {1.25, 20.0});
    expose("gamma_r", &gamma_r_, Sign::kNonNegative, {1.25, 20.0});
    expose("gamma_bias", &gamma_bias_, Sign::kNonNegative, {5.0, 80.0});
    expose("leakage", &leakage_, Sign::kNonNegative);
    expose("lowpass_tau", &lowpass_tau_, Sign::kPositive);
    expose("b_nominal_theta", &b_nominal_[0], Sign::kPositive);
    expose("b_nominal_radius", &b_nominal_[1], Sign::kPositive);
    expose("kp_joint", &kp_joint_, Sign::kNonNegative, {0.5, 8.0});
    expose("kd_joint", &kd_joint_, Sign::kNonNegative, {0.075, 1.2});
    set_parameters(overrides);
    // P solves A_m^T P + P A_m = -I for A_m = [0 1; -a^2 -2a]; only its second column is used.
    const double k = a_m_ * a_m_, c = 2.0 * a_m_;
    p12_ = 1.0 / (2.0 * k);
    p22_ = (p12_ + 0.5) / c;
  }
  Eigen::Vector3d shaped_reference() const override { return z_m_; }

 private:
  void reset_state(const Measurement&) override {
    z_f_ = z_m_ = local_.psi.head<3>();
    dz_m_.setZero();
    for (int i = 0; i < 3; ++i) {
      const double b = b_nominal_[i < 2 ? 0 : 1];
      // Start at the matching gains of the nominal plant z'' = b u.
      k_z_[i] = Eigen::Vector2d(-a_m_ * a_m_ / b, -2.0 * a_m_ / b);
      k_r_[i] = b_m_ / b;
      bias_[i] = 0.0;
    }
  }
  void compute(const Measurement& m, const Reference& ref, double dt, Vector6d& tau) override {
    Eigen::Vector3d tau_theta;
    const double alpha = dt / (lowpass_tau_ + dt);
    for (int i = 0; i < 3; ++i) {
      const bool angle = i < 2;
      const double target = angle ? near_angle(ref.z[i], z_f_[i]) : ref.z[i];
      z_f_[i] += alpha * (target - z_f_[i]);  // low-pass on z_d
      // Reference model z_m'' = -a^2 z_m - 2a z_m' + b_m r
      const double ddz_m = -a_m_ * a_m_ * z_m_[i] - 2.0 * a_m_ * dz_m_[i] + b_m_ * z_f_[i];
      z_m_[i] += dt * dz_m_[i];
      dz_m_[i] += dt * ddz_m;
      const double z = angle ? near_angle(local_.psi[i], z_m_[i]) : local_.psi[i];
      const Eigen::Vector2d x(z, local_.dz[i]);
      const double s = (z - z_m_[i]) * p12_ + (local_.dz[i] - dz_m_[i]) * p22_;  // e^T P B
      k_z_[i] += dt * (-gamma_z_ * x * s - leakage_ * k_z_[i]);
      k_r_[i] += dt * (-gamma_r_ * z_f_[i] * s - leakage_ * k_r_[i]);
      bias_[i] += dt * (-gamma_bias_ * s - leakage_ * bias_[i]);
      tau_theta[i] = k_z_[i].dot(x) + k_r_[i] * z_f_[i] + bias_[i];
    }
    tau = project(tau_theta) + joint_pd(m, z_m_, dz_m_, ref.grasp_width, kp_joint_, kd_joint_);
  }
  double a_m_ = 5.0, b_m_ = 25.0;  // b_m = a_m^2: unit DC gain
  double gamma_z_ = 5.0, gamma_r_ = 5.0, gamma_bias_ = 20.0, leakage_ = 0.01;
  double lowpass_tau_ = 0.05;
  double b_nominal_[2] = {0.1, 0.05};
  double kp_joint_ = 2.0, kd_joint_ = 0.3;
  double p12_ = 0.0, p22_ = 0.0;
  Eigen::Vector3d z_f_ = Eigen::Vector3d::Zero(), z_m_ = Eigen::Vector3d::Zero(), dz_m_ = Eigen::Vector3d::Zero();
  Eigen::Vector2d k_z_[3];
  double k_r_[3] = {0, 0, 0}, bias_[3] = {0, 0, 0};
};

}  // namespace

const std::vector<std::string>& controller_names() {
  static const std::vector<std::string> names = {"gob", "leso", "pd", "pd+l", "dpd", "mrac"};
  return names;
}

std::unique_ptr<Controller> make_controller(const std::string& name, const DualArmModel& model,
                                            const ParameterList& overrides) {
  if (name == "gob") return std::make_unique<DisturbanceRejection>(model, true, overrides);
  if (name == "leso") return std::make_unique<DisturbanceRejection>(model, false, overrides);
  if (name == "pd") return std::make_unique<JointPD>(model, overrides);
  if (name == "pd+l") return std::make_unique<JointPDLocal>(model, overrides);
  if (name == "dpd") return std::make_unique<DualLoopPD>(model, overrides);
  if (name == "mrac") return std::make_unique<ModelReferenceAdaptive>(model, overrides);
  throw std::invalid_argument("unknown controller '" + name + "' (choose from gob, leso, pd, pd+l, dpd, mrac)");
}

}  // namespace cartpush
