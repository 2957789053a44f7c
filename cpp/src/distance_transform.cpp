#include "cartpush/distance_transform.hpp"

#include <cmath>
#include <limits>
#include <vector>

namespace cartpush::planning {

void distance_transform(const std::uint8_t* blocked, int rows, int cols, double resolution, double* out) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const size_t n_cols = static_cast<size_t>(cols);
  // 1. down and up each column (row by row, in memory order): the cells to the nearest
  // blocked cell of the same column, kept in `out` for now
  for (int r = 0; r < rows; ++r) {
    const size_t i = static_cast<size_t>(r) * n_cols;
    for (int c = 0; c < cols; ++c)
      out[i + c] = blocked[i + c] ? 0.0 : (r ? out[i + c - n_cols] + 1.0 : kInf);
  }
  for (int r = rows - 2; r >= 0; --r) {
    const size_t i = static_cast<size_t>(r) * n_cols;
    for (int c = 0; c < cols; ++c)
      if (out[i + n_cols + c] + 1.0 < out[i + c]) out[i + c] = out[i + n_cols + c] + 1.0;
  }
  // 2. along each row: min over p of (c - p)^2 + column(p)^2, the lower envelope of the
  // parabolas rooted at the row's cells that see a blocked cell in their column
  std::vector<double> f(n_cols), z(n_cols + 1);
  std::vector<int> v(n_cols);
  for (int r = 0; r < rows; ++r) {
    double* row = out + static_cast<size_t>(r) * n_cols;
    int k = -1;
    for (int q = 0; q < cols; ++q) {
      if (std::isinf(row[q])) continue;
      f[q] = row[q] * row[q];
      double s = -kInf;
      while (k >= 0) {
        const int p = v[k];
        s = ((f[q] + double(q) * q) - (f[p] + double(p) * p)) / (2.0 * (q - p));
        if (s > z[k]) break;
        --k;
      }
      ++k;
      v[k] = q, z[k] = k ? s : -kInf, z[k + 1] = kInf;
    }
    if (k < 0) {  // no blocked cell in any column this row sees: as far as it gets
      for (int q = 0; q < cols; ++q) row[q] = kInf;
      continue;
    }
    int j = 0;
    for (int q = 0; q < cols; ++q) {
      while (z[j + 1] < q) ++j;
      const double d = double(q - v[j]);
      row[q] = std::sqrt(d * d + f[v[j]]) * resolution;
    }
  }
}

}  // namespace cartpush::planning
