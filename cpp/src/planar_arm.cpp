#include "cartpush/planar_arm.hpp"

#include <cmath>
#include <cstdio>

namespace cartpush {

Pose2 PlanarArm::forward(const Eigen::Vector3d& q) const {
  const double t1 = yaw0 + q[0], t2 = t1 + q[1], t3 = t2 + q[2];
  const Eigen::Vector2d p = shoulder + a1 * heading(t1) + a2 * heading(t2) + a3 * heading(t3);
  return {p.x(), p.y(), wrap_angle(t3)};
}

Eigen::Matrix3d PlanarArm::jacobian(const Eigen::Vector3d& q) const {
  const double t1 = yaw0 + q[0], t2 = t1 + q[1], t3 = t2 + q[2];
  const Eigen::Vector2d d3 = a3 * heading_perp(t3);
  const Eigen::Vector2d d2 = a2 * heading_perp(t2) + d3;
  const Eigen::Vector2d d1 = a1 * heading_perp(t1) + d2;
  Eigen::Matrix3d j;
  j << d1.x(), d2.x(), d3.x(),
       d1.y(), d2.y(), d3.y(),
       1.0, 1.0, 1.0;
  return j;
}

KinematicsResult PlanarArm::check_limits(const Eigen::Vector3d& q) const {
  for (int i = 0; i < 3; ++i) {
    if (!(q[i] >= lower[i] && q[i] <= upper[i])) {
      return {KinematicsStatus::kJointLimit, first_joint + i, q[i], lower[i], upper[i]};
    }
  }
  return {};
}

KinematicsResult PlanarArm::inverse(const Pose2& pose, int elbow, Eigen::Vector3d& q) const {
  if (elbow != 1 && elbow != -1) {
    return {KinematicsStatus::kInvalidInput, first_joint, static_cast<double>(elbow), -1.0, 1.0};
  }
  // Wrist position relative to the shoulder, in the arm's zero frame.
  const Eigen::Vector2d wrist_b = pose.head<2>() - a3 * heading(pose[2]) - shoulder;
  const double c0 = std::cos(-yaw0), s0 = std::sin(-yaw0);
  const Eigen::Vector2d w(c0 * wrist_b.x() - s0 * wrist_b.y(), s0 * wrist_b.x() + c0 * wrist_b.y());
  const double d = w.norm();
  const double d_min = std::abs(a1 - a2), d_max = a1 + a2;
  constexpr double kEdge = 1e-12;  // rounding at the boundary of the annulus, not a clamp of the target
  if (d > d_max + kEdge || d < d_min - kEdge) {
    return {KinematicsStatus::kOutOfReach, first_joint, d, d_min, d_max};
  }
  double c2 = (d * d - a1 * a1 - a2 * a2) / (2.0 * a1 * a2);
  c2 = std::fmin(1.0, std::fmax(-1.0, c2));
  const double q2 = elbow * std::acos(c2);
  const double q1 = wrap_angle(std::atan2(w.y(), w.x()) - std::atan2(a2 * std::sin(q2), a1 + a2 * std::cos(q2)));
  const double q3 = wrap_angle(pose[2] - yaw0 - q1 - q2);
  const Eigen::Vector3d solution(q1, q2, q3);
  const KinematicsResult limits = check_limits(solution);
  if (limits.ok()) q = solution;  // q is written only on success
  return limits;
}

std::string KinematicsResult::message(const std::string* joint_names) const {
  char buf[256];
  const std::string arm = (joint < 3) ? "left" : "right";
  switch (status) {
    case KinematicsStatus::kOk:
      return "ok";
    case KinematicsStatus::kOutOfReach:
      std::snprintf(buf, sizeof buf, "%s wrist at %.4f m from the shoulder, reachable range is [%.4f, %.4f] m",
                    arm.c_str(), value, lower, upper);
      return buf;
    case KinematicsStatus::kJointLimit: {
      const std::string name = joint_names ? joint_names[joint] : "joint " + std::to_string(joint);
      std::snprintf(buf, sizeof buf, "%s = %.4f rad is outside its limits [%.4f, %.4f]", name.c_str(), value, lower,
                    upper);
      return buf;
    }
    case KinematicsStatus::kInvalidInput:
      if (psi_index == 2 || psi_index == 3) {
        std::snprintf(buf, sizeof buf, "psi[%d] (%s) = %.4f must be positive", psi_index, psi_index == 2 ? "R" : "L",
                      value);
      } else {
        std::snprintf(buf, sizeof buf, "elbow of the %s arm must be +1 or -1, got %g", arm.c_str(), value);
      }
      return buf;
  }
  return "unknown kinematics status";
}

}  // namespace cartpush
