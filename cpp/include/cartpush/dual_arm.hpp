// The dual-arm model: a fixed Pinocchio model of the six arm joints built from the
// URDF, beside a preallocated workspace (DualArmData), as in Pinocchio's Model/Data.
//
// q = (left shoulder, elbow, wrist, right shoulder, elbow, wrist). Poses are SE(2)
// (x, y, yaw) of the gripper frames in the base frame B (link "arm_base", Joint1).
// Nothing here allocates after construction; errors come back as KinematicsResult.
// Pinocchio's own types stay in dual_arm.cpp: every file that includes this one would
// otherwise parse Pinocchio's headers (about 6 s of compiling each).
#pragma once

#include <array>
#include <cstddef>
#include <memory>
#include <string>

#include <Eigen/Core>

#include "cartpush/kinematics_result.hpp"
#include "cartpush/local_coordinates.hpp"
#include "cartpush/planar_arm.hpp"

namespace cartpush {

namespace detail {
struct PinocchioModel;  // a pinocchio::Model
struct PinocchioData;   // its pinocchio::Data and scratch
}  // namespace detail

using Vector6d = Eigen::Matrix<double, 6, 1>;

class DualArmModel {
 public:
  // Loads the URDF; throws std::invalid_argument naming the problem (missing file,
  // missing joint or frame, a joint that is not a revolute about z, links not in a plane).
  explicit DualArmModel(const std::string& urdf_path);
  // The same, with the arms' position limits replaced (a profile's joint_limits over the
  // URDF's); throws std::invalid_argument unless lower < upper for every joint.
  DualArmModel(const std::string& urdf_path, const Vector6d& lower, const Vector6d& upper);

  const detail::PinocchioModel& pinocchio_model() const { return *model_; }
  const PlanarArm& arm(Side side) const { return arms_[static_cast<int>(side)]; }
  const std::array<std::string, 6>& joint_names() const { return joint_names_; }
  const Vector6d& lower() const { return lower_; }
  const Vector6d& upper() const { return upper_; }
  const Vector6d& effort_limit() const { return effort_; }
  const Vector6d& velocity_limit() const { return velocity_; }

  // Indices into the Pinocchio model.
  std::size_t base_frame() const { return base_frame_; }
  std::size_t gripper_frame(Side side) const { return gripper_frames_[static_cast<int>(side)]; }
  int q_index(int i) const { return q_index_[i]; }  // our q[i] -> Pinocchio q / v index

  static const std::array<std::string, 6> kJointNames;

 private:
  void set_position_limits(const Vector6d& lower, const Vector6d& upper);

  // fixed once constructed: copies of the model share it
  std::shared_ptr<detail::PinocchioModel> model_;
  std::array<PlanarArm, 2> arms_;
  std::array<std::string, 6> joint_names_;
  Vector6d lower_, upper_, effort_, velocity_;
  std::size_t base_frame_ = 0;
  std::array<std::size_t, 2> gripper_frames_{};
  std::array<int, 6> q_index_{};
};

// The workspace of one user of a DualArmModel (allocated here, never in the calls below).
class DualArmData {
 public:
  explicit DualArmData(const DualArmModel& model);
  DualArmData(const DualArmData& other);
  DualArmData& operator=(const DualArmData& other);
  DualArmData(DualArmData&&) noexcept;
  DualArmData& operator=(DualArmData&&) noexcept;
  ~DualArmData();

  detail::PinocchioData& pinocchio() { return *data_; }

 private:
  std::unique_ptr<detail::PinocchioData> data_;
};

// Forward kinematics of both grippers with Pinocchio.
void gripper_poses(const DualArmModel& model, DualArmData& data, const Vector6d& q, Pose2& left, Pose2& right);

// Gripper Jacobians J_l, J_r: d(x, y, yaw) in B / d(that arm's three joints), from Pinocchio.
void gripper_jacobians(const DualArmModel& model, DualArmData& data, const Vector6d& q, Eigen::Matrix3d& j_left,
                       Eigen::Matrix3d& j_right);

// Both at once, with one pass of forward kinematics (the controller's hot path).
void gripper_poses_and_jacobians(const DualArmModel& model, DualArmData& data, const Vector6d& q, Pose2& left,
                                 Pose2& right, Eigen::Matrix3d& j_left, Eigen::Matrix3d& j_right);

// Psi_s: q -> psi. Reports a q outside the joint limits instead of mapping it.
KinematicsResult q_to_psi(const DualArmModel& model, DualArmData& data, const Vector6d& q, Psi& psi);

// Psi_s^{-1}: psi -> q through the closed-form IK of each arm with the given elbow
// branches (sign of each elbow angle). Reports unreachable psi and joint-limit violations.
KinematicsResult psi_to_q(const DualArmModel& model, const Psi& psi, int elbow_left, int elbow_right, Vector6d& q);

}  // namespace cartpush
