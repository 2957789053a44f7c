#include <memory>
#include <string>

#include <pybind11/stl.h>

#include "arrays.hpp"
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
