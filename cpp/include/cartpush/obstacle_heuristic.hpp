// The global search's obstacle heuristic: the 2-D distance (m) from a cell to the goal's
// cell over the cells the cart's centre line may cross (farther than `blocked_within` from
// an obstacle), 8-connected, each step weighted by 1 + cost_weight x the mean traversal cost
// of its two cells.
//
// Computed lazily, as Smac's obstacle heuristic is: a search backward from the goal (A*
// toward the cell the forward search starts from, with the octile distance, which is
// consistent with these steps) that goes on only as far as the cells it is asked about. A
// cell's value is exact once it is closed, whichever cell the expansion was aimed at, so the
// values equal a full Dijkstra's and a re-plan to the same goal (from anywhere) reuses every
// cell already closed. The cells live in pages of 64 x 64 allocated when first touched: the
// memory follows the part of the map the routes cross, not the map's area.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "cartpush/hybrid_astar.hpp"

namespace cartpush::planning {

class ObstacleHeuristic {
 public:
  ObstacleHeuristic(const DistanceGrid& grid, double blocked_within, double cost_weight, int goal_row, int goal_col);

  // The value at a cell inside the grid (infinity where the goal does not reach it).
  double at(int row, int col);
  // Aims the expansion at this cell (the forward search's start) from now on.
  void aim(int row, int col);

  size_t closed_cells() const { return closed_; }
  size_t pages() const { return pages_in_use_; }
  int goal_row() const { return goal_row_; }
  int goal_col() const { return goal_col_; }
  double blocked_within() const { return blocked_within_; }
  double cost_weight() const { return cost_weight_; }

  std::mutex mutex;  // held by a search for as long as it reads this heuristic

 private:
  static constexpr int kShift = 6, kSide = 1 << kShift, kMask = kSide - 1;
  struct Page {
    double g[kSide * kSide];
    std::uint8_t closed[kSide * kSide];
  };
  struct Entry {  // an open cell: f = g + h; an entry left behind by a better one finds its cell closed
    double f;
    std::int32_t row, col;
    bool operator>(const Entry& o) const { return f > o.f; }
  };

  Page& page(int row, int col);
  double h(int row, int col) const;
  bool expand_one();  // closes one cell; false when nothing is left to expand

  const DistanceGrid& grid_;
  double blocked_within_, cost_weight_;
  int goal_row_, goal_col_;
  int aim_row_, aim_col_;
  int page_cols_;
  std::vector<std::unique_ptr<Page>> pages_;
  std::vector<Entry> open_;  // a binary heap (std::push_heap / pop_heap with greater)
  size_t closed_ = 0, pages_in_use_ = 0;
};

}  // namespace cartpush::planning
