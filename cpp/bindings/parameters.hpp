// A controller's parameters from Python keyword arguments (or a dict), checked where they
// enter: every value a number. Names and values are the controller's to check.
#pragma once

#include <string>

#include <pybind11/pybind11.h>

#include "cartpush/controllers.hpp"

namespace cartpush::bind {

namespace py = pybind11;

inline ParameterList to_parameters(const py::dict& kwargs) {
  ParameterList out;
  for (const auto& [key, value] : kwargs) {
    const std::string name = py::str(key);
    double v;
    try {
      v = value.cast<double>();
    } catch (const py::cast_error&) {
      throw py::value_error("parameter " + name + " must be a number");
    }
    out.emplace_back(name, v);
  }
  return out;
}

}  // namespace cartpush::bind
