// ctest: the global search's closed set against std::set, its traversal cost sums against the
// plain sum over rolled states, and its primitive checks: the check
// that makes only the states it looks at equals the one on rolled states, and the check that
// looks at none (clear_throughout) never passes a primitive that some state of it fails, on a
// grid of random obstacles (its distances by brute force) seen in a rotated frame, for the
// paper's chain and for a chain of several capsules off their axles.
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include "cartpush/hybrid_astar.hpp"
#include "check.hpp"

using namespace cartpush::planning;

namespace {

std::mt19937 rng(11);
double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

void test_closed_set() {
  ClosedSet closed({-40, 25, 3, 0}, 4);  // grown many times over
  std::set<std::tuple<long, long, long, long>> reference;
  // cells about the origin, and some that do not fit its packing (kept beside the table)
  std::uniform_int_distribution<long> xy(-300, 300), far(-5000000, 5000000), th(-18, 18), h(-7, 7), wide(-2000, 2000);
  std::uniform_real_distribution<double> chance(0.0, 1.0);
  auto cell = [&] {
    return Key{chance(rng) < 0.03 ? far(rng) : xy(rng), xy(rng), chance(rng) < 0.02 ? wide(rng) : th(rng), h(rng)};
  };
  int agree = 0;
  for (int n = 0; n < 200000; ++n) {
    const Key k = cell();
    const bool fresh = reference.insert({k.x, k.y, k.th, k.h}).second;
    agree += closed.insert(k) == fresh;
  }
  CHECK(agree == 200000);
  CHECK(closed.size() == reference.size());
  int found = 0, tried = 0;
  for (int n = 0; n < 50000; ++n) {
    const Key k = cell();
    ++tried;
    found += closed.contains(k) == (reference.count({k.x, k.y, k.th, k.h}) > 0);
  }
  CHECK(found == tried);
}

struct Grid {
  std::vector<double> distance;
  DistanceGrid grid;
};

// rows x cols cells of `res` m with random obstacle cells, framed at (x, y, yaw).
Grid random_grid(int rows, int cols, double res, int obstacles, double x, double y, double yaw) {
  Grid out;
  std::vector<std::pair<int, int>> cells;
  for (int i = 0; i < obstacles; ++i)
    cells.push_back({static_cast<int>(uniform(0, rows)), static_cast<int>(uniform(0, cols))});
  out.distance.assign(static_cast<size_t>(rows) * cols, 1e9);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      for (const auto& o : cells) {
        double& d = out.distance[static_cast<size_t>(r) * cols + c];
        d = std::min(d, res * std::hypot(r - o.first, c - o.second));
      }
  out.grid.rows = rows, out.grid.cols = cols;
  out.grid.set_frame(res, x, y, yaw);
  out.grid.distance = out.distance.data();
  return out;
}

// A state on the grid's area (in the world frame) with a hitch within its limit.
TtState random_state(const DistanceGrid& g, double theta1_max) {
  const double u = uniform(0.0, g.cols * g.resolution), v = uniform(0.0, g.rows * g.resolution);
  return {g.origin_x + g.cos_yaw * u - g.sin_yaw * v, g.origin_y + g.sin_yaw * u + g.cos_yaw * v, uniform(-3.14, 3.14),
          uniform(-theta1_max, theta1_max)};
}

// Every capsule's centre at state s, the cart's then the base's, from the chain's geometry.
std::vector<std::array<double, 2>> centres(const ChainShape& g, const TtState& s) {
  std::vector<std::array<double, 2>> out;
  auto add = [&](double x, double y, double heading, const std::vector<CapsuleShape>& caps) {
    for (const CapsuleShape& k : caps)
      out.push_back({x + k.offset * std::cos(heading) - k.lateral * std::sin(heading),
                     y + k.offset * std::sin(heading) + k.lateral * std::cos(heading)});
  };
  add(s[0], s[1], s[2], g.cart_capsules);
  const double base = s[2] - s[3];  // theta2 = 0: link 1 along the cart
  const double jx = s[0] - (g.l1 + g.radius) * std::cos(s[2]), jy = s[1] - (g.l1 + g.radius) * std::sin(s[2]);
  add(jx - g.r_f * std::cos(base), jy - g.r_f * std::sin(base), base, g.base_capsules);
  return out;
}

void test_primitive_checks(const ChainShape& shape, const char* name) {
  SearchParams p;
  p.alphas = {-0.45, -0.2, 0.0, 0.2, 0.45};
  const Grid g = random_grid(300, 400, 0.05, 30, 3.0, -2.0, 0.6);  // 15 m x 20 m
  const auto motions = motions_for(p, shape);
  std::vector<TtState> rolled;
  std::vector<StateTrig> trig;
  std::vector<double> slack;
  int same = 0, tried = 0, unchecked = 0, unchecked_wrong = 0, probed = 0, bound_below = 0;
  for (int n = 0; n < 4000; ++n) {
    const TtState s = random_state(g.grid, shape.theta1_max);
    const double c = std::cos(s[2]), sn = std::sin(s[2]);
    const double margin = n % 2 ? 0.1 : 0.0;
    capsule_slack(g.grid, shape, s, {c, sn, std::cos(s[3]), std::sin(s[3])}, margin, slack);
    for (const Motion& m : *motions) {
      Motion::HitchRows at;
      if (!m.rows_for(s[3], at)) continue;
      const TtState end = m.end(s, c, sn, at);
      m.roll(s, c, sn, rolled, trig);
      ++tried;
      same += m.clearance_from(g.grid, s, c, sn, at, margin, 0.0) == m.clearance(g.grid, rolled, trig, margin, 0.0);
      if (m.clear_throughout(slack, end[3] - s[3])) {
        ++unchecked;
        // every state of it (not only every second one) clear by the margin, and what the slack
        // proves: each capsule's centre in a cell that passes the check's one look-up
        unchecked_wrong += !footprints_clear(g.grid, shape, rolled.data() + 1, rolled.size() - 1, margin);
        const double keep = margin + 0.5 * g.grid.resolution, diagonal = std::sqrt(2.0) * g.grid.resolution;
        for (size_t k = 1; k < rolled.size(); ++k) {
          const auto at = centres(shape, rolled[k]);
          for (size_t j = 0; j < at.size(); ++j) {
            const CapsuleShape& c = j < shape.cart_capsules.size() ? shape.cart_capsules[j]
                                                                   : shape.base_capsules[j - shape.cart_capsules.size()];
            unchecked_wrong += !(g.grid.clearance(at[j][0], at[j][1]) > c.radius + keep + c.half_length + diagonal);
          }
        }
      }
      // the bound on how far each capsule's centre moves is one: with the slack of one capsule
      // set to how far its centre does move along the primitive, less a rounding (the cart's
      // bound is exact), and the rest free, not clear
      const auto from = centres(shape, s);
      std::vector<double> moved(from.size(), 0.0);
      for (size_t k = 1; k < rolled.size(); ++k) {
        const auto at = centres(shape, rolled[k]);
        for (size_t j = 0; j < at.size(); ++j)
          moved[j] = std::max(moved[j], std::hypot(at[j][0] - from[j][0], at[j][1] - from[j][1]));
      }
      for (size_t j = 0; j < moved.size(); ++j) {
        std::vector<double> probe(moved.size(), 1e9);
        probe[j] = moved[j] - 1e-9;
        ++probed;
        bound_below += m.clear_throughout(probe, end[3] - s[3]);
      }
    }
  }
  std::printf("%s: %d primitives, %d passed unchecked\n", name, tried, unchecked);
  CHECK(same == tried);
  CHECK(unchecked_wrong == 0);
  CHECK(bound_below == 0 && probed > 0);
  CHECK(unchecked > tried / 20);  // the bound is not vacuous: open space is passed unchecked
}

// The traversal cost summed by the motion (two passes, in chunks) equals cost_at summed over
// every second state roll() gives, for the search's primitives and for one of 3 m (150 steps:
// three chunks), on a random cost grid seen in a rotated frame.
void test_cost_sums() {
  Grid g = random_grid(300, 400, 0.05, 30, 3.0, -2.0, 0.6);
  std::vector<double> cost(g.distance.size());
  for (double& c : cost) c = uniform(0.0, 1.0);
  g.grid.cost = cost.data();
  ChainShape shape;
  SearchParams p;
  SearchParams long_one = p;
  long_one.primitive = 3.0;
  std::vector<TtState> rolled;
  int same = 0, tried = 0;
  for (const SearchParams* params : {&p, &long_one}) {
    for (double direction : {1.0, -1.0})
      for (double alpha : p.alphas) {
        const Motion m(direction, alpha, *params, shape);
        for (int n = 0; n < 200; ++n) {
          const TtState s = random_state(g.grid, shape.theta1_max);  // some end off the grid: cost 1 there
          const double c = std::cos(s[2]), sn = std::sin(s[2]);
          m.roll(s, rolled);
          double plain = 0.0;
          for (size_t k = 2; k < rolled.size(); k += 2) plain += g.grid.cost_at(rolled[k][0], rolled[k][1]);
          ++tried;
          same += m.cost_sum_from(g.grid, s, c, sn) == plain;
        }
      }
  }
  CHECK(same == tried);
}

}  // namespace

int main() {
  test_closed_set();
  test_cost_sums();
  ChainShape paper;
  test_primitive_checks(paper, "the paper's chain");
  ChainShape offset;  // two cart capsules either side, the base's ahead of its axle and to one side
  offset.cart_capsules = {{0.2, 0.15, 0.25, 0.12}, {0.2, -0.15, 0.25, 0.12}};
  offset.base_capsules = {{0.15, 0.05, 0.3, 0.18}};
  offset.cart_half_width = 0.27;
  test_primitive_checks(offset, "a chain of capsules off their axles");
  return cartpush::test::finish("test_search");
}
