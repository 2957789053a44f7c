#include <stdexcept>
#include <string>

#include <pybind11/stl.h>

#include "arrays.hpp"
#include "dual_arm_handle.hpp"
#include "cartpush/benchmark_kinematics.hpp"
#include "cartpush/dual_arm.hpp"
#include "cartpush/local_coordinates.hpp"

namespace cartpush::bind {

namespace {

// Raised by the bindings; registered as Python exceptions derived from ValueError.
struct UnreachableError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct JointLimitError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

void raise_if_failed(const KinematicsResult& r, const DualArmModel& model, const char* what) {
  if (r.ok()) return;
  const std::string msg = std::string(what) + ": " + r.message(model.joint_names().data());
  if (r.status == KinematicsStatus::kJointLimit) throw JointLimitError(msg);
  if (r.status == KinematicsStatus::kOutOfReach) throw UnreachableError(msg);
  throw py::value_error(msg);
}

py::tuple pose_pair(const Pose2& a, const Pose2& b) { return py::make_tuple(to_numpy(a), to_numpy(b)); }

}  // namespace

void bind_kinematics(py::module_& m) {
  auto kin_error = py::register_exception<UnreachableError>(m, "UnreachableError", PyExc_ValueError);
  kin_error.doc() = "A local coordinate psi that the arms cannot reach.";
  auto lim_error = py::register_exception<JointLimitError>(m, "JointLimitError", PyExc_ValueError);
  lim_error.doc() = "A joint configuration outside the joint limits.";

  m.def("wrap_angle", &wrap_angle, py::arg("angle"), "Wraps an angle to (-pi, pi].");

  m.def(
      "gripper_pose_from_psi",
      [](const py::handle& psi, const std::string& side) {
        return to_numpy(gripper_pose_from_psi(vector_arg<4>(psi, "psi"), side_arg(side)));
      },
      py::arg("psi"), py::arg("side"),
      "g^-1: SE(2) pose (x, y, yaw) in the base frame B of the 'left' or 'right' gripper for\n"
      "local coordinates psi = (theta1, theta2, R, L).");
  m.def(
      "psi_from_grippers",
      [](const py::handle& left, const py::handle& right) {
        return to_numpy(psi_from_grippers(vector_arg<3>(left, "left"), vector_arg<3>(right, "right")));
      },
      py::arg("left"), py::arg("right"),
      "g: local coordinates psi = (theta1, theta2, R, L) from the two gripper poses in B\n"
      "(positions only; theta2 wrapped to (-pi, pi]).");
  m.def(
      "cart_pose_from_psi",
      [](const py::handle& psi, const py::handle& lc) {
        return to_numpy(cart_pose_from_psi(vector_arg<4>(psi, "psi"), scalar_arg(lc, "lc")));
      },
      py::arg("psi"), py::arg("lc") = 0.35,
      "Pose of the cart centre (the virtual arm's end effector) in B; lc is link 2 (L1 = 0.35 m).");
  m.def(
      "virtual_jacobian",
      [](const py::handle& psi, const std::string& side) {
        return to_numpy(virtual_jacobian(vector_arg<4>(psi, "psi"), side_arg(side)));
      },
      py::arg("psi"), py::arg("side"),
      "Virtual-arm Jacobian: d(x, y, yaw) of the 'left' or 'right' gripper in B with respect to\n"
      "z = (theta1, theta2, R) at fixed L, a 3x3 array. Used by force projection.");

  py::class_<DualArm>(m, "DualArm",
                      "The dual SCARA arms: a fixed Pinocchio model built from the robot URDF beside a\n"
                      "preallocated workspace. q = (left shoulder, elbow, wrist, right shoulder, elbow, wrist).\n"
                      "Poses are (x, y, yaw) of the grippers in the base frame B (Joint1). One workspace:\n"
                      "use one DualArm per thread.")
      .def(py::init([](const std::string& urdf, const py::object& lower, const py::object& upper) {
             if (lower.is_none() != upper.is_none()) throw py::value_error("lower and upper must be given together");
             try {
               if (lower.is_none()) return new DualArm(urdf);
               return new DualArm(urdf, vector_arg<6>(lower, "lower"), vector_arg<6>(upper, "upper"));
             } catch (const std::invalid_argument& e) {
               throw py::value_error(e.what());
             }
           }),
           py::arg("urdf"), py::arg("lower") = py::none(), py::arg("upper") = py::none(),
           "Loads the robot URDF; lower and upper (rad, six each) replace its arm joints' position\n"
           "limits. Raises ValueError naming the problem.")
      .def_property_readonly(
          "joint_names", [](const DualArm& a) { return a.model.joint_names(); }, "Names of the six arm joints.")
      .def_property_readonly(
          "lower", [](const DualArm& a) { return to_numpy(a.model.lower()); }, "Lower joint limits (rad).")
      .def_property_readonly(
          "upper", [](const DualArm& a) { return to_numpy(a.model.upper()); }, "Upper joint limits (rad).")
      .def_property_readonly(
          "effort_limit", [](const DualArm& a) { return to_numpy(a.model.effort_limit()); },
          "Motor torque limits (N m).")
      .def_property_readonly(
          "velocity_limit", [](const DualArm& a) { return to_numpy(a.model.velocity_limit()); },
          "Joint velocity limits (rad/s).")
      .def(
          "arm_geometry",
          [](const DualArm& a, const std::string& side) {
            const PlanarArm& arm = a.model.arm(side_arg(side));
            py::dict d;
            d["shoulder"] = to_numpy(arm.shoulder);
            d["yaw0"] = arm.yaw0;
            d["links"] = py::make_tuple(arm.a1, arm.a2, arm.a3);
            return d;
          },
          py::arg("side"), "Closed-form geometry read off the URDF: shoulder position and yaw in B, link lengths.")
      .def(
          "gripper_poses",
          [](DualArm& a, const py::handle& q) {
            Pose2 l, r;
            gripper_poses(a.model, a.data, vector_arg<6>(q, "q"), l, r);
            return pose_pair(l, r);
          },
          py::arg("q"), "Pinocchio forward kinematics: (left, right) gripper poses (x, y, yaw) in B.")
      .def(
          "gripper_poses_closed_form",
          [](const DualArm& a, const py::handle& q) {
            const Vector6d v = vector_arg<6>(q, "q");
            return pose_pair(a.model.arm(Side::kLeft).forward(v.head<3>()),
                             a.model.arm(Side::kRight).forward(v.tail<3>()));
          },
          py::arg("q"), "Closed-form forward kinematics of both grippers (a cross-check of Pinocchio's).")
      .def(
          "gripper_jacobians",
          [](DualArm& a, const py::handle& q) {
            Eigen::Matrix3d jl, jr;
            gripper_jacobians(a.model, a.data, vector_arg<6>(q, "q"), jl, jr);
            return py::make_tuple(to_numpy(jl), to_numpy(jr));
          },
          py::arg("q"),
          "Gripper Jacobians (J_l, J_r) from Pinocchio: d(x, y, yaw) in B / d(that arm's joints), 3x3 each.")
      .def(
          "gripper_jacobians_closed_form",
          [](const DualArm& a, const py::handle& q) {
            const Vector6d v = vector_arg<6>(q, "q");
            return py::make_tuple(to_numpy(a.model.arm(Side::kLeft).jacobian(v.head<3>())),
                                  to_numpy(a.model.arm(Side::kRight).jacobian(v.tail<3>())));
          },
          py::arg("q"), "Closed-form gripper Jacobians (J_l, J_r).")
      .def(
          "q_to_psi",
          [](DualArm& a, const py::handle& q) {
            Psi psi;
            raise_if_failed(q_to_psi(a.model, a.data, vector_arg<6>(q, "q"), psi), a.model, "q_to_psi");
            return to_numpy(psi);
          },
          py::arg("q"),
          "Psi_s: joint angles q (6,) -> local coordinates psi = (theta1, theta2, R, L).\n"
          "Raises JointLimitError for a q outside the joint limits.")
      .def(
          "psi_to_q",
          [](const DualArm& a, const py::handle& psi, int elbow_left, int elbow_right) {
            Vector6d q;
            raise_if_failed(psi_to_q(a.model, vector_arg<4>(psi, "psi"), elbow_left, elbow_right, q), a.model,
                            "psi_to_q");
            return to_numpy(q);
          },
          py::arg("psi"), py::arg("elbow_left") = -1, py::arg("elbow_right") = 1,
          "Psi_s^-1: local coordinates psi -> joint angles q (6,) by closed-form IK of each arm.\n"
          "elbow_left / elbow_right are the signs of the elbow angles (defaults: both elbows outward).\n"
          "Raises UnreachableError if a wrist is out of reach, JointLimitError if the solution\n"
          "violates a joint limit, ValueError if R or L is not positive.")
      .def(
          "arm_ik",
          [](const DualArm& a, const std::string& side, const py::handle& pose, int elbow) {
            Eigen::Vector3d q;
            raise_if_failed(a.model.arm(side_arg(side)).inverse(vector_arg<3>(pose, "pose"), elbow, q), a.model,
                            "arm_ik");
            return to_numpy(q);
          },
          py::arg("side"), py::arg("pose"), py::arg("elbow"),
          "Closed-form IK of one arm: gripper pose (x, y, yaw) in B -> that arm's three joint angles.")
      .def(
          "benchmark",
          [](const DualArm& a, int iterations) {
            py::gil_scoped_release release;
            return benchmark_kinematics(a.model, iterations);
          },
          py::arg("iterations") = 200000,
          "Median microseconds per call of the kinematics, timed in C++ (used by benchmarks/).");
}

}  // namespace cartpush::bind
