// Closed-form kinematics of one planar 3R (SCARA) arm in the base frame B.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

#include "cartpush/kinematics_result.hpp"
#include "cartpush/planar.hpp"

namespace cartpush {

struct PlanarArm {
  Eigen::Vector2d shoulder = Eigen::Vector2d::Zero();  // shoulder axis in B
  double yaw0 = 0.0;                                   // direction of link 1 at q1 = 0, in B
  double a1 = 0.0, a2 = 0.0, a3 = 0.0;                 // shoulder-elbow, elbow-wrist, wrist-gripper
  Eigen::Vector3d lower = Eigen::Vector3d::Zero();
  Eigen::Vector3d upper = Eigen::Vector3d::Zero();
  int first_joint = 0;  // index of this arm's shoulder in the 6-vector q (0 left, 3 right)

  // Gripper pose (x, y, yaw) in B.
  Pose2 forward(const Eigen::Vector3d& q) const;
  // d(x, y, yaw) / dq, closed form (a cross-check of Pinocchio's).
  Eigen::Matrix3d jacobian(const Eigen::Vector3d& q) const;
  // Inverse kinematics with an explicit elbow branch: elbow = +1 or -1 is the sign
  // of the elbow angle q2. Angles are wrapped to (-pi, pi]; an unreachable pose or a
  // solution outside the joint limits is reported in the result, never clamped.
  KinematicsResult inverse(const Pose2& pose, int elbow, Eigen::Vector3d& q) const;
  // First joint of q outside [lower, upper], reported; kOk if none.
  KinematicsResult check_limits(const Eigen::Vector3d& q) const;
};

}  // namespace cartpush
