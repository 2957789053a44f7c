#include "cartpush/local_coordinates.hpp"

#include <cmath>

namespace cartpush {

namespace {
double side_sign(Side side) { return side == Side::kLeft ? 1.0 : -1.0; }
}  // namespace

Pose2 gripper_pose_from_psi(const Psi& psi, Side side) {
  const double theta_d = psi[0] + psi[1];
  const Eigen::Vector2d p = psi[2] * heading(psi[0]) + side_sign(side) * 0.5 * psi[3] * heading_perp(theta_d);
  return {p.x(), p.y(), wrap_angle(theta_d)};
}

Psi psi_from_grippers(const Pose2& left, const Pose2& right) {
  const Eigen::Vector2d mid = 0.5 * (left.head<2>() + right.head<2>());
  const Eigen::Vector2d across = left.head<2>() - right.head<2>();  // along h_perp(theta_D)
  const double theta1 = std::atan2(mid.y(), mid.x());
  const double theta_d = std::atan2(across.y(), across.x()) - 0.5 * kPi;
  return {theta1, wrap_angle(theta_d - theta1), mid.norm(), across.norm()};
}

Pose2 cart_pose_from_psi(const Psi& psi, double lc) {
  const double theta_d = psi[0] + psi[1];
  const Eigen::Vector2d p = psi[2] * heading(psi[0]) + lc * heading(theta_d);
  return {p.x(), p.y(), wrap_angle(theta_d)};
}

Eigen::Matrix3d virtual_jacobian(const Psi& psi, Side side) {
  const double theta_d = psi[0] + psi[1];
  const double half_l = side_sign(side) * 0.5 * psi[3];
  // d/d theta_D of (L/2) h_perp(theta_D) = -(L/2) h(theta_D)
  const Eigen::Vector2d d_theta_d = -half_l * heading(theta_d);
  Eigen::Matrix3d j;
  j.block<2, 1>(0, 0) = psi[2] * heading_perp(psi[0]) + d_theta_d;
  j.block<2, 1>(0, 1) = d_theta_d;
  j.block<2, 1>(0, 2) = heading(psi[0]);
  j.row(2) << 1.0, 1.0, 0.0;
  return j;
}

}  // namespace cartpush
