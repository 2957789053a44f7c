// ctest: the local-coordinate maps, the closed-form arm against Pinocchio, and every
// Jacobian against central finite differences. argv[1] is the robot URDF.
#include <cstdio>
#include <random>

#include <Eigen/LU>

#include "cartpush/dual_arm.hpp"
#include "cartpush/local_coordinates.hpp"
#include "check.hpp"

using namespace cartpush;

namespace {

std::mt19937 rng(7);
double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

// A psi in the push-pose workspace (deflection poses of the paper's figures).
Psi random_psi() { return {uniform(-0.6, 0.6), uniform(-0.8, 0.8), uniform(0.32, 0.55), uniform(0.3, 0.45)}; }

Vector6d random_q(const DualArmModel& m) {
  Vector6d q;
  for (int i = 0; i < 6; ++i) q[i] = uniform(m.lower()[i], m.upper()[i]);
  return q;
}

void test_round_trip(const DualArmModel& model, DualArmData& data) {
  int reached = 0;
  for (int n = 0; n < 2000; ++n) {
    const Psi psi = random_psi();
    Vector6d q;
    const KinematicsResult r = psi_to_q(model, psi, -1, 1, q);
    if (r.status == KinematicsStatus::kOutOfReach) {
      // the report is true: that wrist really is outside the arm's annulus
      const Side side = r.joint == 0 ? Side::kLeft : Side::kRight;
      const PlanarArm& arm = model.arm(side);
      const Pose2 g = gripper_pose_from_psi(psi, side);
      const double d = (g.head<2>() - arm.a3 * heading(g[2]) - arm.shoulder).norm();
      CHECK_NEAR(d, r.value, 1e-12);
      CHECK(d > arm.a1 + arm.a2 || d < std::abs(arm.a1 - arm.a2));
      continue;
    }
    if (r.status == KinematicsStatus::kJointLimit) {
      CHECK(r.value < r.lower || r.value > r.upper);
      continue;
    }
    CHECK(r.ok());
    ++reached;
    Psi back;
    CHECK(q_to_psi(model, data, q, back).ok());
    for (int i = 0; i < 4; ++i) CHECK_NEAR(wrap_angle(back[i] - psi[i]), 0.0, 1e-9);
  }
  std::printf("round trip: %d of 2000 samples reachable\n", reached);
  CHECK(reached > 1000);  // most of the push-pose box is reachable
}

void test_pinocchio_matches_closed_form(const DualArmModel& model, DualArmData& data) {
  for (int n = 0; n < 500; ++n) {
    const Vector6d q = random_q(model);
    Pose2 l, r;
    gripper_poses(model, data, q, l, r);
    const Pose2 lc = model.arm(Side::kLeft).forward(q.head<3>());
    const Pose2 rc = model.arm(Side::kRight).forward(q.tail<3>());
    for (int i = 0; i < 2; ++i) {
      CHECK_NEAR(l[i], lc[i], 1e-12);
      CHECK_NEAR(r[i], rc[i], 1e-12);
    }
    CHECK_NEAR(wrap_angle(l[2] - lc[2]), 0.0, 1e-12);
    CHECK_NEAR(wrap_angle(r[2] - rc[2]), 0.0, 1e-12);
  }
}

void test_jacobians_finite_difference(const DualArmModel& model, DualArmData& data) {
  constexpr double kH = 1e-6;
  for (int n = 0; n < 100; ++n) {
    const Vector6d q = random_q(model);
    Eigen::Matrix3d jl, jr;
    gripper_jacobians(model, data, q, jl, jr);
    for (int k = 0; k < 6; ++k) {
      Vector6d qp = q, qm = q;
      qp[k] += kH;
      qm[k] -= kH;
      Pose2 lp, rp, lm, rm;
      gripper_poses(model, data, qp, lp, rp);
      gripper_poses(model, data, qm, lm, rm);
      const bool left = k < 3;
      const Pose2 dp = left ? Pose2(lp - lm) : Pose2(rp - rm);
      const Eigen::Matrix3d& j = left ? jl : jr;
      for (int row = 0; row < 3; ++row) {
        const double fd = (row == 2 ? wrap_angle(dp[2]) : dp[row]) / (2 * kH);
        CHECK_NEAR(j(row, k % 3), fd, 1e-7);
      }
      // and the other arm does not move
      const Pose2 other = left ? Pose2(rp - rm) : Pose2(lp - lm);
      CHECK_NEAR(other.norm(), 0.0, 1e-12);
    }
    // closed-form Jacobian agrees with Pinocchio's
    CHECK((jl - model.arm(Side::kLeft).jacobian(q.head<3>())).norm() < 1e-12);
    CHECK((jr - model.arm(Side::kRight).jacobian(q.tail<3>())).norm() < 1e-12);
  }
  for (int n = 0; n < 200; ++n) {
    const Psi psi = random_psi();
    for (Side side : {Side::kLeft, Side::kRight}) {
      const Eigen::Matrix3d j = virtual_jacobian(psi, side);
      for (int k = 0; k < 3; ++k) {
        Psi pp = psi, pm = psi;
        pp[k] += kH;
        pm[k] -= kH;
        const Pose2 d = gripper_pose_from_psi(pp, side) - gripper_pose_from_psi(pm, side);
        for (int row = 0; row < 3; ++row) {
          const double fd = (row == 2 ? wrap_angle(d[2]) : d[row]) / (2 * kH);
          CHECK_NEAR(j(row, k), fd, 1e-8);
        }
      }
      CHECK(std::abs(j.determinant()) > 1e-6);  // invertible for R > 0
    }
  }
}

void test_unreachable_reported(const DualArmModel& model) {
  Vector6d q = Vector6d::Constant(42.0);
  const Vector6d before = q;
  KinematicsResult r = psi_to_q(model, Psi(0.0, 0.0, 1.5, 0.4), -1, 1, q);
  CHECK(r.status == KinematicsStatus::kOutOfReach);
  CHECK(r.joint == 0);
  CHECK(r.value > r.upper);
  CHECK(q == before);  // nothing written on failure
  r = psi_to_q(model, Psi(0.0, 0.0, -0.4, 0.4), -1, 1, q);
  CHECK(r.status == KinematicsStatus::kInvalidInput && r.psi_index == 2);
  r = psi_to_q(model, Psi(0.0, 0.0, 0.45, 0.4), 0, 1, q);
  CHECK(r.status == KinematicsStatus::kInvalidInput);
  // Right arm out of reach only (link 1 swung right, the handle turned back left).
  r = psi_to_q(model, Psi(-1.0, 1.2, 0.6, 0.4), -1, 1, q);
  CHECK(r.status == KinematicsStatus::kOutOfReach && r.joint == 3);
  // A wrist angle past its limit: IK of a pose made with q3 = 2.7 finds q3 = 2.7 and says so.
  const PlanarArm& left = model.arm(Side::kLeft);
  Eigen::Vector3d qa(0.2, -1.0, 2.7), out = Eigen::Vector3d::Constant(9.0);
  r = left.inverse(left.forward(qa), -1, out);
  CHECK(r.status == KinematicsStatus::kJointLimit && r.joint == 2);
  CHECK_NEAR(r.value, 2.7, 1e-12);
  CHECK(out == Eigen::Vector3d::Constant(9.0));
  qa[2] = 2.59;
  CHECK(left.inverse(left.forward(qa), -1, out).ok());
  CHECK((out - qa).norm() < 1e-12);
}

void test_joint_limit_reported(const DualArmModel& model, DualArmData& data) {
  Vector6d q = Vector6d::Zero();
  q[4] = 2.7;  // right elbow past 2.6
  Psi psi = Psi::Constant(-7.0);
  const KinematicsResult r = q_to_psi(model, data, q, psi);
  CHECK(r.status == KinematicsStatus::kJointLimit);
  CHECK(r.joint == 4);
  CHECK_NEAR(r.value, 2.7, 0.0);
  CHECK(r.message(model.joint_names().data()) == "right_elbow = 2.7000 rad is outside its limits [-2.6000, 2.6000]");
  CHECK(psi == Psi::Constant(-7.0));
}

void test_centred_pose_symmetric(const DualArmModel& model) {
  Vector6d q;
  CHECK(psi_to_q(model, Psi(0.0, 0.0, 0.45, 0.4), -1, 1, q).ok());
  // mirror symmetry of the two arms in the centred pose
  for (int i = 0; i < 3; ++i) CHECK_NEAR(q[i], -q[3 + i], 1e-12);
  CHECK(q[1] < 0.0 && q[4] > 0.0);  // both elbows outward
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::printf("usage: test_kinematics ROBOT.urdf\n");
    return 2;
  }
  const DualArmModel model(argv[1]);
  DualArmData data(model);
  test_round_trip(model, data);
  test_pinocchio_matches_closed_form(model, data);
  test_jacobians_finite_difference(model, data);
  test_unreachable_reported(model);
  test_joint_limit_reported(model, data);
  test_centred_pose_symmetric(model);
  bool threw = false;
  try {
    DualArmModel bad("/nonexistent/robot.urdf");
  } catch (const std::invalid_argument& e) {
    threw = std::string(e.what()) == "robot URDF not found: /nonexistent/robot.urdf";
  }
  CHECK(threw);
  return cartpush::test::finish("test_kinematics");
}
