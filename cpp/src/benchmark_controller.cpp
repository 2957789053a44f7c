#include "cartpush/benchmark_controller.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <vector>

#include "cartpush/controllers.hpp"
#include "cartpush/local_plant.hpp"

namespace cartpush {

std::map<std::string, double> benchmark_controller(const std::string& name, const DualArmModel& model, int steps) {
  if (steps < 100) throw std::invalid_argument("steps must be at least 100");
  auto controller = make_controller(name, model);
  LocalPlant plant(model, Eigen::Vector3d(10, 5, 20), Eigen::Vector3d(2, 1, 5), 0.4);
  plant.reset(Eigen::Vector3d(0.0, 0.0, 0.45));
  controller->reset(plant.measurement());
  constexpr double dt = 1.0 / 3000.0;
  Reference ref;
  std::vector<double> us(steps);
  for (int k = 0; k < steps; ++k) {
    // a square wave of +/-0.3 rad on theta1 every second keeps every branch busy
    ref.z = Eigen::Vector3d(((k / 3000) % 2) ? 0.3 : -0.3, 0.0, 0.45);
    const auto t0 = std::chrono::steady_clock::now();
    const Vector6d& tau = controller->step(plant.measurement(), ref, dt);
    const auto t1 = std::chrono::steady_clock::now();
    us[k] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    if (!plant.step(tau, Eigen::Vector3d::Zero(), dt)) plant.reset(Eigen::Vector3d(0.0, 0.0, 0.45));
  }
  std::sort(us.begin(), us.end());
  const double median = us[steps / 2];
  return {{"step_us_median", median}, {"step_us_p99", us[static_cast<size_t>(0.99 * (steps - 1))]},
          {"max_rate_khz", 1e3 / median}};
}

}  // namespace cartpush
