#include "cartpush/hybrid_astar.hpp"
#include "cartpush/free_space_heuristic.hpp"
#include "cartpush/obstacle_heuristic.hpp"
#include "cartpush/reeds_shepp.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <cstdint>
#include <tuple>

namespace cartpush::planning {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

// wrap for an angle within (-3 pi, 3 pi] (a wrapped heading plus less than a turn): no fmod
double wrap_near(double a) {
  if (a > kPi) return a - 2.0 * kPi;
  if (a <= -kPi) return a + 2.0 * kPi;
  return a;
}

// d theta1 / ds of the TT model at cart speed v (+-1) and cart yaw rate w_c = v tan(alpha) / L1
// (the cart's yaw rate minus the base's).
double hitch_rate(double th1, double v, double w_c, const ChainShape& g) {
  const double w0 = (v * std::sin(th1) - (g.l1 + g.radius) * w_c * std::cos(th1)) / g.r_f;
  return w_c - w0;
}

double hitch_step(double th1, double direction, double w_c, double ds, const ChainShape& g) {
  const double k1 = hitch_rate(th1, direction, w_c, g);
  const double k2 = hitch_rate(th1 + ds / 2 * k1, direction, w_c, g);
  const double k3 = hitch_rate(th1 + ds / 2 * k2, direction, w_c, g);
  const double k4 = hitch_rate(th1 + ds * k3, direction, w_c, g);
  return th1 + ds / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
}

Key key_of(const TtState& s, const SearchParams& p) { return state_key(s, p.xy_res, p.th_res, p.hitch_res); }

struct Node {
  double g;
  TtState state;
  double cos_c, sin_c;  // of the cart's heading (rotated along the motions: no trigonometry an expansion)
  int parent;
  std::int16_t direction;  // +1 forward, -1 backward (small: a node is one cache line)
  std::int16_t motion;     // the motion from the parent's state to this one (-1: the start; the binding allows
                           // 2000 motions); rolled again for the path
};
static_assert(sizeof(Node) == 64, "a node is one cache line");

using Entry = std::tuple<double, int>;  // an open node: (f, node), ties by insertion order, as heapq

// A search's working memory, kept by its thread from one search to the next (as a Pinocchio
// Data is): a robot re-plans in one process, and touching fresh pages cost a search of tens of
// thousands of expansions a fifth of its time. Given back when a search grew it past kKeep.
struct Workspace {
  static constexpr size_t kKeep = size_t{64} << 20;  // bytes
  std::vector<Node> nodes;
  std::vector<Entry> open;  // a binary heap (std::push_heap / pop_heap with greater)
  ClosedSet closed;
  std::vector<TtState> tail, seg;
  std::vector<StateTrig> trig;
  std::vector<double> slack;
  size_t bytes() const {
    return nodes.capacity() * sizeof(Node) + open.capacity() * sizeof(Entry) + closed.bytes();
  }
};

// The thread's workspace for one search: emptied for it, and trimmed after it.
class WorkspaceFor {
 public:
  explicit WorkspaceFor(const Key& origin) : w(mine()) {
    w.nodes.clear(), w.open.clear(), w.closed.reset(origin);
  }
  ~WorkspaceFor() {
    if (w.bytes() > Workspace::kKeep) w = Workspace();
  }
  Workspace& w;

 private:
  static Workspace& mine() {
    thread_local Workspace workspace;
    return workspace;
  }
};

}  // namespace

double wrap(double a) {
  if (a > -kPi && a <= kPi) return a;  // most are: no fmod (and exact)
  double m = std::fmod(kPi - a, 2.0 * kPi);
  if (m < 0.0) m += 2.0 * kPi;
  return kPi - m;
}

Key state_key(const TtState& s, double xy_res, double th_res, double hitch_res) {
  return {std::lround(std::nearbyint(s[0] / xy_res)), std::lround(std::nearbyint(s[1] / xy_res)),
          std::lround(std::nearbyint(wrap(s[2]) / th_res)), std::lround(std::nearbyint(s[3] / hitch_res))};
}

ClosedSet::ClosedSet(const Key& origin, size_t expected) : origin_(origin) {
  size_t n = 16;
  while (n < 2 * expected) n *= 2;
  slots_.assign(n, kEmpty);
  mask_ = n - 1;
}

void ClosedSet::reset(const Key& origin) {
  origin_ = origin;
  std::fill(slots_.begin(), slots_.end(), kEmpty);
  size_ = 0;
  overflow_.clear();
}

bool ClosedSet::pack(const Key& k, std::uint64_t& packed) const {
  constexpr long kXy = 1L << 21, kAngle = 1L << 9;  // offsets: each field unsigned, short of all ones
  const long x = k.x - origin_.x + kXy, y = k.y - origin_.y + kXy;
  const long th = k.th - origin_.th + kAngle, h = k.h - origin_.h + kAngle;
  if (x < 0 || x >= 2 * kXy - 1 || y < 0 || y >= 2 * kXy - 1 || th < 0 || th >= 2 * kAngle - 1 || h < 0 ||
      h >= 2 * kAngle - 1)
    return false;
  packed = static_cast<std::uint64_t>(x) << 42 | static_cast<std::uint64_t>(y) << 20 |
           static_cast<std::uint64_t>(th) << 10 | static_cast<std::uint64_t>(h);
  return true;
}

size_t ClosedSet::find(std::uint64_t packed) const {
  // Fibonacci hashing, the high bits folded in: neighbouring cells land far apart
  std::uint64_t h = packed * 0x9E3779B97F4A7C15ull;
  size_t i = static_cast<size_t>(h ^ (h >> 29)) & mask_;
  while (slots_[i] != kEmpty && slots_[i] != packed) i = (i + 1) & mask_;
  return i;
}

bool ClosedSet::contains(const Key& k) const {
  std::uint64_t packed;
  if (!pack(k, packed)) return overflow_.count({k.x, k.y, k.th, k.h}) > 0;
  return slots_[find(packed)] != kEmpty;
}

bool ClosedSet::insert(const Key& k) {
  std::uint64_t packed;
  if (!pack(k, packed)) return overflow_.insert({k.x, k.y, k.th, k.h}).second;
  const size_t i = find(packed);
  if (slots_[i] != kEmpty) return false;
  slots_[i] = packed;
  if (2 * ++size_ > slots_.size()) grow();
  return true;
}

void ClosedSet::grow() {
  std::vector<std::uint64_t> old(2 * slots_.size(), kEmpty);
  old.swap(slots_);
  mask_ = slots_.size() - 1;
  for (std::uint64_t packed : old)
    if (packed != kEmpty) slots_[find(packed)] = packed;
}

void DistanceGrid::set_frame(double cell, double x, double y, double yaw) {
  resolution = cell, inv_resolution = 1.0 / cell;
  origin_x = x, origin_y = y, origin_yaw = yaw;
  cos_yaw = std::cos(yaw), sin_yaw = std::sin(yaw);
}

double DistanceGrid::cost_at(double x, double y) const {
  if (!cost) return 0.0;
  int r, c;
  return cell(x, y, r, c) ? cost[static_cast<size_t>(r) * cols + c] : 1.0;
}

namespace {
TtState tt_rate_at(const TtState& s, double direction, double w_c, const ChainShape& g) {
  return {direction * std::cos(s[2]), direction * std::sin(s[2]), w_c, hitch_rate(s[3], direction, w_c, g)};
}
}  // namespace

TtState tt_rate(const TtState& s, double direction, double alpha, const ChainShape& g) {
  return tt_rate_at(s, direction, direction * std::tan(alpha) / g.l1, g);
}

Motion::Motion(double direction_, double alpha_, const SearchParams& p, const ChainShape& g)
    : direction(direction_), alpha(alpha_), w_c(direction_ * std::tan(alpha_) / g.l1) {
  // The cart's yaw rate v tan(alpha) / L1 does not depend on the hitch: its path is an exact
  // arc, the same in the start's frame from every state: tabulated once per motion.
  const int steps = static_cast<int>(std::lround(p.primitive / p.step));
  const double kappa = std::tan(alpha) / g.l1;
  for (int k = 0; k <= steps; ++k) {
    const double ds = direction * k * p.step;
    const double dyaw_k = kappa * ds;
    dyaw.push_back(dyaw_k);
    cos_dyaw.push_back(std::cos(dyaw_k)), sin_dyaw.push_back(std::sin(dyaw_k));
    if (std::abs(kappa) < 1e-12) {
      dx.push_back(ds), dy.push_back(0.0);
    } else {
      dx.push_back(std::sin(dyaw_k) / kappa), dy.push_back((1.0 - std::cos(dyaw_k)) / kappa);
    }
  }
  // How far a point fixed on the cart moves from the start along the arc (exact: the arc is the
  // same from every state): the cart's capsules' centres, and link 1's joint.
  auto reach = [&](double qx, double qy) {  // the point at (qx, qy) in the cart's frame
    double most = 0.0;
    for (size_t k = 0; k < dx.size(); ++k)
      most = std::max(most, std::hypot(dx[k] + (cos_dyaw[k] - 1.0) * qx - sin_dyaw[k] * qy,
                                       dy[k] + sin_dyaw[k] * qx + (cos_dyaw[k] - 1.0) * qy));
    return most;
  };
  for (const CapsuleShape& k : g.cart_capsules) cart_reach.push_back(reach(k.offset, k.lateral));
  joint_reach = reach(-(g.l1 + g.radius), 0.0);
  // a base capsule's centre is the joint's plus the base's rotation of (offset - r_f, lateral)
  for (const CapsuleShape& k : g.base_capsules) base_lever.push_back(std::hypot(k.offset - g.r_f, k.lateral));
  h_lo = -g.theta1_max - 0.1;
  n_grid = static_cast<int>(std::lround(2.0 * (g.theta1_max + 0.1) / kHitchGrid)) + 1;
  const size_t cells = static_cast<size_t>(n_grid) * dx.size();
  hitch.reset(new double[cells]), cos_hitch.reset(new double[cells]), sin_hitch.reset(new double[cells]);
  row_ready = std::make_unique<std::once_flag[]>(static_cast<size_t>(n_grid));
  row_done = std::make_unique<std::atomic<bool>[]>(static_cast<size_t>(n_grid));
  for (int i = 0; i < n_grid; ++i) row_done[i].store(false, std::memory_order_relaxed);
  step = p.step;
  shape = g;
}

size_t Motion::tabulate(size_t i) const {
  // A search visits a few hundred of the grid's initial values: each row is integrated the
  // first time it is needed (once, whichever thread asks first), not all of them up front.
  const size_t stride = dx.size(), at = i * stride;
  std::call_once(row_ready[i], [&] {
    double h = h_lo + static_cast<double>(i) * kHitchGrid;
    for (size_t k = 0; k < stride; ++k) {
      if (k) h = hitch_step(h, direction, w_c, step, shape);
      hitch[at + k] = h, cos_hitch[at + k] = std::cos(h), sin_hitch[at + k] = std::sin(h);
    }
    row_done[i].store(true, std::memory_order_release);
  });
  return at;
}

void Motion::roll(const TtState& s, std::vector<TtState>& out) const {
  std::vector<StateTrig> trig;
  roll(s, std::cos(s[2]), std::sin(s[2]), out, trig);
}

bool Motion::rows_for(double h, HitchRows& at) const {
  const double pos = (h - h_lo) / kHitchGrid;
  if (!(pos >= 0.0 && pos <= n_grid - 1)) return false;
  const size_t i = std::min(static_cast<size_t>(pos), static_cast<size_t>(n_grid - 2));
  at = {row(i), row(i + 1), pos - static_cast<double>(i)};
  return true;
}

TtState Motion::end(const TtState& s, double c, double sn, const HitchRows& at) const {
  const size_t k = dx.size() - 1;
  const double h = (1.0 - at.f) * hitch[at.lo + k] + at.f * hitch[at.hi + k];
  return {s[0] + c * dx[k] - sn * dy[k], s[1] + sn * dx[k] + c * dy[k], wrap_near(s[2] + dyaw[k]), h};
}

TtState Motion::end(const TtState& s, double c, double sn, bool& tabulated) const {
  HitchRows at;
  tabulated = rows_for(s[3], at);
  if (tabulated) return end(s, c, sn, at);
  const size_t k = dx.size() - 1;
  return {s[0] + c * dx[k] - sn * dy[k], s[1] + sn * dx[k] + c * dy[k], wrap_near(s[2] + dyaw[k]), s[3]};
}

void Motion::state_at(size_t k, const TtState& s, double c, double sn, const HitchRows& at, TtState& out,
                      StateTrig& t) const {
  const double f = at.f;
  const double h = (1.0 - f) * hitch[at.lo + k] + f * hitch[at.hi + k];
  const double ch = (1.0 - f) * cos_hitch[at.lo + k] + f * cos_hitch[at.hi + k];
  const double sh = (1.0 - f) * sin_hitch[at.lo + k] + f * sin_hitch[at.hi + k];
  out = {s[0] + c * dx[k] - sn * dy[k], s[1] + sn * dx[k] + c * dy[k], wrap_near(s[2] + dyaw[k]), h};
  t = {c * cos_dyaw[k] - sn * sin_dyaw[k], sn * cos_dyaw[k] + c * sin_dyaw[k], ch, sh};
}

void Motion::roll(const TtState& s, double c, double sn, std::vector<TtState>& out, std::vector<StateTrig>& trig) const {
  const size_t stride = dx.size();
  out.resize(stride), trig.resize(stride);
  out[0] = s;
  trig[0] = {c, sn, 1.0, 0.0};  // the start is not checked again: its hitch's trigonometry is not needed
  HitchRows at;
  if (rows_for(s[3], at)) {
    for (size_t k = 1; k < stride; ++k) state_at(k, s, c, sn, at, out[k], trig[k]);
    return;
  }
  double h = s[3];  // beyond the table: integrated
  for (size_t k = 1; k < stride; ++k) {
    h = hitch_step(h, direction, w_c, step, shape);
    out[k] = {s[0] + c * dx[k] - sn * dy[k], s[1] + sn * dx[k] + c * dy[k], wrap_near(s[2] + dyaw[k]), h};
    trig[k] = {c * cos_dyaw[k] - sn * sin_dyaw[k], sn * cos_dyaw[k] + c * sin_dyaw[k], std::cos(h), std::sin(h)};
  }
}

std::shared_ptr<const std::vector<Motion>> motions_for(const SearchParams& p, const ChainShape& g) {
  // Kept for the parameters last used, shared by the threads that search at once (each
  // tabulated row is written once, under its once_flag).
  static std::mutex mutex;
  static std::vector<double> key;
  static std::shared_ptr<const std::vector<Motion>> motions;
  std::vector<double> now{p.step, p.primitive, g.l1, g.radius, g.r_f, g.theta1_max};
  now.insert(now.end(), p.alphas.begin(), p.alphas.end());
  // and the bodies' capsules, which a motion checks and bounds (a count before each body's)
  for (const auto* body : {&g.cart_capsules, &g.base_capsules}) {
    now.push_back(static_cast<double>(body->size()));
    for (const CapsuleShape& k : *body) now.insert(now.end(), {k.offset, k.lateral, k.half_length, k.radius});
  }
  const std::lock_guard<std::mutex> lock(mutex);
  if (!motions || now != key) {
    auto built = std::make_shared<std::vector<Motion>>();
    for (double direction : {1.0, -1.0})  // forward, then backward, each over the steering angles
      for (double alpha : p.alphas) built->emplace_back(direction, alpha, p, g);
    motions = std::move(built);
    key = std::move(now);
  }
  return motions;
}

TtState tt_step(const TtState& s, double direction, double alpha, double ds, const ChainShape& g) {
  auto add = [](const TtState& a, double h, const TtState& k) {
    return TtState{a[0] + h * k[0], a[1] + h * k[1], a[2] + h * k[2], a[3] + h * k[3]};
  };
  const double w_c = direction * std::tan(alpha) / g.l1;  // the same through the step
  const TtState k1 = tt_rate_at(s, direction, w_c, g);
  const TtState k2 = tt_rate_at(add(s, ds / 2, k1), direction, w_c, g);
  const TtState k3 = tt_rate_at(add(s, ds / 2, k2), direction, w_c, g);
  const TtState k4 = tt_rate_at(add(s, ds, k3), direction, w_c, g);
  TtState out;
  for (int i = 0; i < 4; ++i) out[i] = s[i] + ds / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  out[2] = wrap(out[2]);
  return out;
}

std::vector<TtState> primitive(const TtState& s, double direction, double alpha, const SearchParams& p,
                               const ChainShape& g) {
  std::vector<TtState> out;
  for (const Motion& m : *motions_for(p, g))
    if (m.direction == direction && m.alpha == alpha) return m.roll(s, out), out;
  Motion(direction, alpha, p, g).roll(s, out);
  return out;
}

namespace {

// How far both bodies' capsules of one state clear the obstacles (the cart's heading given by
// its cosine and sine): 2, by `keep` beyond their radii; 1, by `keep_least` only; 0, not.
int footprint_level(const DistanceGrid& grid, const ChainShape& g, const TtState& s, const StateTrig& t, double keep,
                    double keep_least) {
  const double cc = t.cos_c, sc = t.sin_c;
  // The distances run between cell centres (1-Lipschitz there) and a point is looked up at its
  // cell's centre, within res / sqrt(2) of it: a body whose centre's cell is farther than
  // `whole` from every obstacle has all five of its points clear (one look-up instead of five).
  auto capsule_level = [&](double x, double y, double c, double sn, const CapsuleShape& k) {
    x += k.offset * c - k.lateral * sn, y += k.offset * sn + k.lateral * c;  // the capsule's centre
    const double need = k.radius + keep, least = k.radius + keep_least;
    if (grid.clearance(x, y) > need + k.half_length + std::sqrt(2.0) * grid.resolution) return 2;
    int level = 2;
    for (int j = 0; j < 5; ++j) {  // five points along the capsule's axis
      const double a = -k.half_length + j * (2.0 * k.half_length / 4.0);
      const double d = grid.clearance(x + a * c, y + a * sn);
      if (d <= least) return 0;
      if (d <= need) level = 1;
    }
    return level;
  };
  auto body_level = [&](double x, double y, double c, double sn, const std::vector<CapsuleShape>& caps, int level) {
    for (const CapsuleShape& k : caps)
      if (!(level = std::min(level, capsule_level(x, y, c, sn, k)))) break;
    return level;
  };
  const int cart = body_level(s[0], s[1], cc, sc, g.cart_capsules, 2);
  if (!cart) return 0;
  // the base's heading theta_c - theta1 (theta2 = 0: link 1 along the cart)
  const double c0 = cc * t.cos_h + sc * t.sin_h, s0 = sc * t.cos_h - cc * t.sin_h;
  const double bx = s[0] - (g.l1 + g.radius) * cc - g.r_f * c0, by = s[1] - (g.l1 + g.radius) * sc - g.r_f * s0;
  return body_level(bx, by, c0, s0, g.base_capsules, cart);
}

}  // namespace

bool footprints_clear(const DistanceGrid& grid, const ChainShape& g, const TtState* states, size_t n, double margin) {
  const double keep = margin + 0.5 * grid.resolution;
  for (size_t i = 0; i < n; ++i) {
    const TtState& s = states[i];
    if (!footprint_level(grid, g, s, {std::cos(s[2]), std::sin(s[2]), std::cos(s[3]), std::sin(s[3])}, keep, keep))
      return false;
  }
  return true;
}

namespace {

// Motion::clearance's walk over a primitive's states, each given by state(k, s, t) when looked at.
template <class StateAt>
int primitive_level(const DistanceGrid& grid, const ChainShape& g, size_t steps, double margin, double least_margin,
                    StateAt state) {
  double keep = margin + 0.5 * grid.resolution;
  const double keep_least = least_margin + 0.5 * grid.resolution;
  // every 2 steps of cart travel (the map's cells are coarser); the end first, where a
  // primitive that runs into something usually does
  const size_t last = steps - steps % 2;
  TtState s;
  StateTrig t;
  state(last, s, t);
  int level = footprint_level(grid, g, s, t, keep, keep_least);
  for (size_t k = 2; level && k < last; k += 2) {
    if (level == 1) keep = keep_least;  // the margin is lost already: the least is all that is left to check
    state(k, s, t);
    level = std::min(level, footprint_level(grid, g, s, t, keep, keep_least));
  }
  return level;
}

}  // namespace

int Motion::clearance(const DistanceGrid& grid, const std::vector<TtState>& rolled, const std::vector<StateTrig>& trig,
                      double margin, double least_margin) const {
  return primitive_level(grid, shape, rolled.size() - 1, margin, least_margin, [&](size_t k, TtState& s, StateTrig& t) {
    s = rolled[k], t = trig[k];
  });
}

int Motion::clearance_from(const DistanceGrid& grid, const TtState& from, double c, double sn, const HitchRows& at,
                           double margin, double least_margin) const {
  return primitive_level(grid, shape, dx.size() - 1, margin, least_margin, [&](size_t k, TtState& s, StateTrig& t) {
    state_at(k, from, c, sn, at, s, t);
  });
}

bool Motion::clear_throughout(const std::vector<double>& slack, double hitch_change) const {
  const size_t n_cart = cart_reach.size();
  for (size_t j = 0; j < n_cart; ++j)
    if (!(cart_reach[j] < slack[j])) return false;
  // The base turns by the cart's turn less the hitch's; both move one way along a primitive
  // (the cart's linearly, the hitch's by its autonomous ODE), so the base's turn from the start
  // is at most the largest of the two and of their difference at the end.
  const double turn = dyaw.back();
  const double base_turn = std::max({std::abs(turn), std::abs(hitch_change), std::abs(turn - hitch_change)});
  for (size_t j = 0; j < base_lever.size(); ++j)  // the joint's move, and the lever's chord (at most arc)
    if (!(joint_reach + base_lever[j] * base_turn < slack[n_cart + j])) return false;
  return true;
}

double Motion::cost_sum_from(const DistanceGrid& grid, const TtState& s, double c, double sn) const {
  // DistanceGrid::cost_at of every second state, its arithmetic the same, in two passes: the
  // states' grid coordinates (a loop without branches, in vector registers), then the look-ups
  if (!grid.cost) return 0.0;
  constexpr size_t kMost = 64;  // states a pass (a longer primitive takes more passes)
  double u[kMost], v[kMost];
  const double x0 = s[0], y0 = s[1], ox = grid.origin_x, oy = grid.origin_y;
  const double cy = grid.cos_yaw, sy = grid.sin_yaw, inv = grid.inv_resolution;
  const double cols = grid.cols, rows = grid.rows;
  const double* cost = grid.cost;
  const size_t stride = static_cast<size_t>(grid.cols);
  const double* ex = dx.data();
  const double* ey = dy.data();
  double sum = 0.0;
  for (size_t first = 2; first < dx.size(); first += 2 * kMost) {  // the states 2, 4, ...
    const size_t m = std::min(kMost, (dx.size() - first + 1) / 2);
    for (size_t j = 0; j < m; ++j) {
      const size_t k = first + 2 * j;
      const double ddx = (x0 + c * ex[k] - sn * ey[k]) - ox, ddy = (y0 + sn * ex[k] + c * ey[k]) - oy;
      u[j] = (cy * ddx + sy * ddy) * inv, v[j] = (-sy * ddx + cy * ddy) * inv;
    }
    for (size_t j = 0; j < m; ++j)
      sum += u[j] >= 0.0 && v[j] >= 0.0 && u[j] < cols && v[j] < rows
                 ? cost[static_cast<size_t>(static_cast<int>(v[j])) * stride + static_cast<size_t>(static_cast<int>(u[j]))]
                 : 1.0;
  }
  return sum;
}

double room(const DistanceGrid& grid, double x, double y, double beyond) {
  // a point that moves by d lands in a cell whose centre is within d + sqrt(2) res of its own
  // cell's, and the distances are 1-Lipschitz between cell centres
  const double clear = grid.clearance(x, y) - beyond - std::sqrt(2.0) * grid.resolution;
  // and it stays on the grid (outside it, a look-up is 0)
  const double u = grid.cos_yaw * (x - grid.origin_x) + grid.sin_yaw * (y - grid.origin_y);
  const double v = -grid.sin_yaw * (x - grid.origin_x) + grid.cos_yaw * (y - grid.origin_y);
  const double edge = std::min({u, v, grid.cols * grid.resolution - u, grid.rows * grid.resolution - v});
  return std::min(clear, edge) - 1e-6;  // the tables' interpolated trigonometry, and rounding
}

void capsule_slack(const DistanceGrid& grid, const ChainShape& g, const TtState& s, const StateTrig& t, double margin,
                   std::vector<double>& slack) {
  slack.clear();
  const double keep = margin + 0.5 * grid.resolution;
  auto add = [&](double x, double y, double c, double sn, const std::vector<CapsuleShape>& caps) {
    for (const CapsuleShape& k : caps)  // where footprint_level's one look-up for the capsule passes
      slack.push_back(room(grid, x + k.offset * c - k.lateral * sn, y + k.offset * sn + k.lateral * c,
                           k.radius + keep + k.half_length + std::sqrt(2.0) * grid.resolution));
  };
  add(s[0], s[1], t.cos_c, t.sin_c, g.cart_capsules);
  const double c0 = t.cos_c * t.cos_h + t.sin_c * t.sin_h, s0 = t.sin_c * t.cos_h - t.cos_c * t.sin_h;
  add(s[0] - (g.l1 + g.radius) * t.cos_c - g.r_f * c0, s[1] - (g.l1 + g.radius) * t.sin_c - g.r_f * s0, c0, s0,
      g.base_capsules);
}

SearchResult plan(const DistanceGrid& grid, const ChainShape& g, const SearchParams& p, const TtState& start,
                  const std::array<double, 3>& goal, ObstacleHeuristic* cached, const FreeSpaceTable* free_space) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  SearchResult result;
  auto elapsed_s = [&] { return std::chrono::duration<double>(clock::now() - t0).count(); };
  auto finish = [&](std::string why) {
    result.message = std::move(why);
    result.elapsed_ms = 1e3 * elapsed_s();
    return result;
  };
  int goal_r = -1, goal_c = -1, start_r = -1, start_c = -1;
  if (!grid.cell(goal[0], goal[1], goal_r, goal_c) || !grid.cell(start[0], start[1], start_r, start_c)) {
    result.disconnected = true;
    return finish("no path: the goal is not connected to the start (every cell the cart's centre can reach was searched)");
  }
  const double weight = grid.cost ? p.cost_weight : 0.0;
  const bool squeeze = p.squeeze_cost > 0.0 && p.margin > 0.0;  // closer than the margin, at a cost
  std::unique_ptr<ObstacleHeuristic> own;
  const int factor = ObstacleHeuristic::factor_for(grid.resolution, p.heuristic_cell);
  if (cached && !cached->fits(goal_r, goal_c, g.cart_half_width, weight, factor))
    cached = nullptr;  // made for another goal cell, weight or cell size
  result.heuristic_reused = cached != nullptr && cached->closed_cells() > 0;
  if (!cached) own = std::make_unique<ObstacleHeuristic>(grid, g.cart_half_width, weight, goal_r, goal_c, factor);
  ObstacleHeuristic& h2d = cached ? *cached : *own;
  h2d.aim(start_r, start_c);
  const double min_turn_radius = g.l1 / std::tan(p.alphas.back());
  auto h2d_at = [&](double x, double y) {
    int r, c;
    return grid.cell(x, y, r, c) ? h2d.at(r, c) : kInf;
  };
  auto finish_counted = [&](std::string why) {
    result.heuristic_cells = h2d.closed_cells();
    return finish(std::move(why));
  };
  if (!std::isfinite(h2d_at(start[0], start[1]))) {
    result.disconnected = true;
    return finish_counted("no path: the goal is not connected to the start (every cell the cart's centre can reach was searched)");
  }
  // at a state whose heading has this cosine and sine
  auto heuristic = [&](const TtState& s, double c, double sn) {
    const double dx = goal[0] - s[0], dy = goal[1] - s[1];
    const double around = std::max(std::sqrt(dx * dx + dy * dy), h2d_at(s[0], s[1]));
    if (free_space) {  // the turns the goal needs, from the table, where it reaches
      const double turns = free_space->at(c * dx + sn * dy, -sn * dx + c * dy, goal[2] - s[2]);
      if (std::isfinite(turns)) return std::max(around, turns);
    }
    return around + 0.5 * min_turn_radius * std::abs(wrap(goal[2] - s[2]));
  };
  auto at_goal = [&](const TtState& s) {
    return std::hypot(s[0] - goal[0], s[1] - goal[1]) < p.goal_tol_xy && std::abs(wrap(s[2] - goal[2])) < p.goal_tol_th;
  };
  const double theta1_max = g.theta1_max;
  auto jackknifed = [&](const std::vector<TtState>& seg) {
    for (const TtState& s : seg)
      if (std::abs(s[3]) > theta1_max) return true;
    return false;
  };
  // A goal shot: pure pursuit of a point behind the goal along its heading, forward only.
  auto shot = [&](const TtState& from, std::vector<TtState>& out) {
    out.assign(1, from);
    TtState s = from;
    const double ds = 2.5 * p.step;
    const double gc = std::cos(goal[2]), gs = std::sin(goal[2]);
    const int n = static_cast<int>(8.0 / ds);
    // it drives n steps of ds at most: a goal farther than that is out of its reach
    if (std::hypot(goal[0] - s[0], goal[1] - s[1]) > n * ds + p.goal_tol_xy) return false;
    for (int k = 0; k < n; ++k) {
      const double d_goal = std::hypot(goal[0] - s[0], goal[1] - s[1]);
      double lx = goal[0] - std::min(0.8, d_goal) * gc, ly = goal[1] - std::min(0.8, d_goal) * gs;
      if (d_goal < 0.5) lx = goal[0], ly = goal[1];
      const double ang = wrap(std::atan2(ly - s[1], lx - s[0]) - s[2]);
      if (std::abs(ang) > kPi / 2) return false;
      const double dist = std::max(std::hypot(lx - s[0], ly - s[1]), 0.05);
      const double alpha = std::min(p.alphas.back(), std::max(p.alphas.front(), std::atan(2 * g.l1 * std::sin(ang) / dist)));
      s = tt_step(s, 1.0, alpha, ds, g);
      // every state clear, each checked as it is made: a shot into a wall ends there
      if (std::abs(s[3]) > theta1_max || !footprints_clear(grid, g, &s, 1, p.margin)) return false;
      out.push_back(s);
      if (at_goal(s)) return true;
    }
    return false;
  };
  WorkspaceFor workspace(key_of(start, p));
  std::vector<TtState>& tail = workspace.w.tail;
  std::vector<TtState>& seg = workspace.w.seg;
  std::vector<StateTrig>& trig = workspace.w.trig;
  // The analytic expansion: the shortest Reeds-Shepp path of the cart to the goal at the
  // primitives' tightest radius, the hitch integrated along it (the TT model, steering
  // +-alpha_max on its arcs), kept if the hitch stays within its limit and both bodies clear.
  auto rs_shot = [&](const TtState& from, std::vector<TtState>& out) {
    if (p.rs_radius <= 0.0 || std::hypot(goal[0] - from[0], goal[1] - from[1]) > p.rs_reach) return false;
    const RsPath rs = reeds_shepp({from[0], from[1], from[2]}, goal, p.rs_radius);
    if (!rs.found || rs.length > 2.0 * p.rs_reach) return false;
    out.assign(1, from);
    TtState s = from;
    const double alpha_max = std::atan(g.l1 / p.rs_radius);
    for (const RsSegment& seg : rs.segments) {
      const double direction = seg.length < 0 ? -1.0 : 1.0, alpha = seg.turn * alpha_max;
      const int steps = static_cast<int>(std::ceil(std::abs(seg.length) / p.step - 1e-9));
      for (int k = 0; k < steps; ++k) {
        const double ds = std::min(p.step, std::abs(seg.length) - k * p.step);
        s = tt_step(s, direction, alpha, ds, g);
        if (std::abs(s[3]) > theta1_max) return false;
        out.push_back(s);
        // every second state clear, each checked as it is made (a path into a wall ends there)
        if (out.size() % 2 == 0 && !footprints_clear(grid, g, &s, 1, p.margin)) return false;
      }
    }
    return at_goal(out.back()) && footprints_clear(grid, g, &out.back(), 1, p.margin);  // and the last
  };
  const bool costed = p.cost_weight > 0.0 && grid.cost;  // a traversal cost to pay

  std::vector<Node>& nodes = workspace.w.nodes;
  nodes.push_back({0.0, start, std::cos(start[2]), std::sin(start[2]), -1, 1, -1});
  std::vector<Entry>& open = workspace.w.open;
  auto push = [&](double f, int node) {
    open.emplace_back(f, node);
    std::push_heap(open.begin(), open.end(), std::greater<Entry>());
  };
  push(p.heuristic_weight * heuristic(start, nodes[0].cos_c, nodes[0].sin_c), 0);
  ClosedSet& closed = workspace.w.closed;
  const auto tables = motions_for(p, g);  // held for the search: another thread may replace them
  const std::vector<Motion>& motions = *tables;
  auto reconstruct = [&](int i, const std::vector<TtState>& after) {
    std::vector<int> chain;  // the nodes from this one back to the start
    for (int j = i; j >= 0; j = nodes[static_cast<size_t>(j)].parent) chain.push_back(j);
    std::vector<TtState> path{start}, seg;
    for (auto it = chain.rbegin() + 1; it < chain.rend(); ++it) {
      const Node& n = nodes[static_cast<size_t>(*it)];
      motions[static_cast<size_t>(n.motion)].roll(nodes[static_cast<size_t>(n.parent)].state, seg);
      path.insert(path.end(), seg.begin() + 1, seg.end());
    }
    path.insert(path.end(), after.begin(), after.end());
    return path;
  };
  const double least_margin = squeeze ? 0.0 : p.margin;
  const size_t steps = motions.front().dx.size() - 1;  // integration steps a primitive
  std::vector<double>& slack = workspace.w.slack;  // capsule_slack of the state expanded
  while (!open.empty()) {
    if (result.expansions >= p.max_expansions)
      return finish_counted("no path found within " + std::to_string(p.max_expansions) + " expansions");
    if ((result.expansions & 63) == 0 && elapsed_s() > p.time_budget_s) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "no path found within the %.3g s budget (%d expansions)", p.time_budget_s,
                    result.expansions);
      return finish_counted(buf);
    }
    std::pop_heap(open.begin(), open.end(), std::greater<Entry>());
    const int i = std::get<1>(open.back());
    open.pop_back();
    // the node most likely expanded next, fetched while this one is: nodes are read in the
    // heap's order, all over a vector of megabytes
    if (!open.empty()) __builtin_prefetch(&nodes[static_cast<size_t>(std::get<1>(open.front()))]);
    const Node here = nodes[static_cast<size_t>(i)];
    const TtState& s = here.state;
    if (!closed.insert(key_of(s, p))) continue;
    ++result.expansions;
    if (at_goal(s)) {
      result.path = reconstruct(i, {});
      result.found = true;
      return finish_counted("");
    }
    if (result.expansions % p.shot_every == 1 && (shot(s, tail) || rs_shot(s, tail))) {
      result.path = reconstruct(i, std::vector<TtState>(tail.begin() + 1, tail.end()));
      result.found = true;
      return finish_counted("");
    }
    capsule_slack(grid, g, s, {here.cos_c, here.sin_c, std::cos(s[3]), std::sin(s[3])}, p.margin, slack);
    for (size_t m = 0; m < motions.size(); ++m) {
      const Motion& motion = motions[m];
      // The hitch obeys an autonomous scalar ODE: along a primitive it moves one way, so it is
      // within its limit all along if it is at both ends (the start is): the end state alone
      // decides that and whether the end's cell is closed, before the primitive is looked at.
      Motion::HitchRows at;
      TtState end;
      int level;
      double cost_sum = 0.0;  // of the traversal cost over the primitive's states
      if (motion.rows_for(s[3], at)) {  // tabulated
        end = motion.end(s, here.cos_c, here.sin_c, at);
        if (std::abs(end[3]) > theta1_max || closed.contains(key_of(end, p))) continue;
        // where there is room all round, no state of it need be looked at
        level = motion.clear_throughout(slack, end[3] - s[3])
                    ? 2
                    : motion.clearance_from(grid, s, here.cos_c, here.sin_c, at, p.margin, least_margin);
        if (!level) continue;
      } else {  // the hitch beyond its table: integrated, and the states rolled
        motion.roll(s, here.cos_c, here.sin_c, seg, trig);
        end = seg.back();
        if (jackknifed(seg) || closed.contains(key_of(end, p))) continue;
        level = motion.clearance(grid, seg, trig, p.margin, least_margin);
        if (!level) continue;
      }
      // the cart's own point moves along the same arc whether the hitch is tabulated or not
      if (costed) cost_sum = motion.cost_sum_from(grid, s, here.cos_c, here.sin_c);
      const int direction = motion.direction > 0 ? 1 : -1;
      double g2 = here.g + p.primitive * (direction > 0 ? 1.0 : p.reverse_cost) + p.steer_cost * std::abs(motion.alpha);
      if (direction != here.direction) g2 += p.gear_change_cost;
      // the mean traversal cost along it, per metre; and closer than the margin, the squeeze cost
      const double traversal = costed ? p.cost_weight * p.primitive * cost_sum / static_cast<double>(steps / 2) : 0.0;
      g2 += traversal + (level == 1 ? p.squeeze_cost * p.primitive : 0.0);
      // the end's heading by the motion's turn (as roll gives it)
      const double ce = here.cos_c * motion.cos_dyaw.back() - here.sin_c * motion.sin_dyaw.back();
      const double se = here.sin_c * motion.cos_dyaw.back() + here.cos_c * motion.sin_dyaw.back();
      nodes.push_back({g2, end, ce, se, i, static_cast<std::int16_t>(direction), static_cast<std::int16_t>(m)});
      push(g2 + p.heuristic_weight * heuristic(end, ce, se), static_cast<int>(nodes.size()) - 1);
    }
  }
  return finish_counted("no path: every reachable state was searched");
}

}  // namespace cartpush::planning
