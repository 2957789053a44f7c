// The costmap's distance grid: the exact Euclidean distance transform of a grid of blocked
// cells (Felzenszwalb & Huttenlocher, Theory of Computing 8, 2012: the lower envelope of
// parabolas, one pass down the columns and one along the rows), in O(cells) time and one row
// of scratch memory besides the output. The same values as scipy.ndimage's
// distance_transform_edt (the square root of the same integer, times the resolution), which
// needs some 30 bytes a cell for its feature transform.
#pragma once

#include <cstddef>
#include <cstdint>

namespace cartpush::planning {

// out[r * cols + c]: resolution x the distance from cell (r, c)'s centre to the nearest
// blocked cell's centre (0 on a blocked cell; infinity everywhere if none is blocked).
void distance_transform(const std::uint8_t* blocked, int rows, int cols, double resolution, double* out);

}  // namespace cartpush::planning
