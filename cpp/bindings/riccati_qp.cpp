// The OCP QP solver of the real-time iteration (cartpush.planning.rti wraps it). Every array
// is checked where it enters; the solve runs without the GIL.
#include <memory>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "arrays.hpp"
#include "cartpush/riccati_qp.hpp"

namespace cartpush::bind {

namespace {

using planning::QpOptions;
using planning::QpResult;
using planning::RiccatiQp;

std::string shape_of(const std::vector<py::ssize_t>& dims) {
  std::string s = "(";
  for (size_t i = 0; i < dims.size(); ++i) s += (i ? ", " : "") + std::to_string(dims[i]);
  return s + (dims.size() == 1 ? ",)" : ")");
}

Array shaped(const py::handle& obj, const char* name, const std::vector<py::ssize_t>& dims, bool finite = true) {
  Array a = to_array(obj, name);
  bool ok = a.ndim() == static_cast<py::ssize_t>(dims.size());
  for (size_t i = 0; ok && i < dims.size(); ++i) ok = a.shape(i) == dims[i];
  if (!ok) throw py::value_error(std::string(name) + " must have shape " + shape_of(dims) + ", got " + shape_str(a));
  if (finite) check_finite(a, name);
  return a;
}

struct Qp {
  int nx = 0, nu = 0, n = 0;
  std::vector<int> ng;
  RiccatiQp qp;
};

}  // namespace

void bind_riccati_qp(py::module_& m) {
  py::class_<Qp>(m, "RiccatiQp",
                 "Interior-point solver (Mehrotra, Riccati) for the OCP QP: per stage k < N, z = (x, u),\n"
                 "min 1/2 z'Hz + h'z, x' = Ax + Bu + b, lg <= Gz <= ug; the last stage z = x.")
      .def(py::init([](int nx, int nu, const std::vector<int>& ng) {
             auto q = std::make_unique<Qp>();
             q->qp.resize(nx, nu, ng);  // std::invalid_argument (ValueError) on bad sizes
             q->nx = nx, q->nu = nu, q->n = static_cast<int>(ng.size()) - 1, q->ng = ng;
             return q;
           }),
           py::arg("nx"), py::arg("nu"), py::arg("ng"))
      .def_property_readonly("horizon", [](const Qp& q) { return q.n; })
      .def(
          "solve",
          [](Qp& q, const py::handle& x0, const py::handle& A, const py::handle& B, const py::handle& b,
             const py::handle& H, const py::handle& h, const py::handle& HN, const py::handle& hN, const py::handle& G,
             const py::handle& lg, const py::handle& ug, const py::handle& GN, const py::handle& lgN,
             const py::handle& ugN, const py::handle& z, const py::handle& zN, int max_iter, double tol, double mu0, double screen) {
            const py::ssize_t n = q.n, nx = q.nx, nu = q.nu, nz = nx + nu;
            py::ssize_t rows = 0;
            for (int k = 0; k < q.n; ++k) rows += q.ng[k];
            const py::ssize_t rows_n = q.ng[q.n];
            const Array ax0 = shaped(x0, "x0", {nx}), aA = shaped(A, "A", {n, nx, nx}), aB = shaped(B, "B", {n, nx, nu});
            const Array ab = shaped(b, "b", {n, nx}), aH = shaped(H, "H", {n, nz, nz}), ah = shaped(h, "h", {n, nz});
            const Array aHN = shaped(HN, "HN", {nx, nx}), ahN = shaped(hN, "hN", {nx});
            const Array aG = shaped(G, "G", {rows, nz}), alg = shaped(lg, "lg", {rows}, false);
            const Array aug = shaped(ug, "ug", {rows}, false), aGN = shaped(GN, "GN", {rows_n, nx});
            const Array algN = shaped(lgN, "lgN", {rows_n}, false), augN = shaped(ugN, "ugN", {rows_n}, false);
            const Array az = shaped(z, "z", {n, nz}), azN = shaped(zN, "zN", {nx});
            if (max_iter < 1) throw py::value_error("max_iter must be at least 1");
            if (!(tol > 0)) throw py::value_error("tol must be positive");
            if (!(mu0 > 0)) throw py::value_error("mu0 must be positive");
            if (!(screen > 0)) throw py::value_error("screen must be positive");
            const planning::QpData data{ax0.data(), aA.data(),  aB.data(), ab.data(),  aH.data(),   ah.data(),
                                        aHN.data(), ahN.data(), aG.data(), alg.data(), aug.data(),  aGN.data(),
                                        algN.data(), augN.data(), az.data(), azN.data()};
            QpOptions opt;
            opt.max_iter = max_iter, opt.tol = tol, opt.mu0 = mu0, opt.screen = screen;
            Array zs({n, nz}), zn(nx);
            QpResult res;
            {
              py::gil_scoped_release release;
              res = q.qp.solve(data, zs.mutable_data(), zn.mutable_data(), opt);
            }
            py::dict out;
            out["z"] = zs, out["zN"] = zn, out["success"] = res.success, out["iterations"] = res.iterations;
            out["mu"] = res.mu, out["residual"] = res.residual, out["status"] = res.status;
            out["rounds"] = res.rounds, out["sides"] = res.sides;
            return out;
          },
          py::arg("x0"), py::arg("A"), py::arg("B"), py::arg("b"), py::arg("H"), py::arg("h"), py::arg("HN"),
          py::arg("hN"), py::arg("G"), py::arg("lg"), py::arg("ug"), py::arg("GN"), py::arg("lgN"), py::arg("ugN"),
          py::arg("z"), py::arg("zN"), py::arg("max_iter") = 50, py::arg("tol") = 1e-7, py::arg("mu0") = QpOptions{}.mu0,
          py::arg("screen") = QpOptions{}.screen,
          "Solves from the start z, zN (x0 replaces the first state). A side of an inequality whose\n"
          "margin at the start is `screen` or more is left out, checked at the solution and added\n"
          "(the QP solved again) if violated. Returns {z, zN, success, iterations, mu, residual,\n"
          "status, rounds, sides}.");
}

}  // namespace cartpush::bind
