// Times the kinematics calls in C++ (the numbers benchmarks/kinematics.py prints beside
// the Python-API ones).
#pragma once

#include <map>
#include <string>

#include "cartpush/dual_arm.hpp"

namespace cartpush {

// Median microseconds per call over `iterations` calls of each function, cycling through
// a fixed set of reachable configurations.
std::map<std::string, double> benchmark_kinematics(const DualArmModel& model, int iterations);

}  // namespace cartpush
