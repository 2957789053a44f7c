#include "cartpush/obstacle_heuristic.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

namespace cartpush::planning {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}

int ObstacleHeuristic::factor_for(double resolution, double cell) {
  return std::max(1, static_cast<int>(std::lround(cell / resolution)));
}

ObstacleHeuristic::ObstacleHeuristic(const DistanceGrid& grid, double blocked_within, double cost_weight,
                                     int goal_row, int goal_col, int factor)
    : grid_(grid),
      blocked_within_(blocked_within),
      cost_weight_(grid.cost ? cost_weight : 0.0),
      factor_(std::max(1, factor)),
      rows_((grid.rows + factor_ - 1) / factor_),
      cols_((grid.cols + factor_ - 1) / factor_),
      resolution_(grid.resolution * factor_),
      goal_row_(goal_row),
      goal_col_(goal_col),
      aim_row_(goal_row / factor_),
      aim_col_(goal_col / factor_),
      page_cols_((cols_ + kMask) >> kShift) {
  pages_.resize(static_cast<size_t>((rows_ + kMask) >> kShift) * page_cols_);
  const int r = goal_row / factor_, c = goal_col / factor_;
  page(r, c).g[(r & kMask) * kSide + (c & kMask)] = 0.0;
  open_.push_back({0.0, r, c});
}

ObstacleHeuristic::Page& ObstacleHeuristic::page(int row, int col) {
  std::unique_ptr<Page>& p = pages_[static_cast<size_t>(row >> kShift) * page_cols_ + (col >> kShift)];
  if (!p) {
    p.reset(new Page);  // not value-initialised: every array is written below
    std::fill(std::begin(p->g), std::end(p->g), kInf);
    std::fill(std::begin(p->closed), std::end(p->closed), std::uint8_t{0});
    // each coarse cell from its map cells: crossable if any is, at the least cost of those
    const int r0 = row & ~kMask, c0 = col & ~kMask;
    for (int a = 0; a < kSide; ++a) {
      for (int b = 0; b < kSide; ++b) {
        double least = -1.0;
        const int fr = (r0 + a) * factor_, fc = (c0 + b) * factor_;
        for (int i = fr; i < std::min(fr + factor_, grid_.rows); ++i) {
          for (int j = fc; j < std::min(fc + factor_, grid_.cols); ++j) {
            const size_t n = static_cast<size_t>(i) * grid_.cols + j;
            if (grid_.distance[n] <= blocked_within_ && !(i == goal_row_ && j == goal_col_)) continue;
            const double cost = grid_.cost ? grid_.cost[n] : 0.0;
            if (least < 0.0 || cost < least) least = cost;
          }
        }
        p->cost[a * kSide + b] = least;
      }
    }
    ++pages_in_use_;
  }
  return *p;
}

double ObstacleHeuristic::h(int row, int col) const {
  // the octile distance: a lower bound of every 8-connected path (each step costs at least
  // its length), and consistent
  const double dr = std::abs(row - aim_row_), dc = std::abs(col - aim_col_);
  return resolution_ * (std::max(dr, dc) + (std::sqrt(2.0) - 1.0) * std::min(dr, dc));
}

void ObstacleHeuristic::aim(int row, int col) {
  row /= factor_, col /= factor_;
  if (row == aim_row_ && col == aim_col_) return;
  aim_row_ = row, aim_col_ = col;
  // the open cells' tentative values stay what they are; only their order changes (the
  // closed cells' values are exact under any consistent heuristic)
  for (Entry& e : open_) e.f = page(e.row, e.col).g[(e.row & kMask) * kSide + (e.col & kMask)] + h(e.row, e.col);
  std::make_heap(open_.begin(), open_.end(), std::greater<Entry>());
}

bool ObstacleHeuristic::expand_one() {
  const double diag = resolution_ * std::sqrt(2.0);
  while (!open_.empty()) {
    std::pop_heap(open_.begin(), open_.end(), std::greater<Entry>());
    const int r = open_.back().row, c = open_.back().col;
    open_.pop_back();
    Page& p = page(r, c);
    const int k = (r & kMask) * kSide + (c & kMask);
    if (p.closed[k]) continue;  // reached again at a lower cost earlier
    p.closed[k] = 1;
    ++closed_;
    const double g = p.g[k], own = p.cost[k];
    // inside its page a cell's neighbours share the page (the common case: no look-up)
    const bool inner = (r & kMask) > 0 && (r & kMask) < kMask && (c & kMask) > 0 && (c & kMask) < kMask;
    for (int dr = -1; dr <= 1; ++dr) {
      for (int dc = -1; dc <= 1; ++dc) {
        const int rr = r + dr, cc = c + dc;
        if ((!dr && !dc) || rr < 0 || rr >= rows_ || cc < 0 || cc >= cols_) continue;
        Page& q = inner ? p : page(rr, cc);
        const int kj = inner ? k + dr * kSide + dc : (rr & kMask) * kSide + (cc & kMask);
        if (q.closed[kj] || q.cost[kj] < 0.0) continue;  // closed, or blocked for the cart's centre line
        double step = dr && dc ? diag : resolution_;
        // the traversal cost the search pays, averaged over the two cells: a lower bound of what
        // the cart's centre pays along any path through them
        if (cost_weight_ > 0.0) step *= 1.0 + cost_weight_ * 0.5 * (own + q.cost[kj]);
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
  row /= factor_, col /= factor_;
  Page& p = page(row, col);
  const int k = (row & kMask) * kSide + (col & kMask);
  while (!p.closed[k])
    if (!expand_one()) return kInf;  // every cell the goal reaches is closed: this one is not among them
  return p.g[k];
}

}  // namespace cartpush::planning
