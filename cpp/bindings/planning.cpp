// The global planner: Hybrid A* on the truck-trailer model (cartpush.navigation.hybrid_astar
// wraps it). Arrays are checked where they enter; the search runs without the GIL.
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "cartpush/distance_transform.hpp"
#include "cartpush/free_space_heuristic.hpp"
#include "cartpush/hybrid_astar.hpp"
#include "cartpush/obstacle_heuristic.hpp"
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

// A costmap's grids bound for the search: the arrays are checked once and held (not copied:
// a C-contiguous float64 array is used where it is), with the obstacle heuristics of the
// last few goals, so that a re-plan to the same goal reuses what the earlier search expanded.
class SearchGrid {
 public:
  static constexpr size_t kGoals = 4;  // heuristics kept, the most recently used

  SearchGrid(const py::handle& distance, double resolution, const py::handle& origin, const py::handle& cost) {
    distance_ = checked(distance, "distance");
    if (distance_.ndim() != 2 || distance_.shape(0) < 1 || distance_.shape(1) < 1)
      throw py::value_error("distance must be a 2-D grid");
    if (!(std::isfinite(resolution) && resolution > 0)) throw py::value_error("resolution must be positive");
    grid.rows = static_cast<int>(distance_.shape(0)), grid.cols = static_cast<int>(distance_.shape(1));
    const auto o = vector_of<3>(origin, "origin");
    grid.set_frame(resolution, o[0], o[1], o[2]);
    const double* d = distance_.data();
    const size_t n = static_cast<size_t>(distance_.size());
    for (size_t i = 0; i < n; ++i)
      if (std::isnan(d[i]) || d[i] < 0) throw py::value_error("distance must be non-negative (inf: no obstacle)");
    grid.distance = d;
    if (!cost.is_none()) {
      cost_ = checked(cost, "cost");
      if (cost_.ndim() != 2 || cost_.shape(0) != distance_.shape(0) || cost_.shape(1) != distance_.shape(1))
        throw py::value_error("cost must have the distance grid's shape");
      const double* c = cost_.data();
      for (size_t i = 0; i < n; ++i)
        if (!(c[i] >= 0.0 && c[i] <= 1.0)) throw py::value_error("cost must be within [0, 1]");
      grid.cost = c;
    }
  }

  SearchResult plan(const TtState& start, const std::array<double, 3>& goal, const ChainShape& shape,
                    const SearchParams& params, const planning::FreeSpaceTable* free_space) {
    std::shared_ptr<planning::ObstacleHeuristic> h = heuristic_for(goal, shape, params);
    if (!h) return planning::plan(grid, shape, params, start, goal, nullptr, free_space);  // the goal is off the grid
    const std::lock_guard<std::mutex> hold(h->mutex);  // one search at a time reads it
    return planning::plan(grid, shape, params, start, goal, h.get(), free_space);
  }

  size_t cached_goals() {
    const std::lock_guard<std::mutex> lock(mutex_);
    return heuristics_.size();
  }

  DistanceGrid grid;

 private:
  std::shared_ptr<planning::ObstacleHeuristic> heuristic_for(const std::array<double, 3>& goal, const ChainShape& shape,
                                                             const SearchParams& params) {
    int r, c;
    if (!grid.cell(goal[0], goal[1], r, c)) return nullptr;
    const double weight = grid.cost ? params.cost_weight : 0.0;
    const int factor = planning::ObstacleHeuristic::factor_for(grid.resolution, params.heuristic_cell);
    const std::lock_guard<std::mutex> lock(mutex_);
    for (auto it = heuristics_.begin(); it != heuristics_.end(); ++it) {
      const auto& h = *it;
      if (h->fits(r, c, shape.cart_half_width, weight, factor)) {
        auto found = h;
        heuristics_.erase(it);
        heuristics_.push_back(found);  // the most recently used last
        return found;
      }
    }
    heuristics_.push_back(
        std::make_shared<planning::ObstacleHeuristic>(grid, shape.cart_half_width, weight, r, c, factor));
    if (heuristics_.size() > kGoals) heuristics_.erase(heuristics_.begin());
    return heuristics_.back();
  }

  Array distance_, cost_;
  std::mutex mutex_;
  std::vector<std::shared_ptr<planning::ObstacleHeuristic>> heuristics_;
};

py::array_t<double> states_array(const std::vector<TtState>& states);

py::dict result_dict(const SearchResult& r) {
  py::dict out;
  out["found"] = r.found;
  out["disconnected"] = r.disconnected;
  out["path"] = states_array(r.path);
  out["message"] = r.message;
  out["expansions"] = r.expansions;
  out["elapsed_ms"] = r.elapsed_ms;
  out["heuristic_reused"] = r.heuristic_reused;
  out["heuristic_cells"] = r.heuristic_cells;
  return out;
}

void check_params(const SearchParams& params) {
  if (params.alphas.empty()) throw py::value_error("alphas must not be empty");
  if (params.alphas.size() > 1000) throw py::value_error("alphas must be at most 1000 steering angles");
  if (!(params.heuristic_weight >= 1.0 && std::isfinite(params.heuristic_weight)))
    throw py::value_error("heuristic_weight must be finite and at least 1");
  if (!(params.squeeze_cost >= 0.0 && std::isfinite(params.squeeze_cost)))
    throw py::value_error("squeeze_cost must be finite and non-negative");
  if (!(params.heuristic_cell >= 0.0 && params.heuristic_cell <= 10.0))
    throw py::value_error("heuristic_cell must be within [0, 10] m");
}

SearchResult plan_on(SearchGrid& grid, const py::handle& start, const py::handle& goal, const ChainShape& shape,
                     const SearchParams& params, const planning::FreeSpaceTable* free_space) {
  const TtState s = vector_of<4>(start, "start");
  const auto g = vector_of<3>(goal, "goal");
  check_params(params);
  py::gil_scoped_release release;
  return grid.plan(s, g, shape, params, free_space);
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
      .def_readwrite("squeeze_cost", &SearchParams::squeeze_cost)
      .def_readwrite("heuristic_weight", &SearchParams::heuristic_weight)
      .def_readwrite("heuristic_cell", &SearchParams::heuristic_cell)
      .def_readwrite("goal_tol_xy", &SearchParams::goal_tol_xy)
      .def_readwrite("goal_tol_th", &SearchParams::goal_tol_th)
      .def_readwrite("max_expansions", &SearchParams::max_expansions)
      .def_readwrite("time_budget_s", &SearchParams::time_budget_s);

  py::class_<SearchGrid>(m, "SearchGrid",
                         "A costmap's distance (and traversal cost) grids bound for the global search: checked "
                         "once, held without a copy (keep them unchanged), with the obstacle heuristics of the "
                         "last few goals for re-plans to the same goal.")
      .def(py::init<const py::handle&, double, const py::handle&, const py::handle&>(), py::arg("distance"),
           py::arg("resolution"), py::arg("origin"), py::arg("cost") = py::none())
      .def(
          "plan",
          [](SearchGrid& grid, const py::handle& start, const py::handle& goal, const ChainShape& shape,
             const SearchParams& params, const planning::FreeSpaceTable* free_space) {
            return result_dict(plan_on(grid, start, goal, shape, params, free_space));
          },
          py::arg("start"), py::arg("goal"), py::arg("shape"), py::arg("params"), py::arg("free_space") = nullptr,
          "Hybrid A* from start (x_c, y_c, theta_c, theta1) to the goal cart pose (as hybrid_astar), "
          "reusing the obstacle heuristic of an earlier search to the same goal cell; `free_space`: "
          "the free-space heuristic's table (FreeSpaceTable.build) for this shape and these params.")
      .def(
          "obstacle_heuristic",
          [](SearchGrid& grid, const py::handle& goal_xy, const py::handle& cells, double blocked_within,
             double cost_weight, double cell) {
            const auto goal = vector_of<2>(goal_xy, "goal");
            py::array_t<long, py::array::c_style | py::array::forcecast> rc = py::array_t<long>::ensure(cells);
            if (!rc || rc.ndim() != 2 || rc.shape(1) != 2) throw py::value_error("cells must be (n, 2) rows and columns");
            int r0, c0;
            if (!grid.grid.cell(goal[0], goal[1], r0, c0)) throw py::value_error("goal must be on the grid");
            const py::ssize_t n = rc.shape(0);
            py::array_t<double> out(n);
            auto m = rc.unchecked<2>();
            for (py::ssize_t i = 0; i < n; ++i)
              if (m(i, 0) < 0 || m(i, 0) >= grid.grid.rows || m(i, 1) < 0 || m(i, 1) >= grid.grid.cols)
                throw py::value_error("cells must be on the grid");
            if (!(cell >= 0.0 && cell <= 10.0)) throw py::value_error("cell must be within [0, 10] m");
            planning::ObstacleHeuristic h(grid.grid, blocked_within, cost_weight, r0, c0,
                                          planning::ObstacleHeuristic::factor_for(grid.grid.resolution, cell));
            if (n) h.aim(static_cast<int>(m(0, 0)), static_cast<int>(m(0, 1)));
            for (py::ssize_t i = 0; i < n; ++i) out.mutable_at(i) = h.at(static_cast<int>(m(i, 0)), static_cast<int>(m(i, 1)));
            return out;
          },
          py::arg("goal"), py::arg("cells"), py::arg("blocked_within"), py::arg("cost_weight"), py::arg("cell") = 0.0,
          "The search's obstacle heuristic (m to the goal's cell, inf where it does not reach) at (row, "
          "col) map cells, on cells of about `cell` m (0: the map's), from a heuristic of its own aimed "
          "at the first cell.")
      .def_property_readonly("cached_goals", &SearchGrid::cached_goals, "goals whose obstacle heuristic is kept")
      .def_property_readonly("shape", [](const SearchGrid& g) { return py::make_tuple(g.grid.rows, g.grid.cols); });

  py::class_<planning::FreeSpaceTable>(
      m, "FreeSpaceTable",
      "The global search's free-space heuristic: the least cost of its own primitives from a state "
      "with the hitch straight to each goal pose within `reach` (cpp/include/cartpush/free_space_heuristic.hpp).")
      .def(py::init([](double reach, const py::handle& values) {
             using F = py::array_t<float, py::array::c_style | py::array::forcecast>;
             F v = F::ensure(values);
             if (!v) {
               PyErr_Clear();
               throw py::value_error("values must be an array of numbers");
             }
             try {
               return planning::FreeSpaceTable(reach, std::vector<float>(v.data(), v.data() + v.size()));
             } catch (const std::invalid_argument& err) {
               throw py::value_error(err.what());
             }
           }),
           py::arg("reach"), py::arg("values"), "A table of values as `values` gives them (from a file).")
      .def_static(
          "build",
          [](const ChainShape& shape, const SearchParams& params, double reach) {
            if (!(std::isfinite(reach) && reach > 0 && reach <= 20)) throw py::value_error("reach must be in (0, 20] m");
            check_params(params);
            py::gil_scoped_release release;
            return planning::FreeSpaceTable::build(shape, params, reach);
          },
          py::arg("shape"), py::arg("params"), py::arg("reach"), "The table for goals within `reach` m (each axis).")
      .def("at", &planning::FreeSpaceTable::at, py::arg("dx"), py::arg("dy"), py::arg("dtheta"),
           "The cost to a goal at (dx, dy) in the state's frame with heading dtheta relative to it.")
      .def_property_readonly("reach", &planning::FreeSpaceTable::reach)
      .def_property_readonly_static("lattice", [](const py::object&) {
        using T = planning::FreeSpaceTable;  // what a table's values depend on besides the chain and params
        return py::make_tuple(T::kCell, T::kHeading, T::kHeadings, T::kLatticeXy, T::kLatticeHeading, T::kLatticeHitch);
      })
      .def_property_readonly("values", [](const planning::FreeSpaceTable& t) {
        const auto& v = t.values();
        py::array_t<float> out(static_cast<py::ssize_t>(v.size()));
        std::copy(v.begin(), v.end(), out.mutable_data());
        return out;
      });

  m.def(
      "hybrid_astar",
      [](const py::handle& distance, double resolution, const py::handle& origin, const py::handle& start,
         const py::handle& goal, const ChainShape& shape, const SearchParams& params, const py::handle& cost) {
        SearchGrid grid(distance, resolution, origin, cost);
        return result_dict(plan_on(grid, start, goal, shape, params, nullptr));
      },
      py::arg("distance"), py::arg("resolution"), py::arg("origin"), py::arg("start"), py::arg("goal"),
      py::arg("shape"), py::arg("params"), py::arg("cost") = py::none(),
      "Hybrid A* from start (x_c, y_c, theta_c, theta1) to the goal cart pose over a grid of "
      "obstacle distances (m). {found, disconnected, path (n, 4), message, expansions, elapsed_ms, "
      "heuristic_reused, heuristic_cells}.");

  m.def(
      "distance_transform",
      [](const py::handle& blocked, double resolution) {
        using Mask = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;
        if (!(std::isfinite(resolution) && resolution > 0)) throw py::value_error("resolution must be positive");
        Mask b = Mask::ensure(blocked);
        if (!b) {
          PyErr_Clear();
          throw py::value_error("blocked must be an array of booleans");
        }
        if (b.ndim() != 2 || b.shape(0) < 1 || b.shape(1) < 1) throw py::value_error("blocked must be a 2-D grid");
        py::array_t<double> out({b.shape(0), b.shape(1)});
        const std::uint8_t* in = b.data();
        double* o = out.mutable_data();
        const int rows = static_cast<int>(b.shape(0)), cols = static_cast<int>(b.shape(1));
        {
          py::gil_scoped_release release;
          planning::distance_transform(in, rows, cols, resolution, o);
        }
        return out;
      },
      py::arg("blocked"), py::arg("resolution"),
      "resolution x the Euclidean distance from each cell's centre to the nearest blocked cell's "
      "centre (0 on blocked cells, inf everywhere if none is): scipy.ndimage.distance_transform_edt("
      "~blocked) x resolution, in O(cells) time and memory.");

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
        const SearchGrid grid(distance, resolution, origin, py::none());
        std::vector<TtState> s;
        for (const py::handle& row : py::iter(states)) s.push_back(vector_of<4>(row, "state"));
        return planning::footprints_clear(grid.grid, shape, s.data(), s.size(), margin);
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
