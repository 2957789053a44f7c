// The virtual two-link arm of the paper ("Local Coordinate Representation").
//
// In the base frame B (origin at Joint1, x forward), with psi = (theta1, theta2, R, L):
//   Joint2 (midpoint of the grippers)  p_J2 = R h(theta1)
//   cart heading in B                   theta_D = theta1 + theta2
//   left / right gripper                p = p_J2 +/- (L/2) h_perp(theta_D), yaw theta_D
//   cart centre (the virtual EE)        p_c = p_J2 + Lc h(theta_D)
// The paper writes the same map with x and y swapped (angles measured from the
// forward axis); here angles are measured from x as in REP-103.
#pragma once

#include <Eigen/Core>

#include "cartpush/planar.hpp"

namespace cartpush {

enum class Side { kLeft = 0, kRight = 1 };

using Psi = Eigen::Vector4d;  // (theta1, theta2, R, L)

// g^{-1}: psi -> SE(2) pose of one gripper in B.
Pose2 gripper_pose_from_psi(const Psi& psi, Side side);

// g: the two gripper positions in B -> psi. Uses positions only (the grasp closes
// the polygon through the handle); theta2 is wrapped to (-pi, pi].
Psi psi_from_grippers(const Pose2& left, const Pose2& right);

// Pose of the cart centre C in B for link-2 length lc (= L1 of the planner).
Pose2 cart_pose_from_psi(const Psi& psi, double lc);

// Virtual-arm Jacobian d(x, y, yaw)_gripper / d(theta1, theta2, R) at fixed L:
// the 3x3 map used by force projection. Invertible for R > 0.
Eigen::Matrix3d virtual_jacobian(const Psi& psi, Side side);

}  // namespace cartpush
