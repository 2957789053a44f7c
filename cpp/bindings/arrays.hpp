// Every array that enters C++ is checked here: shape and finiteness, with one exact
// ValueError message per problem (tested word for word in tests/).
#pragma once

#include <cmath>
#include <string>

#include <Eigen/Core>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "cartpush/local_coordinates.hpp"

namespace cartpush::bind {

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

inline std::string shape_str(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) {
    if (i) s += ", ";
    s += std::to_string(a.shape(i));
  }
  return s + (a.ndim() == 1 ? ",)" : ")");
}

inline std::string expected_str(py::ssize_t rows, py::ssize_t cols) {
  return cols < 0 ? "(" + std::to_string(rows) + ",)" : "(" + std::to_string(rows) + ", " + std::to_string(cols) + ")";
}

inline Array to_array(const py::handle& obj, const char* name) {
  Array a = Array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw py::value_error(std::string(name) + " must be an array of numbers");
  }
  return a;
}

inline void check_finite(const Array& a, const char* name) {
  const double* p = a.data();
  const py::ssize_t n = a.size();  // once: size() multiplies the shape on every call
  for (py::ssize_t i = 0; i < n; ++i) {
    if (!std::isfinite(p[i])) {
      throw py::value_error(std::string(name) + " must be finite, got " + (std::isnan(p[i]) ? "nan" : "inf") +
                            " at index " + std::to_string(i));
    }
  }
}

// A finite vector of exactly N entries.
template <int N>
Eigen::Matrix<double, N, 1> vector_arg(const py::handle& obj, const char* name) {
  const Array a = to_array(obj, name);
  if (a.ndim() != 1 || a.shape(0) != N) {
    throw py::value_error(std::string(name) + " must have shape " + expected_str(N, -1) + ", got " + shape_str(a));
  }
  check_finite(a, name);
  return Eigen::Map<const Eigen::Matrix<double, N, 1>>(a.data());
}

// A finite (rows, N) array with any number of rows >= 1, viewed row-major.
template <int N>
Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, N, Eigen::RowMajor>> rows_arg(const Array& a,
                                                                                     const char* name) {
  if (a.ndim() != 2 || a.shape(1) != N || a.shape(0) < 1) {
    throw py::value_error(std::string(name) + " must have shape (n, " + std::to_string(N) + ") with n >= 1, got " +
                          shape_str(a));
  }
  check_finite(a, name);
  return {a.data(), a.shape(0), N};
}

template <class Derived>
py::array_t<double> to_numpy(const Eigen::MatrixBase<Derived>& m) {
  using Plain = typename Derived::PlainObject;
  const Plain v = m;
  if (Plain::ColsAtCompileTime == 1) {
    py::array_t<double> out(v.rows());
    for (Eigen::Index i = 0; i < v.rows(); ++i) out.mutable_at(i) = v(i);
    return out;
  }
  py::array_t<double> out({v.rows(), v.cols()});
  auto w = out.mutable_unchecked<2>();
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    for (Eigen::Index j = 0; j < v.cols(); ++j) w(i, j) = v(i, j);
  return out;
}

inline Side side_arg(const std::string& side) {
  if (side == "left") return Side::kLeft;
  if (side == "right") return Side::kRight;
  throw py::value_error("side must be 'left' or 'right', got '" + side + "'");
}

// A value as an error message shows it.
inline std::string shown(const py::handle& v) { return py::repr(v).cast<std::string>(); }

// A Python number (not a bool) as a finite double, else a ValueError naming the argument
// (pybind's own cast would raise a multi-line TypeError).
inline double scalar_arg(const py::handle& v, const std::string& name) {
  if (PyBool_Check(v.ptr()) || !(PyFloat_Check(v.ptr()) || PyIndex_Check(v.ptr()))) {
    throw py::value_error(name + " must be a number, got " + shown(v));
  }
  const double x = PyFloat_AsDouble(v.ptr());
  if (PyErr_Occurred()) {
    PyErr_Clear();
    throw py::value_error(name + " is out of range, got " + shown(v));
  }
  if (!std::isfinite(x)) throw py::value_error(name + " must be finite, got " + shown(v));
  return x;
}

inline void check_finite_scalar(double v, const char* name) {
  if (!std::isfinite(v)) throw py::value_error(std::string(name) + " must be finite, got " + (std::isnan(v) ? "nan" : "inf"));
}

}  // namespace cartpush::bind
