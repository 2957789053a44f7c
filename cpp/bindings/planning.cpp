// The global planner: Hybrid A* on the truck-trailer model (cartpush.navigation.hybrid_astar
// wraps it). Arrays are checked where they enter; the search runs without the GIL.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "cartpush/hybrid_astar.hpp"
#include "cartpush/reeds_shepp.hpp"

namespace py = pybind11;

namespace cartpush::bind {

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using planning::ChainShape;
using planning::DistanceGrid;
using planning::SearchParams;
using planning::SearchResult;
using planning::TtState;

Array checked(const py::handle& obj, const char* name) {
  Array a = Array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw py::value_error(std::string(name) + " must be an array of numbers");
  }
  return a;
}

template <size_t N>
std::array<double, N> vector_of(const py::handle& obj, const char* name) {
  Array a = checked(obj, name);
  if (a.ndim() != 1 || a.shape(0) != static_cast<py::ssize_t>(N))
    throw py::value_error(std::string(name) + " must have " + std::to_string(N) + " values");
  std::array<double, N> out;
  for (size_t i = 0; i < N; ++i) {
    out[i] = a.at(i);
    if (!std::isfinite(out[i])) throw py::value_error(std::string(name) + " must be finite");
  }
  return out;
}

DistanceGrid grid_of(const py::handle& distance, double resolution, const py::handle& origin, const py::handle& cost) {
  Array d = checked(distance, "distance");
  if (d.ndim() != 2 || d.shape(0) < 1 || d.shape(1) < 1) throw py::value_error("distance must be a 2-D grid");
  if (!(std::isfinite(resolution) && resolution > 0)) throw py::value_error("resolution must be positive");
  DistanceGrid g;
  g.rows = static_cast<int>(d.shape(0)), g.cols = static_cast<int>(d.shape(1));
  g.resolution = resolution;
  const auto o = vector_of<3>(origin, "origin");
  g.set_origin(o[0], o[1], o[2]);
  g.distance.assign(d.data(), d.data() + d.size());
  for (double v : g.distance)
    if (std::isnan(v) || v < 0) throw py::value_error("distance must be non-negative (inf: no obstacle)");
  if (!cost.is_none()) {
    Array c = checked(cost, "cost");
    if (c.ndim() != 2 || c.shape(0) != d.shape(0) || c.shape(1) != d.shape(1))
      throw py::value_error("cost must have the distance grid's shape");
    g.cost.assign(c.data(), c.data() + c.size());
    for (double v : g.cost)
      if (!(v >= 0.0 && v <= 1.0)) throw py::value_error("cost must be within [0, 1]");
  }
  return g;
}

py::array_t<double> states_array(const std::vector<TtState>& states) {
  py::array_t<double> out({static_cast<py::ssize_t>(states.size()), static_cast<py::ssize_t>(4)});
  auto m = out.mutable_unchecked<2>();
  for (size_t i = 0; i < states.size(); ++i)
    for (int j = 0; j < 4; ++j) m(static_cast<py::ssize_t>(i), j) = states[i][static_cast<size_t>(j)];
  return out;
}

}  // namespace

static std::vector<py::tuple> capsules_out(const std::vector<planning::CapsuleShape>& caps) {
  std::vector<py::tuple> out;
  for (const auto& k : caps) out.push_back(py::make_tuple(k.offset, k.lateral, k.half_length, k.radius));
  return out;
}

// A body's capsules from Python: at least one, each four finite numbers with a positive
// half length and radius.
static std::vector<planning::CapsuleShape> capsules_in(const py::handle& value, const char* name) {
  std::vector<planning::CapsuleShape> out;
  for (const py::handle& item : py::iter(value)) {
    const auto v = item.cast<std::vector<double>>();
    if (v.size() != 4 || !std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); }) || v[2] <= 0.0 ||
        v[3] <= 0.0)
      throw py::value_error(std::string(name) + ": each capsule must be (offset, lateral, half_length, radius), "
                            "finite, with a positive half length and radius");
    out.push_back({v[0], v[1], v[2], v[3]});
  }
  if (out.empty()) throw py::value_error(std::string(name) + ": a body needs at least one capsule");
  return out;
}

void bind_planning(py::module_& m) {
  py::class_<ChainShape>(m, "ChainShape", "The pushing chain as the global search sees it (theta2 = 0).")
      .def(py::init<>())
      .def_readwrite("l1", &ChainShape::l1)
      .def_readwrite("radius", &ChainShape::radius)
      .def_readwrite("r_f", &ChainShape::r_f)
      .def_property("cart_capsules", [](const ChainShape& c) { return capsules_out(c.cart_capsules); },
                    [](ChainShape& c, const py::handle& v) { c.cart_capsules = capsules_in(v, "cart_capsules"); },
                    "[(offset, lateral, half_length, radius)] of the cart's capsules, from its axle midpoint")
      .def_property("base_capsules", [](const ChainShape& c) { return capsules_out(c.base_capsules); },
                    [](ChainShape& c, const py::handle& v) { c.base_capsules = capsules_in(v, "base_capsules"); },
                    "[(offset, lateral, half_length, radius)] of the base's capsules, from its axle midpoint")
      .def_readwrite("cart_half_width", &ChainShape::cart_half_width)
      .def_readwrite("theta1_max", &ChainShape::theta1_max);

  py::class_<SearchParams>(m, "SearchParams", "Hybrid A* parameters (see cartpush.navigation.hybrid_astar).")
      .def(py::init<>())
      .def_readwrite("step", &SearchParams::step)
      .def_readwrite("primitive", &SearchParams::primitive)
      .def_readwrite("alphas", &SearchParams::alphas)
      .def_readwrite("xy_res", &SearchParams::xy_res)
      .def_readwrite("th_res", &SearchParams::th_res)
      .def_readwrite("hitch_res", &SearchParams::hitch_res)
      .def_readwrite("reverse_cost", &SearchParams::reverse_cost)
      .def_readwrite("gear_change_cost", &SearchParams::gear_change_cost)
      .def_readwrite("steer_cost", &SearchParams::steer_cost)
      .def_readwrite("cost_weight", &SearchParams::cost_weight)
      .def_readwrite("shot_every", &SearchParams::shot_every)
      .def_readwrite("rs_radius", &SearchParams::rs_radius)
      .def_readwrite("rs_reach", &SearchParams::rs_reach)
      .def_readwrite("margin", &SearchParams::margin)
      .def_readwrite("goal_tol_xy", &SearchParams::goal_tol_xy)
      .def_readwrite("goal_tol_th", &SearchParams::goal_tol_th)
      .def_readwrite("max_expansions", &SearchParams::max_expansions)
      .def_readwrite("time_budget_s", &SearchParams::time_budget_s);

  m.def(
      "hybrid_astar",
      [](const py::handle& distance, double resolution, const py::handle& origin, const py::handle& start,
         const py::handle& goal, const ChainShape& shape, const SearchParams& params, const py::handle& cost) {
        const DistanceGrid grid = grid_of(distance, resolution, origin, cost);
        const TtState s = vector_of<4>(start, "start");
        const auto g = vector_of<3>(goal, "goal");
        if (params.alphas.empty()) throw py::value_error("alphas must not be empty");
        SearchResult r;
        {
          py::gil_scoped_release release;
          r = planning::plan(grid, shape, params, s, g);
        }
        py::dict out;
        out["found"] = r.found;
        out["disconnected"] = r.disconnected;
        out["path"] = states_array(r.path);
        out["message"] = r.message;
        out["expansions"] = r.expansions;
        out["elapsed_ms"] = r.elapsed_ms;
        return out;
      },
      py::arg("distance"), py::arg("resolution"), py::arg("origin"), py::arg("start"), py::arg("goal"),
      py::arg("shape"), py::arg("params"), py::arg("cost") = py::none(),
      "Hybrid A* from start (x_c, y_c, theta_c, theta1) to the goal cart pose over a grid of "
      "obstacle distances (m). {found, disconnected, path (n, 4), message, expansions, elapsed_ms}.");

  m.def(
      "reeds_shepp",
      [](const py::handle& start, const py::handle& goal, double radius) {
        if (!(std::isfinite(radius) && radius > 0)) throw py::value_error("radius must be positive");
        const planning::RsPath p = planning::reeds_shepp(vector_of<3>(start, "start"), vector_of<3>(goal, "goal"), radius);
        py::list segments;
        for (const auto& s : p.segments) segments.append(py::make_tuple(s.turn > 0 ? "L" : (s.turn < 0 ? "R" : "S"), s.length));
        return py::make_tuple(p.found ? p.length : std::numeric_limits<double>::infinity(), segments);
      },
      py::arg("start"), py::arg("goal"), py::arg("radius"),
      "The shortest Reeds-Shepp path between two poses (x, y, heading) at a turning radius: "
      "(length, [(turn 'L' / 'S' / 'R', signed length), ...]); negative lengths drive backward.");

  m.def(
      "footprints_clear",
      [](const py::handle& distance, double resolution, const py::handle& origin, const py::handle& states,
         const ChainShape& shape, double margin) {
        const DistanceGrid grid = grid_of(distance, resolution, origin, py::none());
        std::vector<TtState> s;
        for (const py::handle& row : py::iter(states)) s.push_back(vector_of<4>(row, "state"));
        return planning::footprints_clear(grid, shape, s.data(), s.size(), margin);
      },
      py::arg("distance"), py::arg("resolution"), py::arg("origin"), py::arg("states"), py::arg("shape"),
      py::arg("margin") = 0.0,
      "The search's own check: every capsule of both bodies clear for every state (x_c, y_c, "
      "theta_c, theta1) (theta2 = 0).");

  m.def(
      "tt_primitive",
      [](const py::handle& state, double direction, double alpha, const ChainShape& shape, const SearchParams& params) {
        return states_array(planning::primitive(vector_of<4>(state, "state"), direction, alpha, params, shape));
      },
      py::arg("state"), py::arg("direction"), py::arg("alpha"), py::arg("shape"), py::arg("params"),
      "The states of one search primitive from state: (steps + 1, 4).");
}

}  // namespace cartpush::bind
