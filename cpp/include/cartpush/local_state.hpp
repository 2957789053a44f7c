// The controller's view of the arms: local coordinates z = (theta1, theta2, R), their
// rates, and the four Jacobians, from one joint measurement (q, dq).
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>

#include "cartpush/dual_arm.hpp"

namespace cartpush {

struct LocalState {
  Psi psi = Psi::Zero();                        // (theta1, theta2, R, L)
  Eigen::Vector3d dz = Eigen::Vector3d::Zero();  // (theta1', theta2', R')
  Eigen::Matrix3d j_left, j_right;               // gripper Jacobians J_l, J_r
  Eigen::Matrix3d jv_left, jv_right;             // virtual-arm Jacobians
  bool valid = false;                            // false if q is outside the joint limits
};

// z' is the average of what each arm's gripper velocity says (they agree while the
// grasp holds; a passive failed arm still measures).
inline void compute_local_state(const DualArmModel& model, DualArmData& data, const Vector6d& q,
                                const Vector6d& dq, LocalState& s) {
  s.valid = model.arm(Side::kLeft).check_limits(q.head<3>()).ok() && model.arm(Side::kRight).check_limits(q.tail<3>()).ok();
  if (!s.valid) return;
  Pose2 left, right;  // one forward-kinematics pass for the poses and the Jacobians
  gripper_poses_and_jacobians(model, data, q, left, right, s.j_left, s.j_right);
  s.psi = psi_from_grippers(left, right);
  s.jv_left = virtual_jacobian(s.psi, Side::kLeft);
  s.jv_right = virtual_jacobian(s.psi, Side::kRight);
  const Eigen::Vector3d dz_l = s.jv_left.partialPivLu().solve(s.j_left * dq.head<3>());
  const Eigen::Vector3d dz_r = s.jv_right.partialPivLu().solve(s.j_right * dq.tail<3>());
  s.dz = 0.5 * (dz_l + dz_r);
}

}  // namespace cartpush
