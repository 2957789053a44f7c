// cartpush._core: the private extension. The public API is the Python package.
#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace cartpush::bind {
void bind_kinematics(py::module_& m);
void bind_controllers(py::module_& m);
void bind_hardware(py::module_& m);
void bind_planning(py::module_& m);
void bind_riccati_qp(py::module_& m);
}

PYBIND11_MODULE(_core, m) {
  m.doc() = "cartpush C++ core (private): kinematics, controllers, the motor driver and the global planner.";
#ifdef CARTPUSH_VERSION
  m.attr("__version__") = CARTPUSH_VERSION;
#endif
  cartpush::bind::bind_kinematics(m);
  cartpush::bind::bind_controllers(m);
  cartpush::bind::bind_hardware(m);
  cartpush::bind::bind_planning(m);
  cartpush::bind::bind_riccati_qp(m);
}
