// The global search's obstacle heuristic: the 2-D distance (m) from a cell to the goal's
// cell over the cells the cart's centre line may cross (farther than `blocked_within` from
// an obstacle), 8-connected, each step weighted by 1 + cost_weight x the mean traversal cost
// of its two cells.
//
// On a grid coarser than the map's if asked, as Smac downsamples its obstacle heuristic:
// cells of about a given size (factor_for: a whole number of the map's cells a side). A coarse cell may be
// crossed if any of its map cells may (the goal's cell always may), at the least traversal
// cost among those: the coarse grid connects every pair of cells the map's connects, so a
// start the heuristic does not reach has no path. For a quarter or less of the cells, its
// values are not a bound: on navigation2's depot at 10 cm, up to a coarse diagonal above the
// map-cell distances and, where the lower costs add up, up to 9 % below them (the search's
// weight on its heuristic trades 10 % anyway; tests/test_obstacle_heuristic.py).
//
// Computed lazily, as Smac's is: a search backward from the goal (A* toward the cell the
// forward search starts from, with the octile distance, which is consistent with these
// steps) that goes on only as far as the cells it is asked about. A cell's value is exact
// once it is closed, whichever cell the expansion was aimed at, so the values equal a full
// Dijkstra's on the coarse grid and a re-plan to the same goal (from anywhere) reuses every
// cell already closed. The coarse cells live in pages of 64 x 64 built from the map's cells
// when first touched: the memory and the work follow the part of the map the routes cross,
// not the map's area.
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
  // Map cells a side of a coarse cell of about `cell` m (1: the map's own; so for a cell of 0).
  static int factor_for(double resolution, double cell);

  // `factor`: map cells a side of the heuristic's cells (1: the map's own).
  ObstacleHeuristic(const DistanceGrid& grid, double blocked_within, double cost_weight, int goal_row, int goal_col,
                    int factor = 1);

  // The value at a map cell inside the grid (infinity where the goal does not reach it).
  double at(int row, int col);
  // Aims the expansion at this map cell (the forward search's start) from now on.
  void aim(int row, int col);

  // Whether this is the heuristic a search to the goal's map cell (goal_row, goal_col) needs:
  // made for that cell, body width, traversal weight and cell size.
  bool fits(int goal_row, int goal_col, double blocked_within, double cost_weight, int factor) const {
    return goal_row_ == goal_row && goal_col_ == goal_col && blocked_within_ == blocked_within &&
           cost_weight_ == cost_weight && factor_ == factor;
  }
  size_t closed_cells() const { return closed_; }  // coarse cells
  size_t pages() const { return pages_in_use_; }

  std::mutex mutex;  // held by a search for as long as it reads this heuristic

 private:
  static constexpr int kShift = 6, kSide = 1 << kShift, kMask = kSide - 1;
  struct Page {
    double g[kSide * kSide];
    double cost[kSide * kSide];  // the coarse cell's traversal cost; negative: blocked
    std::uint8_t closed[kSide * kSide];
  };
  struct Entry {  // an open cell: f = g + h; an entry left behind by a better one finds its cell closed
    double f;
    std::int32_t row, col;
    bool operator>(const Entry& o) const { return f > o.f; }
  };

  Page& page(int row, int col);  // coarse cell
  double h(int row, int col) const;
  bool expand_one();  // closes one cell; false when nothing is left to expand

  const DistanceGrid& grid_;
  double blocked_within_, cost_weight_;
  int factor_, rows_, cols_;  // the coarse grid's
  double resolution_;         // the coarse cells' size (m)
  int goal_row_, goal_col_;   // the map cell
  int aim_row_, aim_col_;     // coarse
  int page_cols_;
  std::vector<std::unique_ptr<Page>> pages_;
  std::vector<Entry> open_;  // a binary heap (std::push_heap / pop_heap with greater)
  size_t closed_ = 0, pages_in_use_ = 0;
};

}  // namespace cartpush::planning
