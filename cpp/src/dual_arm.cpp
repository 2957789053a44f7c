#include "cartpush/dual_arm.hpp"

#include <cmath>
#include <fstream>
#include <stdexcept>
#include <vector>

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/parsers/urdf.hpp>

namespace cartpush {

namespace detail {
struct PinocchioModel {
  pinocchio::Model model;
};
struct PinocchioData {
  explicit PinocchioData(const pinocchio::Model& m)
      : data(m), q(pinocchio::neutral(m)), frame_jacobian(pinocchio::Data::Matrix6x::Zero(6, m.nv)) {}
  pinocchio::Data data;
  Eigen::VectorXd q;                         // Pinocchio configuration
  pinocchio::Data::Matrix6x frame_jacobian;  // 6 x nv scratch
};
}  // namespace detail

const std::array<std::string, 6> DualArmModel::kJointNames = {
    "left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist"};

namespace {

constexpr double kGeometryTol = 1e-9;

pinocchio::FrameIndex require_frame(const pinocchio::Model& model, const std::string& name) {
  if (!model.existFrame(name)) throw std::invalid_argument("robot URDF has no link named '" + name + "'");
  return model.getFrameId(name);
}

// Planar pose of frame `f` in frame `b` (both from data.oMf).
Pose2 planar_in(const pinocchio::SE3& o_m_b, const pinocchio::SE3& o_m_f) {
  const pinocchio::SE3 b_m_f = o_m_b.actInv(o_m_f);
  const auto& r = b_m_f.rotation();
  return {b_m_f.translation().x(), b_m_f.translation().y(), std::atan2(r(1, 0), r(0, 0))};
}

// Reads one arm's closed-form geometry off the Pinocchio model at q = 0 and checks
// that the arm really is a planar 3R chain about B's z axis.
PlanarArm extract_arm(const pinocchio::Model& model, pinocchio::Data& data, const std::array<int, 3>& joint_ids,
                      pinocchio::FrameIndex base, pinocchio::FrameIndex gripper, const std::string& side) {
  const Eigen::VectorXd q0 = pinocchio::neutral(model);
  pinocchio::forwardKinematics(model, data, q0);
  pinocchio::updateFramePlacements(model, data);
  const pinocchio::SE3& o_m_b = data.oMf[base];
  std::array<Pose2, 4> pts;
  for (int k = 0; k < 3; ++k) {
    const pinocchio::SE3 b_m_j = o_m_b.actInv(data.oMi[joint_ids[k]]);
    const Eigen::Vector3d axis = b_m_j.rotation().col(2);
    if (model.joints[joint_ids[k]].shortname() != "JointModelRZ" || std::abs(axis.z() - 1.0) > kGeometryTol) {
      throw std::invalid_argument(side + " arm joint '" + model.names[joint_ids[k]] +
                                  "' must be a revolute joint about the base frame's +z axis");
    }
    pts[k] = planar_in(o_m_b, data.oMi[joint_ids[k]]);
  }
  pts[3] = planar_in(o_m_b, data.oMf[gripper]);

  PlanarArm arm;
  arm.shoulder = pts[0].head<2>();
  arm.yaw0 = pts[0][2];
  arm.a1 = (pts[1].head<2>() - pts[0].head<2>()).norm();
  arm.a2 = (pts[2].head<2>() - pts[1].head<2>()).norm();
  arm.a3 = (pts[3].head<2>() - pts[2].head<2>()).norm();
  // The closed form assumes all links and the gripper along yaw0 at q = 0.
  const Eigen::Vector2d dir = heading(arm.yaw0);
  const Eigen::Vector2d expect = arm.shoulder + (arm.a1 + arm.a2 + arm.a3) * dir;
  if ((pts[3].head<2>() - expect).norm() > kGeometryTol || std::abs(wrap_angle(pts[3][2] - arm.yaw0)) > kGeometryTol) {
    throw std::invalid_argument(side + " arm links and gripper must lie along the shoulder's x axis at q = 0");
  }
  if (arm.a1 <= 0.0 || arm.a2 <= 0.0) throw std::invalid_argument(side + " arm has a zero-length link");
  return arm;
}

}  // namespace

DualArmModel::DualArmModel(const std::string& urdf_path)
    : model_(std::make_shared<detail::PinocchioModel>()), joint_names_(kJointNames) {
  if (!std::ifstream(urdf_path).good()) throw std::invalid_argument("robot URDF not found: " + urdf_path);
  pinocchio::Model full;
  try {
    pinocchio::urdf::buildModel(urdf_path, full);
  } catch (const std::exception& e) {
    throw std::invalid_argument("robot URDF could not be parsed: " + urdf_path + ": " + e.what());
  }
  for (const auto& name : kJointNames) {
    if (!full.existJointName(name)) throw std::invalid_argument("robot URDF has no joint named '" + name + "'");
  }
  // Keep the six arm joints; freeze the wheels and the linear stage (planar kinematics
  // do not depend on them) at the neutral configuration.
  std::vector<pinocchio::JointIndex> locked;
  for (pinocchio::JointIndex j = 1; j < full.joints.size(); ++j) {
    bool is_arm = false;
    for (const auto& name : kJointNames) is_arm = is_arm || full.names[j] == name;
    if (!is_arm) locked.push_back(j);
  }
  pinocchio::Model& model = model_->model;
  model = pinocchio::buildReducedModel(full, locked, pinocchio::neutral(full));
  if (model.nq != 6 || model.nv != 6) throw std::invalid_argument("robot URDF arm joints must be six 1-DoF joints");

  base_frame_ = require_frame(model, "arm_base");
  gripper_frames_ = {require_frame(model, "left_gripper"), require_frame(model, "right_gripper")};

  std::array<int, 6> joint_ids{};
  for (int i = 0; i < 6; ++i) {
    joint_ids[i] = static_cast<int>(model.getJointId(kJointNames[i]));
    q_index_[i] = model.idx_qs[joint_ids[i]];
    lower_[i] = model.lowerPositionLimit[q_index_[i]];
    upper_[i] = model.upperPositionLimit[q_index_[i]];
    effort_[i] = model.effortLimit[q_index_[i]];
    velocity_[i] = model.velocityLimit[q_index_[i]];
    if (!(lower_[i] < upper_[i]) || !(effort_[i] > 0.0) || !(velocity_[i] > 0.0)) {
      throw std::invalid_argument("joint '" + kJointNames[i] +
                                  "' needs limits with lower < upper and positive effort and velocity");
    }
  }
  pinocchio::Data data(model);
  const char* sides[2] = {"left", "right"};
  for (int s = 0; s < 2; ++s) {
    arms_[s] = extract_arm(model, data, {joint_ids[3 * s], joint_ids[3 * s + 1], joint_ids[3 * s + 2]}, base_frame_,
                           gripper_frames_[s], sides[s]);
    arms_[s].first_joint = 3 * s;
  }
  set_position_limits(lower_, upper_);
}

DualArmModel::DualArmModel(const std::string& urdf_path, const Vector6d& lower, const Vector6d& upper)
    : DualArmModel(urdf_path) {
  for (int i = 0; i < 6; ++i) {
    if (!(lower[i] < upper[i])) {
      throw std::invalid_argument("joint '" + kJointNames[i] + "' limits need lower < upper, got [" +
                                  std::to_string(lower[i]) + ", " + std::to_string(upper[i]) + "]");
    }
  }
  set_position_limits(lower, upper);
}

void DualArmModel::set_position_limits(const Vector6d& lower, const Vector6d& upper) {
  lower_ = lower;
  upper_ = upper;
  for (int i = 0; i < 6; ++i) {
    model_->model.lowerPositionLimit[q_index_[i]] = lower[i];
    model_->model.upperPositionLimit[q_index_[i]] = upper[i];
  }
  for (int s = 0; s < 2; ++s) {
    arms_[s].lower = lower_.segment<3>(3 * s);
    arms_[s].upper = upper_.segment<3>(3 * s);
  }
}

DualArmData::DualArmData(const DualArmModel& model)
    : data_(std::make_unique<detail::PinocchioData>(model.pinocchio_model().model)) {}
DualArmData::DualArmData(const DualArmData& other) : data_(std::make_unique<detail::PinocchioData>(*other.data_)) {}
DualArmData& DualArmData::operator=(const DualArmData& other) {
  if (this != &other) data_ = std::make_unique<detail::PinocchioData>(*other.data_);
  return *this;
}
DualArmData::DualArmData(DualArmData&&) noexcept = default;
DualArmData& DualArmData::operator=(DualArmData&&) noexcept = default;
DualArmData::~DualArmData() = default;

namespace {

void load_q(const DualArmModel& model, detail::PinocchioData& data, const Vector6d& q) {
  for (int i = 0; i < 6; ++i) data.q[model.q_index(i)] = q[i];
}

// Rows (vx, vy, wz) in B of the frame Jacobian, columns of one arm.
void planar_jacobian(const DualArmModel& model, detail::PinocchioData& data, Side side, Eigen::Matrix3d& j) {
  const pinocchio::Model& pm = model.pinocchio_model().model;
  data.frame_jacobian.setZero();
  pinocchio::getFrameJacobian(pm, data.data, model.gripper_frame(side), pinocchio::LOCAL_WORLD_ALIGNED,
                              data.frame_jacobian);
  const Eigen::Matrix3d r_ob = data.data.oMf[model.base_frame()].rotation();
  const int first = model.arm(side).first_joint;
  for (int k = 0; k < 3; ++k) {
    const int col = model.q_index(first + k);
    const Eigen::Vector3d lin = r_ob.transpose() * data.frame_jacobian.block<3, 1>(0, col);
    const Eigen::Vector3d ang = r_ob.transpose() * data.frame_jacobian.block<3, 1>(3, col);
    j(0, k) = lin.x();
    j(1, k) = lin.y();
    j(2, k) = ang.z();
  }
}

}  // namespace

void gripper_poses(const DualArmModel& model, DualArmData& workspace, const Vector6d& q, Pose2& left, Pose2& right) {
  const pinocchio::Model& pm = model.pinocchio_model().model;
  detail::PinocchioData& data = workspace.pinocchio();
  load_q(model, data, q);
  pinocchio::forwardKinematics(pm, data.data, data.q);
  const pinocchio::SE3& o_m_b = pinocchio::updateFramePlacement(pm, data.data, model.base_frame());
  left = planar_in(o_m_b, pinocchio::updateFramePlacement(pm, data.data, model.gripper_frame(Side::kLeft)));
  right = planar_in(o_m_b, pinocchio::updateFramePlacement(pm, data.data, model.gripper_frame(Side::kRight)));
}

void gripper_jacobians(const DualArmModel& model, DualArmData& data, const Vector6d& q, Eigen::Matrix3d& j_left,
                       Eigen::Matrix3d& j_right) {
  Pose2 left, right;
  gripper_poses_and_jacobians(model, data, q, left, right, j_left, j_right);
}

void gripper_poses_and_jacobians(const DualArmModel& model, DualArmData& workspace, const Vector6d& q, Pose2& left,
                                 Pose2& right, Eigen::Matrix3d& j_left, Eigen::Matrix3d& j_right) {
  const pinocchio::Model& pm = model.pinocchio_model().model;
  detail::PinocchioData& data = workspace.pinocchio();
  load_q(model, data, q);
  pinocchio::computeJointJacobians(pm, data.data, data.q);  // runs the forward kinematics too
  const pinocchio::SE3& o_m_b = pinocchio::updateFramePlacement(pm, data.data, model.base_frame());
  left = planar_in(o_m_b, pinocchio::updateFramePlacement(pm, data.data, model.gripper_frame(Side::kLeft)));
  right = planar_in(o_m_b, pinocchio::updateFramePlacement(pm, data.data, model.gripper_frame(Side::kRight)));
  planar_jacobian(model, data, Side::kLeft, j_left);
  planar_jacobian(model, data, Side::kRight, j_right);
}

KinematicsResult q_to_psi(const DualArmModel& model, DualArmData& data, const Vector6d& q, Psi& psi) {
  for (int s = 0; s < 2; ++s) {
    const KinematicsResult r = model.arm(static_cast<Side>(s)).check_limits(q.segment<3>(3 * s));
    if (!r.ok()) return r;
  }
  Pose2 left, right;
  gripper_poses(model, data, q, left, right);
  psi = psi_from_grippers(left, right);
  return {};
}

KinematicsResult psi_to_q(const DualArmModel& model, const Psi& psi, int elbow_left, int elbow_right, Vector6d& q) {
  for (int i = 2; i < 4; ++i) {
    if (!(psi[i] > 0.0)) {
      KinematicsResult r{KinematicsStatus::kInvalidInput, -1, psi[i], 0.0, 0.0};
      r.psi_index = i;
      return r;
    }
  }
  const int elbows[2] = {elbow_left, elbow_right};
  Vector6d out;  // q is written only on success
  for (int s = 0; s < 2; ++s) {
    const Side side = static_cast<Side>(s);
    Eigen::Vector3d qa;
    const KinematicsResult r = model.arm(side).inverse(gripper_pose_from_psi(psi, side), elbows[s], qa);
    if (!r.ok()) return r;
    out.segment<3>(3 * s) = qa;
  }
  q = out;
  return {};
}

}  // namespace cartpush
