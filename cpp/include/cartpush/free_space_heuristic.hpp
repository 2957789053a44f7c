// The global search's free-space heuristic (Dolgov et al.'s "non-holonomic without
// obstacles" heuristic, from the search's own primitives): the least cost of the search's own
// motions, with its own costs (reversing, gear changes, steering; no traversal cost), from a
// state at the origin with the hitch straight to every goal pose within `reach`, tabulated
// once per chain and search parameters. The obstacle heuristic knows the walls but not that
// the cart must turn (a goal behind the cart costs a loop); this knows the turns but not the
// walls: the search takes the larger.
//
// Built by a Dijkstra over the primitives in free space on a coarser lattice than the
// search's (kCell m, kHeading rad, kHitch rad: a heuristic need not be exact, and the table
// builds in a few tenths of a second), then each goal cell given the least of its
// neighbours' (the goal's tolerance). A goal cell the lattice never reached is infinite
// there (the search falls back on its turn term).
#pragma once

#include <vector>

#include "cartpush/hybrid_astar.hpp"

namespace cartpush::planning {

class FreeSpaceTable {
 public:
  static constexpr double kCell = 0.15, kHeading = 0.17453292519943295;  // the table's cells: 15 cm, 10 degrees
  static constexpr double kLatticeXy = 0.3, kLatticeHeading = 0.2617993877991494, kLatticeHitch = 0.3;
  static constexpr int kHeadings = 36;

  // Builds the table for goals within `reach` m (each axis) of the start.
  static FreeSpaceTable build(const ChainShape& shape, const SearchParams& params, double reach);
  // A table of given values (side x side x kHeadings, [x][y][heading]), as `values` returns them.
  FreeSpaceTable(double reach, std::vector<float> values);

  // The cost from a state to a goal at (dx, dy) in the state's frame with heading dtheta
  // relative to it; infinity outside the table or where no primitive reached.
  double at(double dx, double dy, double dtheta) const;

  double reach() const { return reach_; }
  int side() const { return side_; }
  const std::vector<float>& values() const { return values_; }

 private:
  size_t index(int ix, int iy, int it) const { return (static_cast<size_t>(ix) * side_ + iy) * kHeadings + it; }
  double reach_;
  int side_;
  std::vector<float> values_;
};

}  // namespace cartpush::planning
