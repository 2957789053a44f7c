// Force projection (paper eq. "force_proj"): the local-coordinate force tau_theta on
// z = (theta1, theta2, R) mapped to joint torques of both arms by virtual work,
//   tau_l = eta J_l^T (Jv_l^T)^-1 tau_theta,  tau_r = (1 - eta) J_r^T (Jv_r^T)^-1 tau_theta,
// where J are the gripper Jacobians and Jv the virtual-arm Jacobians (3x3 each: the
// pseudo-inverse is the inverse). eta = 0.5 shares the effort; eta = 0 or 1 is one arm.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>

namespace cartpush {

using Vector6d = Eigen::Matrix<double, 6, 1>;

inline Vector6d project_force(const Eigen::Vector3d& tau_theta, double eta, const Eigen::Matrix3d& j_left,
                              const Eigen::Matrix3d& j_right, const Eigen::Matrix3d& jv_left,
                              const Eigen::Matrix3d& jv_right) {
  Vector6d tau;
  // (Jv^T)^-1 tau_theta: the gripper wrench (fx, fy, mz) in B doing the same virtual work.
  tau.head<3>() = eta * (j_left.transpose() * jv_left.transpose().partialPivLu().solve(tau_theta));
  tau.tail<3>() = (1.0 - eta) * (j_right.transpose() * jv_right.transpose().partialPivLu().solve(tau_theta));
  return tau;
}

}  // namespace cartpush
