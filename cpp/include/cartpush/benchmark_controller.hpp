// Times Controller::step in C++ in closed loop with the nominal plant (realistic inputs),
// one clock read per step.
#pragma once

#include <map>
#include <string>

#include "cartpush/dual_arm.hpp"

namespace cartpush {

// {"step_us_median", "step_us_p99", "max_rate_khz"} over `steps` control periods at 3 kHz.
std::map<std::string, double> benchmark_controller(const std::string& name, const DualArmModel& model, int steps);

}  // namespace cartpush
