#include "cartpush/obstacle_heuristic.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

namespace cartpush::planning {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}

ObstacleHeuristic::ObstacleHeuristic(const DistanceGrid& grid, double blocked_within, double cost_weight,
                                     int goal_row, int goal_col)
    : grid_(grid),
      blocked_within_(blocked_within),
      cost_weight_(grid.cost ? cost_weight : 0.0),
      goal_row_(goal_row),
      goal_col_(goal_col),
      aim_row_(goal_row),
      aim_col_(goal_col),
      page_cols_((grid.cols + kMask) >> kShift) {
  pages_.resize(static_cast<size_t>((grid.rows + kMask) >> kShift) * page_cols_);
  Page& p = page(goal_row, goal_col);
  p.g[(goal_row & kMask) * kSide + (goal_col & kMask)] = 0.0;
  open_.push_back({0.0, goal_row, goal_col});
}

ObstacleHeuristic::Page& ObstacleHeuristic::page(int row, int col) {
  std::unique_ptr<Page>& p = pages_[static_cast<size_t>(row >> kShift) * page_cols_ + (col >> kShift)];
  if (!p) {
    p = std::make_unique<Page>();
    std::fill(std::begin(p->g), std::end(p->g), kInf);
    std::fill(std::begin(p->closed), std::end(p->closed), std::uint8_t{0});
    ++pages_in_use_;
  }
  return *p;
}

double ObstacleHeuristic::h(int row, int col) const {
  // the octile distance: a lower bound of every 8-connected path (each step costs at least
  // its length), and consistent
  const double dr = std::abs(row - aim_row_), dc = std::abs(col - aim_col_);
  return grid_.resolution * (std::max(dr, dc) + (std::sqrt(2.0) - 1.0) * std::min(dr, dc));
}

void ObstacleHeuristic::aim(int row, int col) {
  if (row == aim_row_ && col == aim_col_) return;
  aim_row_ = row, aim_col_ = col;
  // the open cells' tentative values stay what they are; only their order changes (the
  // closed cells' values are exact under any consistent heuristic)
  for (Entry& e : open_) e.f = page(e.row, e.col).g[(e.row & kMask) * kSide + (e.col & kMask)] + h(e.row, e.col);
  std::make_heap(open_.begin(), open_.end(), std::greater<Entry>());
}

bool ObstacleHeuristic::expand_one() {
  const double diag = grid_.resolution * std::sqrt(2.0);
  while (!open_.empty()) {
    std::pop_heap(open_.begin(), open_.end(), std::greater<Entry>());
    const int r = open_.back().row, c = open_.back().col;
    open_.pop_back();
    Page& p = page(r, c);
    const int k = (r & kMask) * kSide + (c & kMask);
    if (p.closed[k]) continue;  // reached again at a lower cost earlier
    p.closed[k] = 1;
    ++closed_;
    const double g = p.g[k];
    const size_t i = static_cast<size_t>(r) * grid_.cols + c;
    // inside its page a cell's neighbours share the page (the common case: no look-up)
    const bool inner = (r & kMask) > 0 && (r & kMask) < kMask && (c & kMask) > 0 && (c & kMask) < kMask;
    for (int dr = -1; dr <= 1; ++dr) {
      for (int dc = -1; dc <= 1; ++dc) {
        if (!dr && !dc) continue;
        const int rr = r + dr, cc = c + dc;
        if (rr < 0 || rr >= grid_.rows || cc < 0 || cc >= grid_.cols) continue;
        const size_t j = static_cast<size_t>(rr) * grid_.cols + cc;
        if (grid_.distance[j] <= blocked_within_) continue;  // blocked for the cart's centre line
        Page& q = inner ? p : page(rr, cc);
        const int kj = inner ? k + dr * kSide + dc : (rr & kMask) * kSide + (cc & kMask);
        if (q.closed[kj]) continue;
        double step = dr && dc ? diag : grid_.resolution;
        // the traversal cost the search pays, averaged over the two cells: a lower bound of what
        // the cart's centre pays along any path through them
        if (cost_weight_ > 0.0) step *= 1.0 + cost_weight_ * 0.5 * (grid_.cost[i] + grid_.cost[j]);
        const double nd = g + step;
        if (nd < q.g[kj]) {
          q.g[kj] = nd;
          open_.push_back({nd + h(rr, cc), rr, cc});
          std::push_heap(open_.begin(), open_.end(), std::greater<Entry>());
        }
      }
    }
    return true;
  }
  return false;
}

double ObstacleHeuristic::at(int row, int col) {
  Page& p = page(row, col);
  const int k = (row & kMask) * kSide + (col & kMask);
  while (!p.closed[k])
    if (!expand_one()) return kInf;  // every cell the goal reaches is closed: this one is not among them
  return p.g[k];
}

}  // namespace cartpush::planning
