// SE(2) helpers shared by the kinematics and the controllers.
#pragma once

#include <cmath>

#include <Eigen/Core>

namespace cartpush {

using Pose2 = Eigen::Vector3d;  // (x, y, theta), SI units, radians

constexpr double kPi = 3.14159265358979323846;

// Wraps an angle to (-pi, pi], the convention wherever angles are compared.
inline double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * kPi);  // [-pi, pi]
  return a <= -kPi ? a + 2.0 * kPi : a;
}

// h(a) = (cos a, sin a): the unit vector of heading a.
inline Eigen::Vector2d heading(double a) { return {std::cos(a), std::sin(a)}; }

// h_perp(a) = (-sin a, cos a): heading rotated by +pi/2 (to the left).
inline Eigen::Vector2d heading_perp(double a) { return {-std::sin(a), std::cos(a)}; }

}  // namespace cartpush
