// Reeds-Shepp paths: the shortest paths of a car that drives forward and backward with a
// bounded curvature (Reeds & Shepp, Pacific J. Math. 145(2), 1990), the analytic expansion
// and the non-holonomic heuristic of the global search.
//
// The formulas are the paper's families (CSC, CCC, CCCC, CCSC, CCSCC with their time-flips,
// reflections and backward forms, with the two typos Desaulniers and Soumis pointed out
// corrected); every candidate is integrated and kept only if it ends at the goal, so a
// candidate that a formula gets wrong is never returned.
#pragma once

#include <array>
#include <vector>

namespace cartpush::planning {

// One segment: curvature sign (+1 left, -1 right, 0 straight) and signed length (m; negative
// drives backward).
struct RsSegment {
  int turn;
  double length;
};

struct RsPath {
  std::vector<RsSegment> segments;
  double length = 0.0;  // sum of |length|
  bool found = false;
};

// The shortest Reeds-Shepp path from pose a to pose b (x, y, heading) with turning radius
// `radius`.
RsPath reeds_shepp(const std::array<double, 3>& a, const std::array<double, 3>& b, double radius);

}  // namespace cartpush::planning
