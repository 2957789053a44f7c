// A nominal plant for the arm controllers: the cart held rigidly by both grippers, as a
// mass system in local coordinates z = (theta1, theta2, R) at fixed grasp width L,
//   M_z z'' = F_z - D z' + M_z d(t),   F_z = sum_arms Jv^T J^-T tau_arm
// (the generalized force of the joint torques by virtual work), and the arms following
// kinematically: q = Psi_s^-1(z, L), dq = J^-1 Jv z'. Used by the tests and benchmarks;
// the MuJoCo simulation is the full plant.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>

#include "cartpush/controllers.hpp"
#include "cartpush/dual_arm.hpp"

namespace cartpush {

class LocalPlant {
 public:
  LocalPlant(const DualArmModel& model, const Eigen::Vector3d& inertia, const Eigen::Vector3d& damping,
             double grasp_width)
      : model_(model), inertia_(inertia), damping_(damping), grasp_width_(grasp_width) {}

  // Places the plant at rest at z; false if z is not reachable.
  bool reset(const Eigen::Vector3d& z) {
    z_ = z;
    dz_.setZero();
    return update_joints();
  }

  // One semi-implicit Euler step under joint torques tau and an acceleration disturbance d.
  bool step(const Vector6d& tau, const Eigen::Vector3d& disturbance, double dt) {
    const Eigen::Vector3d f = jv_left_.transpose() * j_left_.transpose().partialPivLu().solve(tau.head<3>()) +
                              jv_right_.transpose() * j_right_.transpose().partialPivLu().solve(tau.tail<3>());
    const Eigen::Vector3d ddz = (f - damping_.cwiseProduct(dz_)).cwiseQuotient(inertia_) + disturbance;
    dz_ += dt * ddz;
    z_ += dt * dz_;
    return update_joints();
  }

  const Measurement& measurement() const { return m_; }
  const Eigen::Vector3d& z() const { return z_; }
  const Eigen::Vector3d& dz() const { return dz_; }

 private:
  bool update_joints() {
    const Psi psi(z_[0], z_[1], z_[2], grasp_width_);
    if (!psi_to_q(model_, psi, -1, 1, m_.q).ok()) return false;
    j_left_ = model_.arm(Side::kLeft).jacobian(m_.q.head<3>());
    j_right_ = model_.arm(Side::kRight).jacobian(m_.q.tail<3>());
    jv_left_ = virtual_jacobian(psi, Side::kLeft);
    jv_right_ = virtual_jacobian(psi, Side::kRight);
    m_.dq.head<3>() = j_left_.partialPivLu().solve(jv_left_ * dz_);
    m_.dq.tail<3>() = j_right_.partialPivLu().solve(jv_right_ * dz_);
    return true;
  }

  const DualArmModel& model_;
  Eigen::Vector3d inertia_, damping_;
  double grasp_width_;
  Eigen::Vector3d z_ = Eigen::Vector3d::Zero(), dz_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d j_left_, j_right_, jv_left_, jv_right_;
  Measurement m_;
};

}  // namespace cartpush
