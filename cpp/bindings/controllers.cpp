#include <cstdint>
#include <memory>
#include <string>

#include <pybind11/stl.h>

#include "arrays.hpp"
#include "cartpush/arm_drive.hpp"
#include "cartpush/benchmark_controller.hpp"
#include "cartpush/controllers.hpp"
#include "cartpush/local_plant.hpp"
#include "dual_arm_handle.hpp"
#include "parameters.hpp"

namespace cartpush::bind {

namespace {

Measurement measurement_arg(const py::handle& q, const py::handle& dq) {
  Measurement m;
  m.q = vector_arg<6>(q, "q");
  m.dq = vector_arg<6>(dq, "dq");
  return m;
}

// Owns the controller; keeps the DualArm (whose model it uses) alive through keep_alive.
struct ControllerHandle {
  std::unique_ptr<Controller> c;
};

struct PlantHandle {
  std::unique_ptr<LocalPlant> p;
};

// Owns the drive; keeps the Controller it drives alive through keep_alive.
struct ArmDriveHandle {
  std::unique_ptr<ArmDrive> d;
};

// A float64, C-contiguous 1-D array used in place (a view into mjData): no copy, or the
// writes would be lost.
py::array in_place(const py::handle& obj, const char* name, bool writeable) {
  const std::string need = std::string(name) + " must be a contiguous 1-D float64 array" +
                           (writeable ? ", writeable" : "") + " (used in place)";
  if (!py::isinstance<py::array>(obj)) throw py::value_error(need);
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (a.ndim() != 1 || !a.dtype().is(py::dtype::of<double>()) || !(a.flags() & py::array::c_style) ||
      (writeable && !a.writeable())) {
    throw py::value_error(need);
  }
  return a;
}

std::array<int, 6> indices_arg(const py::handle& obj, const char* name, py::ssize_t size) {
  const auto a = py::array_t<long long, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.ndim() != 1 || a.shape(0) != 6) {
    PyErr_Clear();
    throw py::value_error(std::string(name) + " must be 6 indices");
  }
  std::array<int, 6> out{};
  for (int i = 0; i < 6; ++i) {
    if (a.at(i) < 0 || a.at(i) >= size) {
      throw py::value_error(std::string(name) + " must index an array of " + std::to_string(size) + ", got " +
                            std::to_string(a.at(i)));
    }
    out[i] = static_cast<int>(a.at(i));
  }
  return out;
}

}  // namespace

void bind_controllers(py::module_& m) {
  m.attr("CONTROLLER_NAMES") = controller_names();

  py::class_<ControllerHandle>(m, "Controller",
                               "An arm controller of the paper's adaptive-control experiment (see\n"
                               "cartpush.make_controller). step() maps a joint measurement and a local-coordinate\n"
                               "reference to six saturated joint torques and never allocates.")
      .def(py::init([](const std::string& name, DualArm& arm, const py::kwargs& params) {
             try {
               return new ControllerHandle{make_controller(name, arm.model, to_parameters(params))};
             } catch (const std::invalid_argument& e) {
               throw py::value_error(e.what());
             }
           }),
           py::arg("name"), py::arg("arm"), py::keep_alive<1, 3>(),
           "Controller(name, arm, **params): name in CONTROLLER_NAMES; params override defaults by name.")
      .def(
          "step",
          [](ControllerHandle& h, const py::handle& q, const py::handle& dq, const py::handle& z_ref,
             const py::handle& grasp_width_arg, const py::handle& dt_arg, bool observe_command) {
            const Measurement meas = measurement_arg(q, dq);
            Reference ref;
            ref.z = vector_arg<3>(z_ref, "z_ref");
            const double grasp_width = scalar_arg(grasp_width_arg, "grasp_width");
            const double dt = scalar_arg(dt_arg, "dt");
            if (!(dt > 0.0)) throw py::value_error("dt must be positive");
            ref.grasp_width = grasp_width;
            return to_numpy(h.c->step(meas, ref, dt, observe_command));
          },
          py::arg("q"), py::arg("dq"), py::arg("z_ref"), py::arg("grasp_width"), py::arg("dt"),
          py::arg("observe_command") = true,
          "One control period: joint angles q (6,), rates dq (6,), reference z_ref = (theta1, theta2, R),\n"
          "grasp width L, period dt -> joint torques (6,), saturated to the motor limits. With\n"
          "observe_command=False the observers wait for observe(applied_torque, dt).")
      .def(
          "observe",
          [](ControllerHandle& h, const py::handle& applied_torque, const py::handle& dt_arg) {
            const double dt = scalar_arg(dt_arg, "dt");
            if (!(dt > 0.0)) throw py::value_error("dt must be positive");
            h.c->observe(vector_arg<6>(applied_torque, "applied_torque"), dt);
          },
          py::arg("applied_torque"), py::arg("dt"),
          "Tells the observers the joint torque (6,) the motors applied over the period just stepped\n"
          "(with step(..., observe_command=False)): between CAN ticks, the held impedance command\n"
          "evaluated at the current state.")
      .def(
          "reset", [](ControllerHandle& h, const py::handle& q, const py::handle& dq) { h.c->reset(measurement_arg(q, dq)); },
          py::arg("q"), py::arg("dq"), "Clears the state and aligns it with the measurement (q, dq).")
      .def_property_readonly("name", [](const ControllerHandle& h) { return h.c->name(); })
      .def_property_readonly(
          "parameters",
          [](const ControllerHandle& h) {
            py::dict d;
            for (const auto& [k, v] : h.c->parameters()) d[py::str(k)] = v;
            return d;
          },
          "The parameter set in force, by name.")
      .def_property_readonly(
          "tunable",
          [](const ControllerHandle& h) {
            py::dict d;
            for (const TunableRange& r : h.c->tunable()) d[py::str(r.name)] = py::make_tuple(r.lo, r.hi);
            return d;
          },
          "The parameters the controller declares tunable, name -> (lo, hi): the ranges cartpush tune searches.")
      .def_property_readonly("nonfinite_count", [](const ControllerHandle& h) { return h.c->nonfinite_count(); })
      .def_property_readonly("invalid_state_count",
                             [](const ControllerHandle& h) { return h.c->invalid_state_count(); })
      .def_property_readonly("unreachable_reference_count",
                             [](const ControllerHandle& h) { return h.c->unreachable_reference_count(); })
      .def_property_readonly(
          "disturbance_estimate", [](const ControllerHandle& h) { return to_numpy(h.c->disturbance_estimate()); },
          "xi_hat of the observer (zeros for controllers without one).")
      .def_property_readonly(
          "shaped_reference", [](const ControllerHandle& h) { return to_numpy(h.c->shaped_reference()); },
          "The reference the feedback acts on (TD output, reference model, ...).")
      .def_property_readonly(
          "impedance",
          [](const ControllerHandle& h) {
            const Impedance& z = h.c->impedance();
            py::dict d;
            d["q_d"] = to_numpy(z.q_d), d["dq_d"] = to_numpy(z.dq_d), d["tau_ff"] = to_numpy(z.tau_ff);
            d["kp"] = z.kp, d["kd"] = z.kd;
            return d;
          },
          "The last command as MIT impedance fields: kp (q_d - q) + kd (dq_d - dq) + tau_ff.")
      .def_property_readonly(
          "local_state",
          [](const ControllerHandle& h) {
            const LocalState& s = h.c->local_state();
            py::dict d;
            d["psi"] = to_numpy(s.psi);
            d["dz"] = to_numpy(s.dz);
            return d;
          },
          "psi and z' as the controller last measured them.");

  py::class_<ArmDriveHandle>(m, "ArmDrive",
                             "The actuation path of the real robot in simulation: the controller at its rate, its\n"
                             "MIT impedance command reaching the motors every hold_every ticks (a CAN tick), each\n"
                             "motor applying kp (q_d - q) + kd (dq_d - dq) + tau_ff saturated at its limit; the\n"
                             "dead motors give none. The observers are told the torque the motors apply.")
      .def(py::init([](ControllerHandle& c, int hold_every, const py::handle& limits, const py::handle& dead) {
             if (hold_every < 1) throw py::value_error("hold_every must be at least 1");
             const Vector6d lim = vector_arg<6>(limits, "limits");
             if (!(lim.array() > 0.0).all()) throw py::value_error("limits must be positive");
             const auto mask = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(dead);
             if (!mask || mask.ndim() != 1 || mask.shape(0) != 6) {
               PyErr_Clear();
               throw py::value_error("dead must be 6 booleans");
             }
             std::array<bool, 6> off{};
             for (int i = 0; i < 6; ++i) off[i] = mask.at(i);
             return new ArmDriveHandle{std::make_unique<ArmDrive>(*c.c, hold_every, lim, off)};
           }),
           py::arg("controller"), py::arg("hold_every"), py::arg("limits"), py::arg("dead"), py::keep_alive<1, 2>())
      .def(
          "torque",
          [](ArmDriveHandle& h, const py::handle& q, const py::handle& dq, const py::handle& z_ref,
             const py::handle& grasp_width, const py::handle& dt_arg) {
            Reference ref;
            ref.z = vector_arg<3>(z_ref, "z_ref");
            ref.grasp_width = scalar_arg(grasp_width, "grasp_width");
            const double dt = scalar_arg(dt_arg, "dt");
            if (!(dt > 0.0)) throw py::value_error("dt must be positive");
            return to_numpy(h.d->torque(measurement_arg(q, dq), ref, dt));
          },
          py::arg("q"), py::arg("dq"), py::arg("z_ref"), py::arg("grasp_width"), py::arg("dt"),
          "One control tick: the joint torques (6,) the motors apply until the next.")
      .def("reset", [](ArmDriveHandle& h) { h.d->reset(); }, "The next tick is a CAN tick; nothing is held.")
      .def(
          "steps",
          [](ArmDriveHandle& h, std::uintptr_t mj_step, std::uintptr_t model, std::uintptr_t data,
             const py::handle& qpos, const py::handle& qvel, const py::handle& ctrl, const py::handle& arm_qpos,
             const py::handle& arm_dof, const py::handle& arm_act, const py::handle& z, const py::handle& rates,
             const py::handle& bounds, const py::handle& grasp_width, const py::handle& dt_arg, int n, double t) {
            if (!mj_step || !model || !data) throw py::value_error("mj_step, model and data must be addresses");
            const py::array qp = in_place(qpos, "qpos", false), qv = in_place(qvel, "qvel", false);
            py::array u = in_place(ctrl, "ctrl", true), za = in_place(z, "z", true);
            if (za.shape(0) != 3) throw py::value_error("z must have shape (3,), got " + shape_str(za));
            ArmPhysics p;
            p.step = reinterpret_cast<MjStep>(mj_step);
            p.model = reinterpret_cast<const void*>(model), p.data = reinterpret_cast<void*>(data);
            p.qpos = static_cast<const double*>(qp.data()), p.qvel = static_cast<const double*>(qv.data());
            p.ctrl = static_cast<double*>(u.mutable_data());
            p.arm_qpos = indices_arg(arm_qpos, "arm_qpos", qp.shape(0));
            p.arm_dof = indices_arg(arm_dof, "arm_dof", qv.shape(0));
            p.arm_act = indices_arg(arm_act, "arm_act", u.shape(0));
            const Eigen::Vector2d r = vector_arg<2>(rates, "rates"), b = vector_arg<2>(bounds, "bounds");
            const double L = scalar_arg(grasp_width, "grasp_width"), dt = scalar_arg(dt_arg, "dt");
            if (!(dt > 0.0)) throw py::value_error("dt must be positive");
            if (n < 0) throw py::value_error("n must be non-negative");
            double* zp = static_cast<double*>(za.mutable_data());
            Eigen::Vector3d zv(zp[0], zp[1], zp[2]);
            {
              py::gil_scoped_release release;  // as MuJoCo's own mj_step does
              drive_steps(*h.d, p, zv, r, b, L, dt, n, t);
            }
            zp[0] = zv[0], zp[1] = zv[1], zp[2] = zv[2];
            return t;
          },
          py::arg("mj_step"), py::arg("model"), py::arg("data"), py::arg("qpos"), py::arg("qvel"), py::arg("ctrl"),
          py::arg("arm_qpos"), py::arg("arm_dof"), py::arg("arm_act"), py::arg("z"), py::arg("rates"),
          py::arg("bounds"), py::arg("grasp_width"), py::arg("dt"), py::arg("n"), py::arg("t"),
          "n physics steps of the MuJoCo push plant (mj_step, model and data by address; qpos, qvel and\n"
          "ctrl: mjData's arrays, in place): each integrates z's (theta1, theta2) by rates, held in\n"
          "+-bounds, gives the torques at the measured joints to the arm actuators and steps MuJoCo.\n"
          "z is updated in place; returns t advanced by n dt.")
      .def_property_readonly("ticks", [](const ArmDriveHandle& h) { return h.d->ticks(); })
      .def_property_readonly("can_updates", [](const ArmDriveHandle& h) { return h.d->can_updates(); })
      .def_property_readonly("hold_every", [](const ArmDriveHandle& h) { return h.d->hold_every(); })
      .def_property_readonly(
          "tau_ff", [](const ArmDriveHandle& h) { return to_numpy(h.d->held().tau_ff); },
          "The feed-forward torque the motors hold (as last sent).");

  py::class_<PlantHandle>(m, "LocalPlant",
                          "Nominal plant for the controllers: the cart held rigidly, a mass system in local\n"
                          "coordinates (inertia, damping per axis of z) with the arms following kinematically.")
      .def(py::init([](DualArm& arm, const py::handle& inertia, const py::handle& damping,
                       const py::handle& grasp_width_arg) {
             const double grasp_width = scalar_arg(grasp_width_arg, "grasp_width");
             const Eigen::Vector3d in = vector_arg<3>(inertia, "inertia");
             if ((in.array() <= 0.0).any()) throw py::value_error("inertia must be positive");
             return new PlantHandle{
                 std::make_unique<LocalPlant>(arm.model, in, vector_arg<3>(damping, "damping"), grasp_width)};
           }),
           py::arg("arm"), py::arg("inertia"), py::arg("damping"), py::arg("grasp_width") = 0.4,
           py::keep_alive<1, 2>())
      .def(
          "reset",
          [](PlantHandle& h, const py::handle& z) {
            if (!h.p->reset(vector_arg<3>(z, "z"))) throw py::value_error("z is not reachable by the arms");
          },
          py::arg("z"))
      .def(
          "step",
          [](PlantHandle& h, const py::handle& tau, const py::handle& disturbance, const py::handle& dt) {
            return h.p->step(vector_arg<6>(tau, "tau"), vector_arg<3>(disturbance, "disturbance"), scalar_arg(dt, "dt"));
          },
          py::arg("tau"), py::arg("disturbance"), py::arg("dt"),
          "Advances one step; False once the arms can no longer reach z.")
      .def_property_readonly("q", [](const PlantHandle& h) { return to_numpy(h.p->measurement().q); })
      .def_property_readonly("dq", [](const PlantHandle& h) { return to_numpy(h.p->measurement().dq); })
      .def_property_readonly("z", [](const PlantHandle& h) { return to_numpy(h.p->z()); })
      .def_property_readonly("dz", [](const PlantHandle& h) { return to_numpy(h.p->dz()); });

  m.def(
      "benchmark_controller",
      [](const std::string& name, DualArm& arm, int steps) {
        py::gil_scoped_release release;
        return benchmark_controller(name, arm.model, steps);
      },
      py::arg("name"), py::arg("arm"), py::arg("steps") = 200000,
      "Times Controller.step in C++ over `steps` periods in closed loop with the nominal plant.");
}

}  // namespace cartpush::bind
