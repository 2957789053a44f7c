#include "cartpush/free_space_heuristic.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <stdexcept>

namespace cartpush::planning {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr float kInfF = std::numeric_limits<float>::infinity();

int side_of(double reach) { return static_cast<int>(std::ceil(2.0 * reach / FreeSpaceTable::kCell)); }

Key lattice_key(const TtState& s) {
  return state_key(s, FreeSpaceTable::kLatticeXy, FreeSpaceTable::kLatticeHeading, FreeSpaceTable::kLatticeHitch);
}

// The table cell of a goal at (dx, dy, dtheta) from the origin; false outside.
bool cell_of(double reach, int side, double dx, double dy, double dtheta, int& ix, int& iy, int& it) {
  ix = static_cast<int>(std::floor((dx + reach) / FreeSpaceTable::kCell));
  iy = static_cast<int>(std::floor((dy + reach) / FreeSpaceTable::kCell));
  it = std::min(FreeSpaceTable::kHeadings - 1, static_cast<int>((wrap(dtheta) + kPi) / FreeSpaceTable::kHeading));
  return dx >= -reach && dy >= -reach && ix < side && iy < side;
}

}  // namespace

FreeSpaceTable::FreeSpaceTable(double reach, std::vector<float> values)
    : reach_(reach), side_(side_of(reach)), values_(std::move(values)) {
  if (!(reach > 0.0) || values_.size() != static_cast<size_t>(side_) * side_ * kHeadings)
    throw std::invalid_argument("a free-space table needs a positive reach and side x side x 36 values");
}

FreeSpaceTable FreeSpaceTable::build(const ChainShape& g, const SearchParams& p, double reach) {
  const int side = side_of(reach);
  std::vector<float> least(static_cast<size_t>(side) * side * kHeadings, kInfF);
  const auto tables = motions_for(p, g);
  const std::vector<Motion>& motions = *tables;
  struct Node {
    double g;
    TtState s;
    int direction;
  };
  std::vector<Node> nodes{{0.0, {0.0, 0.0, 0.0, 0.0}, 1}};  // forward, as the search's start
  using Entry = std::pair<double, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;
  heap.push({0.0, 0});
  ClosedSet closed;
  const double bound = reach + 2.0 * p.primitive;  // states a little beyond the table still lead back into it
  while (!heap.empty()) {
    const int i = heap.top().second;
    heap.pop();
    const Node n = nodes[static_cast<size_t>(i)];
    if (!closed.insert(lattice_key(n.s))) continue;
    int ix, iy, it;
    if (cell_of(reach, side, n.s[0], n.s[1], n.s[2], ix, iy, it)) {
      float& v = least[(static_cast<size_t>(ix) * side + iy) * kHeadings + it];
      v = std::min(v, static_cast<float>(n.g));
    }
    const double c = std::cos(n.s[2]), sn = std::sin(n.s[2]);
    for (const Motion& m : motions) {
      bool tabulated;
      const TtState e = m.end(n.s, c, sn, tabulated);
      // the hitch is monotone along a primitive: within its limit at both ends, within it all along
      if (!tabulated || std::abs(e[3]) > g.theta1_max) continue;
      if (std::abs(e[0]) > bound || std::abs(e[1]) > bound || closed.contains(lattice_key(e))) continue;
      const int direction = m.direction > 0 ? 1 : -1;
      double g2 = n.g + p.primitive * (direction > 0 ? 1.0 : p.reverse_cost) + p.steer_cost * std::abs(m.alpha);
      if (direction != n.direction) g2 += p.gear_change_cost;
      nodes.push_back({g2, e, direction});
      heap.push({g2, static_cast<int>(nodes.size()) - 1});
    }
  }
  // The search takes a goal within its tolerance: each cell the least of its neighbours'
  // (one cell and one heading either way).
  std::vector<float> values(least.size(), kInfF);
  for (int ix = 0; ix < side; ++ix)
    for (int iy = 0; iy < side; ++iy)
      for (int it = 0; it < kHeadings; ++it) {
        float best = kInfF;
        for (int a = -1; a <= 1; ++a)
          for (int b = -1; b <= 1; ++b)
            for (int t = -1; t <= 1; ++t) {
              const int jx = ix + a, jy = iy + b, jt = (it + t + kHeadings) % kHeadings;
              if (jx >= 0 && jy >= 0 && jx < side && jy < side)
                best = std::min(best, least[(static_cast<size_t>(jx) * side + jy) * kHeadings + jt]);
            }
        values[(static_cast<size_t>(ix) * side + iy) * kHeadings + it] = best;
      }
  return FreeSpaceTable(reach, std::move(values));
}

double FreeSpaceTable::at(double dx, double dy, double dtheta) const {
  int ix, iy, it;
  if (!cell_of(reach_, side_, dx, dy, dtheta, ix, iy, it)) return std::numeric_limits<double>::infinity();
  return values_[index(ix, iy, it)];
}

}  // namespace cartpush::planning
