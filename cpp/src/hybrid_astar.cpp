#include "cartpush/hybrid_astar.hpp"
#include "cartpush/reeds_shepp.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <queue>
#include <tuple>
#include <unordered_set>

namespace cartpush::planning {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

// (-pi, pi], as cartpush.planning.geometry.wrap
double wrap(double a) {
  double m = std::fmod(kPi - a, 2.0 * kPi);
  if (m < 0.0) m += 2.0 * kPi;
  return kPi - m;
}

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

// The search's grid key of a state (Python's round: half to even, as nearbyint).
struct Key {
  long x, y, th, h;
  bool operator==(const Key& o) const { return x == o.x && y == o.y && th == o.th && h == o.h; }
};
struct KeyHash {
  size_t operator()(const Key& k) const {
    size_t h = static_cast<size_t>(k.x) * 73856093u;
    h ^= static_cast<size_t>(k.y) * 19349663u + (h << 6) + (h >> 2);
    h ^= static_cast<size_t>(k.th) * 83492791u + (h << 6) + (h >> 2);
    h ^= static_cast<size_t>(k.h) * 2654435761u + (h << 6) + (h >> 2);
    return h;
  }
};

Key key_of(const TtState& s, const SearchParams& p) {
  return {std::lround(std::nearbyint(s[0] / p.xy_res)), std::lround(std::nearbyint(s[1] / p.xy_res)),
          std::lround(std::nearbyint(wrap(s[2]) / p.th_res)), std::lround(std::nearbyint(s[3] / p.hitch_res))};
}

struct Node {
  double g;
  TtState state;
  int parent;
  int direction;
  std::vector<TtState> segment;  // from the parent's state to this one (the start: itself)
};

}  // namespace

void DistanceGrid::set_origin(double x, double y, double yaw) {
  origin_x = x, origin_y = y, origin_yaw = yaw;
  cos_yaw = std::cos(yaw), sin_yaw = std::sin(yaw);
}

double DistanceGrid::cost_at(double x, double y) const {
  if (cost.empty()) return 0.0;
  int r, c;
  return cell(x, y, r, c) ? cost[static_cast<size_t>(r) * cols + c] : 1.0;
}

TtState tt_rate(const TtState& s, double direction, double alpha, const ChainShape& g) {
  const double w_c = direction * std::tan(alpha) / g.l1;
  return {direction * std::cos(s[2]), direction * std::sin(s[2]), w_c, hitch_rate(s[3], direction, w_c, g)};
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
    if (std::abs(kappa) < 1e-12) {
      dx.push_back(ds), dy.push_back(0.0);
    } else {
      dx.push_back(std::sin(dyaw_k) / kappa), dy.push_back((1.0 - std::cos(dyaw_k)) / kappa);
    }
  }
  h_lo = -g.theta1_max - 0.1;
  n_grid = static_cast<int>(std::lround(2.0 * (g.theta1_max + 0.1) / kHitchGrid)) + 1;
  const size_t stride = dx.size();
  hitch.resize(static_cast<size_t>(n_grid) * stride);
  row_ready = std::make_unique<std::once_flag[]>(static_cast<size_t>(n_grid));
  step = p.step;
  shape = g;
}

const double* Motion::row(size_t i) const {
  // A search visits a few hundred of the grid's initial values: each row is integrated the
  // first time it is needed (once, whichever thread asks first), not all of them up front.
  const size_t stride = dx.size();
  double* out = hitch.data() + i * stride;
  std::call_once(row_ready[i], [&] {
    double h = h_lo + static_cast<double>(i) * kHitchGrid;
    out[0] = h;
    for (size_t k = 1; k < stride; ++k) out[k] = h = hitch_step(h, direction, w_c, step, shape);
  });
  return out;
}

void Motion::roll(const TtState& s, std::vector<TtState>& out) const {
  const double c = std::cos(s[2]), sn = std::sin(s[2]);
  const size_t stride = dx.size();
  out.resize(stride);
  out[0] = s;
  const double pos = (s[3] - h_lo) / kHitchGrid;
  const bool tabulated = pos >= 0.0 && pos <= n_grid - 1;
  const size_t i = tabulated ? std::min(static_cast<size_t>(pos), static_cast<size_t>(n_grid - 2)) : 0;
  const double f = pos - static_cast<double>(i);
  const double* lo = tabulated ? row(i) : nullptr;
  const double* hi = tabulated ? row(i + 1) : nullptr;
  double h = s[3];
  for (size_t k = 1; k < stride; ++k) {
    h = tabulated ? (1.0 - f) * lo[k] + f * hi[k] : hitch_step(h, direction, w_c, step, shape);
    out[k] = {s[0] + c * dx[k] - sn * dy[k], s[1] + sn * dx[k] + c * dy[k], wrap_near(s[2] + dyaw[k]), h};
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
  const TtState k1 = tt_rate(s, direction, alpha, g);
  const TtState k2 = tt_rate(add(s, ds / 2, k1), direction, alpha, g);
  const TtState k3 = tt_rate(add(s, ds / 2, k2), direction, alpha, g);
  const TtState k4 = tt_rate(add(s, ds, k3), direction, alpha, g);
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

bool footprints_clear(const DistanceGrid& grid, const ChainShape& g, const TtState* states, size_t n, double margin) {
  const double keep = margin + 0.5 * grid.resolution;
  // The distances run between cell centres (1-Lipschitz there) and a point is looked up at its
  // cell's centre, within res / sqrt(2) of it: a body whose centre's cell is farther than
  // `whole` from every obstacle has all five of its points clear (one look-up instead of five).
  auto capsule_clear = [&](double x, double y, double c, double s, const CapsuleShape& k) {
    x += k.offset * c - k.lateral * s, y += k.offset * s + k.lateral * c;  // the capsule's centre
    const double need = k.radius + keep;
    const double whole = need + k.half_length + std::sqrt(2.0) * grid.resolution;
    if (grid.clearance(x, y) > whole) return true;
    for (int j = 0; j < 5; ++j) {  // five points along the capsule's axis
      const double a = -k.half_length + j * (2.0 * k.half_length / 4.0);
      if (grid.clearance(x + a * c, y + a * s) <= need) return false;
    }
    return true;
  };
  auto body_clear = [&](double x, double y, double c, double s, const std::vector<CapsuleShape>& caps) {
    for (const CapsuleShape& k : caps)
      if (!capsule_clear(x, y, c, s, k)) return false;
    return true;
  };
  for (size_t i = 0; i < n; ++i) {
    const TtState& s = states[i];
    const double thc = s[2], th0 = thc - s[3];  // theta2 = 0: link 1 along the cart
    const double cc = std::cos(thc), sc = std::sin(thc), c0 = std::cos(th0), s0 = std::sin(th0);
    if (!body_clear(s[0], s[1], cc, sc, g.cart_capsules)) return false;
    const double bx = s[0] - (g.l1 + g.radius) * cc - g.r_f * c0, by = s[1] - (g.l1 + g.radius) * sc - g.r_f * s0;
    if (!body_clear(bx, by, c0, s0, g.base_capsules)) return false;
  }
  return true;
}

std::vector<double> distance_to_goal(const DistanceGrid& grid, const ChainShape& g, double gx, double gy,
                                     double cost_weight) {
  const size_t n = static_cast<size_t>(grid.rows) * grid.cols;
  std::vector<double> dist(n, kInf);
  int r0, c0;
  if (!grid.cell(gx, gy, r0, c0)) return dist;
  using Item = std::pair<double, size_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
  const size_t i0 = static_cast<size_t>(r0) * grid.cols + c0;
  dist[i0] = 0.0;
  heap.push({0.0, i0});
  const double diag = grid.resolution * std::sqrt(2.0);
  while (!heap.empty()) {
    const auto [d, i] = heap.top();
    heap.pop();
    if (d > dist[i]) continue;
    const int r = static_cast<int>(i / grid.cols), c = static_cast<int>(i % grid.cols);
    for (int dr = -1; dr <= 1; ++dr) {
      for (int dc = -1; dc <= 1; ++dc) {
        if (!dr && !dc) continue;
        const int rr = r + dr, cc = c + dc;
        if (rr < 0 || rr >= grid.rows || cc < 0 || cc >= grid.cols) continue;
        const size_t j = static_cast<size_t>(rr) * grid.cols + cc;
        if (grid.distance[j] <= g.cart_half_width) continue;  // blocked for the cart's centre line
        double step = dr && dc ? diag : grid.resolution;
        // the traversal cost the search pays, averaged over the two cells: a lower bound of what
        // the cart's centre pays along any path through them (the search also pays for
        // reversing and steering), so the heuristic stays admissible and knows the cost
        if (cost_weight > 0.0 && !grid.cost.empty()) step *= 1.0 + cost_weight * 0.5 * (grid.cost[i] + grid.cost[j]);
        const double nd = d + step;
        if (nd < dist[j]) dist[j] = nd, heap.push({nd, j});
      }
    }
  }
  return dist;
}

SearchResult plan(const DistanceGrid& grid, const ChainShape& g, const SearchParams& p, const TtState& start,
                  const std::array<double, 3>& goal) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  SearchResult result;
  auto elapsed_s = [&] { return std::chrono::duration<double>(clock::now() - t0).count(); };
  auto finish = [&](std::string why) {
    result.message = std::move(why);
    result.elapsed_ms = 1e3 * elapsed_s();
    return result;
  };
  const std::vector<double> h2d = distance_to_goal(grid, g, goal[0], goal[1], p.cost_weight);
  const double min_turn_radius = g.l1 / std::tan(p.alphas.back());
  auto h2d_at = [&](double x, double y) {
    int r, c;
    return grid.cell(x, y, r, c) ? h2d[static_cast<size_t>(r) * grid.cols + c] : kInf;
  };
  if (!std::isfinite(h2d_at(start[0], start[1]))) {
    result.disconnected = true;
    return finish("no path: the goal is not connected to the start (every cell the cart's centre can reach was searched)");
  }
  auto heuristic = [&](const TtState& s) {
    const double turn = min_turn_radius * std::abs(wrap(goal[2] - s[2]));
    return std::max(std::hypot(s[0] - goal[0], s[1] - goal[1]), h2d_at(s[0], s[1])) + 0.5 * turn;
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
    for (int k = 0; k < n; ++k) {
      const double d_goal = std::hypot(goal[0] - s[0], goal[1] - s[1]);
      double lx = goal[0] - std::min(0.8, d_goal) * gc, ly = goal[1] - std::min(0.8, d_goal) * gs;
      if (d_goal < 0.5) lx = goal[0], ly = goal[1];
      const double ang = wrap(std::atan2(ly - s[1], lx - s[0]) - s[2]);
      if (std::abs(ang) > kPi / 2) return false;
      const double dist = std::max(std::hypot(lx - s[0], ly - s[1]), 0.05);
      const double alpha = std::min(p.alphas.back(), std::max(p.alphas.front(), std::atan(2 * g.l1 * std::sin(ang) / dist)));
      s = tt_step(s, 1.0, alpha, ds, g);
      if (std::abs(s[3]) > theta1_max) return false;
      out.push_back(s);
      if (at_goal(s)) return footprints_clear(grid, g, out.data() + 1, out.size() - 1, p.margin);
    }
    return false;
  };
  std::vector<TtState> tail, checked;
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
      }
    }
    if (!at_goal(out.back())) return false;
    checked.clear();
    for (size_t m = 1; m < out.size(); m += 2) checked.push_back(out[m]);
    checked.push_back(out.back());
    return footprints_clear(grid, g, checked.data(), checked.size(), p.margin);
  };
  auto primitive_cost = [&](const std::vector<TtState>& seg) {
    if (p.cost_weight <= 0.0 || grid.cost.empty()) return 0.0;
    double sum = 0.0;
    for (size_t k = 1; k < seg.size(); ++k) sum += grid.cost_at(seg[k][0], seg[k][1]);
    return p.cost_weight * p.primitive * sum / static_cast<double>(seg.size() - 1);
  };

  std::vector<Node> nodes;
  nodes.push_back({0.0, start, -1, 1, {start}});
  using Entry = std::tuple<double, int>;  // (f, node): ties by insertion order, as heapq
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;
  heap.push({heuristic(start), 0});
  std::unordered_set<Key, KeyHash> closed;
  const auto tables = motions_for(p, g);  // held for the search: another thread may replace them
  const std::vector<Motion>& motions = *tables;
  auto reconstruct = [&](int i, const std::vector<TtState>& after) {
    std::vector<std::vector<TtState>*> chain;
    for (int j = i; j >= 0; j = nodes[static_cast<size_t>(j)].parent) chain.push_back(&nodes[static_cast<size_t>(j)].segment);
    std::vector<TtState> path;
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
      const auto& seg = **it;
      path.insert(path.end(), it == chain.rbegin() ? seg.begin() : seg.begin() + 1, seg.end());
    }
    path.insert(path.end(), after.begin(), after.end());
    return path;
  };
  while (!heap.empty()) {
    if (result.expansions >= p.max_expansions)
      return finish("no path found within " + std::to_string(p.max_expansions) + " expansions");
    if ((result.expansions & 63) == 0 && elapsed_s() > p.time_budget_s) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "no path found within the %.3g s budget (%d expansions)", p.time_budget_s,
                    result.expansions);
      return finish(buf);
    }
    const int i = std::get<1>(heap.top());
    heap.pop();
    const TtState s = nodes[static_cast<size_t>(i)].state;
    const Key k = key_of(s, p);
    if (!closed.insert(k).second) continue;
    ++result.expansions;
    if (at_goal(s)) {
      result.path = reconstruct(i, {});
      result.found = true;
      return finish("");
    }
    if (result.expansions % p.shot_every == 1 && (shot(s, tail) || rs_shot(s, tail))) {
      result.path = reconstruct(i, std::vector<TtState>(tail.begin() + 1, tail.end()));
      result.found = true;
      return finish("");
    }
    const double g_here = nodes[static_cast<size_t>(i)].g;
    const int dir_in = nodes[static_cast<size_t>(i)].direction;
    for (const Motion& motion : motions) {
      std::vector<TtState> seg;
      motion.roll(s, seg);
      if (jackknifed(seg)) continue;
      // both bodies every 2 steps of cart travel (the map's cells are coarser)
      checked.clear();
      for (size_t m = 2; m < seg.size(); m += 2) checked.push_back(seg[m]);
      if (!footprints_clear(grid, g, checked.data(), checked.size(), p.margin)) continue;
      if (closed.count(key_of(seg.back(), p))) continue;
      const int direction = motion.direction > 0 ? 1 : -1;
      double g2 = g_here + p.primitive * (direction > 0 ? 1.0 : p.reverse_cost) + p.steer_cost * std::abs(motion.alpha);
      if (direction != dir_in) g2 += p.gear_change_cost;
      g2 += primitive_cost(seg);
      const TtState end = seg.back();
      nodes.push_back({g2, end, i, direction, std::move(seg)});
      heap.push({g2 + heuristic(end), static_cast<int>(nodes.size()) - 1});
    }
  }
  return finish("no path: every reachable state was searched");
}

}  // namespace cartpush::planning
