// Hybrid A* on the truck-trailer model (the paper's global planner), over a grid of
// obstacle distances: the search of cartpush.navigation.hybrid_astar, in C++.
//
// The state is the cart pose and the hitch angle theta1 (theta2 = 0). Primitives drive the
// cart forward or backward along arcs of a few virtual steering angles (the cart's arc in
// closed form, the hitch tabulated from RK4 of its own ODE); a primitive is kept if |theta1| stays within
// its limit and both capsules (the cart's and the base's) stay clear of the obstacles. The
// heuristic is the larger of the straight-line and an obstacle-aware 2-D distance to the goal
// (obstacle_heuristic.hpp: expanded lazily, as far as the search asks, and kept per goal by
// its caller for re-plans; a start it does not reach is refused before any search) and,
// near the goal, the free-space cost of the turns the goal needs (free_space_heuristic.hpp);
// without that table, the 2-D distance plus half the turn still to make. Every few expansions a goal shot (pure pursuit toward the goal pose,
// forward) and, if it fails, the analytic expansion (the cart's Reeds-Shepp path, forward and
// backward, the hitch integrated along it), each checked like a primitive, end the search. An optional traversal cost per
// cell (0 free ... 1 at the inscribed radius) makes paths keep their distance where there is
// room. Optionally a primitive that keeps less than the margin (but clears) is kept at a
// squeeze cost, so one search keeps the margin wherever that costs less; and the heuristic
// may be weighted (weighted A*). The search ends at a time budget or an expansion limit.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <set>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace cartpush::planning {

using TtState = std::array<double, 4>;  // x_c, y_c, theta_c, theta1

// The grid the search reads: distance (m) from each cell's centre to the nearest obstacle
// cell's centre, row-major, row = floor(v / resolution), col = floor(u / resolution) in the
// map frame rotated by origin_yaw (map_server's convention); optional traversal cost per cell.
// The grid does not own its cells: they belong to the caller (a costmap's arrays, held by
// the SearchGrid that binds them), who keeps them alive and unchanged while it is used.
struct DistanceGrid {
  int rows = 0, cols = 0;
  double resolution = 0.05;
  double origin_x = 0.0, origin_y = 0.0, origin_yaw = 0.0;
  const double* distance = nullptr;  // rows * cols values
  const double* cost = nullptr;      // nullptr, or rows * cols values in [0, 1]
  double cos_yaw = 1.0, sin_yaw = 0.0;  // of origin_yaw (set_frame): every look-up uses them
  double inv_resolution = 20.0;          // 1 / resolution (set_frame)

  void set_frame(double resolution, double x, double y, double yaw);

  // The cell of a world point; false outside the grid. Inline: the search's inner loop.
  bool cell(double x, double y, int& r, int& c) const {
    const double dx = x - origin_x, dy = y - origin_y;
    // by the reciprocal (a division costs the search's inner loop a fifth of its time): a point
    // within a rounding of a cell boundary may land in the cell beside the map's world_to_cell's
    const double u = (cos_yaw * dx + sin_yaw * dy) * inv_resolution, v = (-sin_yaw * dx + cos_yaw * dy) * inv_resolution;
    // floor is truncation for non-negative values (and a library call without SSE4.1)
    if (!(u >= 0.0 && v >= 0.0 && u < cols && v < rows)) return false;
    r = static_cast<int>(v), c = static_cast<int>(u);
    return true;
  }
  double clearance(double x, double y) const {  // 0 outside the grid
    int r, c;
    return cell(x, y, r, c) ? distance[static_cast<size_t>(r) * cols + c] : 0.0;
  }
  double cost_at(double x, double y) const;    // 0 without a cost grid, 1 outside it
};

// (-pi, pi], as cartpush.planning.geometry.wrap.
double wrap(double a);

// A search state's cell in (x, y, heading, hitch) at given cell sizes (Python's round: half
// to even, as nearbyint): what a search's closed set holds.
struct Key {
  long x, y, th, h;
  bool operator==(const Key& o) const { return x == o.x && y == o.y && th == o.th && h == o.h; }
};
// The cells a search has closed: each packed into 64 bits relative to an origin cell (22 bits
// each way in x and y, 10 in heading and hitch: any state of a map of 600 km at 15 cm cells),
// in a table of a power of two slots, open addressing, at most half full (no allocation a cell,
// and a table a quarter the size of whole keys: a search looks a cell up for every primitive it
// tries). A cell that does not fit (parameters far from any search's) is kept beside the table.
class ClosedSet {
 public:
  explicit ClosedSet(const Key& origin = {0, 0, 0, 0}, size_t expected = 1024);
  void reset(const Key& origin);  // empty, about another origin; the table kept as large as it grew
  size_t bytes() const { return slots_.capacity() * sizeof(std::uint64_t); }
  bool contains(const Key& k) const;
  bool insert(const Key& k);  // false if it was there already
  size_t size() const { return size_ + overflow_.size(); }

 private:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};  // no packed cell (its fields stop short of all ones)
  bool pack(const Key& k, std::uint64_t& packed) const;      // false: k does not fit
  size_t find(std::uint64_t packed) const;                   // its slot, or the empty one where it would go
  void grow();
  Key origin_;
  std::vector<std::uint64_t> slots_;
  size_t mask_ = 0, size_ = 0;
  std::set<std::array<long, 4>> overflow_;
};

Key state_key(const std::array<double, 4>& s, double xy_res, double th_res, double hitch_res);

struct CapsuleShape {
  double offset, lateral, half_length, radius;
};

struct ChainShape {
  double l1 = 0.5;               // cart axle C to link-1 joint
  double radius = 0.3;           // R: link 1 (theta2 = 0)
  double r_f = 0.3;              // Joint1 to the base axle
  // Each body's capsules: a centre `offset` ahead of the body's axle midpoint along its
  // heading and `lateral` to its left; the paper's cart and base have one each.
  std::vector<CapsuleShape> cart_capsules{{0.0, 0.0, 0.35, 0.25}};
  std::vector<CapsuleShape> base_capsules{{0.0, 0.0, 0.35, 0.2}};
  double cart_half_width = 0.25;  // the cart's capsules either side of its centre line
  double theta1_max = 1.0;
};

struct SearchParams {
  double step = 0.02;       // m of cart travel per integration step
  double primitive = 0.4;   // m per primitive
  std::vector<double> alphas{-0.45, -0.2, 0.0, 0.2, 0.45};  // rad of virtual steering
  double xy_res = 0.15, th_res = 0.17453292519943295, hitch_res = 0.15;
  double reverse_cost = 2.0, gear_change_cost = 0.5, steer_cost = 0.2;
  double cost_weight = 0.0;  // x the mean traversal cost along a primitive, per metre
  int shot_every = 20;
  double rs_radius = 0.0;  // the Reeds-Shepp expansion's turning radius (0: none)
  double rs_reach = 8.0;   // m: tried from nodes this close to the goal
  double margin = 0.0;       // m both bodies keep beyond their capsules
  // per m of cart travel where the bodies keep less than `margin` (but clear the obstacles):
  // with it, the search keeps the margin where that costs less than the squeeze would and
  // squeezes through only where it must; without it (0), a primitive must keep the margin
  double squeeze_cost = 0.0;
  // f = g + weight x h: above 1, a path of cost within about that factor of the least, found
  // in far fewer expansions (weighted A*; the heuristic is not an exact lower bound anyway)
  double heuristic_weight = 1.0;
  // m: the obstacle heuristic's cells, a whole number of the map's (0: the map's own)
  double heuristic_cell = 0.0;
  double goal_tol_xy = 0.25, goal_tol_th = 0.25;
  int max_expansions = 1000000;
  double time_budget_s = 5.0;
};

struct SearchResult {
  bool found = false;
  bool heuristic_reused = false;  // the obstacle heuristic came from an earlier search to this goal
  size_t heuristic_cells = 0;     // cells of the obstacle heuristic closed when the search ended
  bool disconnected = false;  // refused before any search: the 2-D distance does not reach the start
  std::vector<TtState> path;
  std::string message;  // why not, when not found
  int expansions = 0;
  double elapsed_ms = 0.0;
};

// One search motion (a direction and a steering angle): the cart's arc in the start's frame
// per integration step, tabulated once; `roll` gives its states from a start state.
// The hitch angle obeys a scalar ODE of itself alone: its trajectory over a primitive is
// tabulated too, over its initial value (kHitchGrid rad apart, linear interpolation; RK4 per
// step as tt_step does; a grid point's row when first used), for initial values within
// theta1_max + 0.1 (else integrated).
constexpr double kHitchGrid = 2.5e-4;

// The trigonometry of a rolled state that the footprint check needs: the cosine and sine of
// the cart's heading and of the hitch angle.
struct StateTrig {
  double cos_c, sin_c, cos_h, sin_h;
};

struct Motion {
  double direction, alpha, w_c;
  std::vector<double> dx, dy, dyaw, cos_dyaw, sin_dyaw;
  double h_lo = 0.0;
  int n_grid = 0;
  Motion(double direction, double alpha, const SearchParams& p, const ChainShape& g);
  void roll(const TtState& s, std::vector<TtState>& out) const;  // with the step and shape it was built for
  // roll from s whose heading's cosine and sine are given, with each state's trigonometry
  // (the cart's heading by rotation, the hitch's interpolated from its table like the hitch)
  void roll(const TtState& s, double cos_c, double sin_c, std::vector<TtState>& out, std::vector<StateTrig>& trig) const;
  // The last state alone (what roll ends at), and whether the hitch is tabulated from s.
  TtState end(const TtState& s, double cos_c, double sin_c, bool& tabulated) const;
  // Where a start's hitch is read from the tables (rows lo and hi, weight f of hi): what the
  // checks below take, found once a primitive.
  struct HitchRows {
    size_t lo, hi;
    double f;
  };
  bool rows_for(double hitch, HitchRows& at) const;  // false: beyond the tables
  TtState end(const TtState& s, double cos_c, double sin_c, const HitchRows& at) const;
  // How both bodies clear at every second state of `rolled` (roll's output), after the first:
  // 2, all by `margin` beyond their capsules; 1, all by `least_margin` (at most `margin`); 0, not.
  int clearance(const DistanceGrid& grid, const std::vector<TtState>& rolled, const std::vector<StateTrig>& trig,
                double margin, double least_margin) const;
  // clearance() of the states roll() would give from s (its hitch tabulated, at `at`), each
  // made only when it is looked at (the end first).
  int clearance_from(const DistanceGrid& grid, const TtState& s, double cos_c, double sin_c, const HitchRows& at,
                     double margin, double least_margin) const;
  // Whether every capsule stays clear by the margin all along the primitive from a state, without
  // looking at its states: `slack` (capsule_slack of the state, the cart's capsules then the
  // base's) against how far each capsule's centre can move along it; `hitch_change`, the hitch's
  // from the start to the end (tabulated: it moves one way).
  bool clear_throughout(const std::vector<double>& slack, double hitch_change) const;
  // The sum of the traversal cost (cost_at) over the states roll() would give from s, after the first.
  double cost_sum_from(const DistanceGrid& grid, const TtState& s, double cos_c, double sin_c) const;

 private:
  void state_at(size_t k, const TtState& s, double c, double sn, const HitchRows& at, TtState& out,
                StateTrig& trig) const;
  // the offset of grid point i's row in the tables, tabulated on first use
  size_t row(size_t i) const {
    return row_done[i].load(std::memory_order_acquire) ? i * dx.size() : tabulate(i);  // mostly done already
  }
  size_t tabulate(size_t i) const;
  double step = 0.02;
  ChainShape shape;
  // How far each capsule's centre moves from the start, at most, along the primitive: the cart's
  // (the same from every state); link 1's joint's, to which a base capsule's centre adds its
  // lever (from the joint) x how far the base turns.
  std::vector<double> cart_reach, base_lever;
  double joint_reach = 0.0;
  // [grid point][step]: the hitch and its cosine and sine; allocated, not touched, up front
  // (the memory of a row is used once the row is)
  std::unique_ptr<double[]> hitch, cos_hitch, sin_hitch;
  mutable std::unique_ptr<std::once_flag[]> row_ready;
  mutable std::unique_ptr<std::atomic<bool>[]> row_done;  // set once a row is written (read without a lock)
};

// The search's motions for these parameters (tabulated once, reused while they stay the same;
// safe to call from several threads).
std::shared_ptr<const std::vector<Motion>> motions_for(const SearchParams& p, const ChainShape& g);

// d/ds of (x_c, y_c, theta_c, theta1) per metre of cart travel in `direction` (+1 / -1).
TtState tt_rate(const TtState& s, double direction, double alpha, const ChainShape& g);
// RK4 over cart travel ds: cartpush.navigation.hybrid_astar.tt_step.
TtState tt_step(const TtState& s, double direction, double alpha, double ds, const ChainShape& g);
// The states of one primitive from s (steps + 1 of them, s first).
std::vector<TtState> primitive(const TtState& s, double direction, double alpha, const SearchParams& p,
                               const ChainShape& g);
// How far the point (x, y) may move with its cell still farther than `beyond` from every
// obstacle (by the distances' Lipschitz bound between cell centres) and on the grid.
double room(const DistanceGrid& grid, double x, double y, double beyond);
// For each capsule of both bodies at state s (the cart's, then the base's; t: s's trigonometry):
// how far its centre may move (turning any way) with the capsule still clear by `margin`
// beyond its radius, by the distances' Lipschitz bound, and on the grid; negative: not even here.
void capsule_slack(const DistanceGrid& grid, const ChainShape& g, const TtState& s, const StateTrig& t, double margin,
                   std::vector<double>& slack);
// Every capsule of both bodies, for every state, clear by more than its radius + margin + half a cell.
bool footprints_clear(const DistanceGrid& grid, const ChainShape& g, const TtState* states, size_t n,
                      double margin);
class ObstacleHeuristic;
class FreeSpaceTable;

// The search from start to the goal pose. `cached`: the obstacle heuristic to this goal's
// cell for this grid (ObstacleHeuristic with the chain's cart_half_width and the params'
// cost_weight), held by the caller to be reused by later searches to the same goal; the
// search makes its own when it is null (or does not fit: another goal cell or weight).
// `free_space`: the free-space heuristic's table for this chain and these parameters (the
// heuristic is the larger of it and the obstacle heuristic where the table reaches; without
// it, the obstacle heuristic plus half the turn still to make at the tightest radius).
SearchResult plan(const DistanceGrid& grid, const ChainShape& g, const SearchParams& p, const TtState& start,
                  const std::array<double, 3>& goal, ObstacleHeuristic* cached = nullptr,
                  const FreeSpaceTable* free_space = nullptr);

}  // namespace cartpush::planning
