#include "cartpush/benchmark_kinematics.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <vector>

namespace cartpush {

namespace {

// Median per-call time of `fn` in batches of 64 calls (a clock read per call would
// dominate sub-microsecond functions).
template <class Fn>
double median_us(int iterations, Fn&& fn) {
  constexpr int kBatch = 64;
  const int batches = std::max(1, iterations / kBatch);
  std::vector<double> per_call(batches);
  for (int b = 0; b < batches; ++b) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < kBatch; ++i) fn(b * kBatch + i);
    const auto t1 = std::chrono::steady_clock::now();
    per_call[b] = std::chrono::duration<double, std::micro>(t1 - t0).count() / kBatch;
  }
  std::nth_element(per_call.begin(), per_call.begin() + batches / 2, per_call.end());
  return per_call[batches / 2];
}

}  // namespace

std::map<std::string, double> benchmark_kinematics(const DualArmModel& model, int iterations) {
  if (iterations < 64) throw std::invalid_argument("iterations must be at least 64");
  DualArmData data(model);
  std::vector<Psi> psis;
  std::vector<Vector6d> qs;
  for (int k = 0; k < 16; ++k) {
    const double s = (k - 7.5) / 7.5;  // sweep of deflection poses
    const Psi psi(0.3 * s, -0.4 * s, 0.45 + 0.05 * s, 0.4);
    Vector6d q;
    if (psi_to_q(model, psi, -1, 1, q).ok()) {
      psis.push_back(psi);
      qs.push_back(q);
    }
  }
  if (psis.empty()) throw std::runtime_error("no reachable benchmark configuration");
  const size_t n = psis.size();
  Psi psi_out;
  Vector6d q_out;
  Eigen::Matrix3d ja, jb;
  volatile double sink = 0.0;  // keeps the calls from being optimised away

  std::map<std::string, double> us;
  us["q_to_psi"] = median_us(iterations, [&](int i) {
    q_to_psi(model, data, qs[i % n], psi_out);
    sink = sink + psi_out[0];
  });
  us["psi_to_q"] = median_us(iterations, [&](int i) {
    psi_to_q(model, psis[i % n], -1, 1, q_out);
    sink = sink + q_out[0];
  });
  us["gripper_jacobians"] = median_us(iterations, [&](int i) {
    gripper_jacobians(model, data, qs[i % n], ja, jb);
    sink = sink + ja(0, 0) + jb(0, 0);
  });
  us["virtual_jacobians"] = median_us(iterations, [&](int i) {
    ja = virtual_jacobian(psis[i % n], Side::kLeft);
    jb = virtual_jacobian(psis[i % n], Side::kRight);
    sink = sink + ja(0, 0) + jb(0, 0);
  });
  return us;
}

}  // namespace cartpush
