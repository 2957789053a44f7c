// The Python-facing robot: a fixed model and its workspace. Shared by the bindings.
#pragma once

#include <string>

#include "cartpush/dual_arm.hpp"

namespace cartpush::bind {

// Not thread-safe (one workspace): make one DualArm per thread.
struct DualArm {
  explicit DualArm(const std::string& urdf) : model(urdf), data(model) {}
  DualArm(const std::string& urdf, const Vector6d& lower, const Vector6d& upper)
      : model(urdf, lower, upper), data(model) {}
  DualArmModel model;
  DualArmData data;
};

}  // namespace cartpush::bind
