// Voxel cells in the intrinsic frame, grouped by key and put in first-point order.
#include "pipeline/core/voxel_grid.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include "pipeline/core/intrinsic_frame.h"
#include "pipeline/core/parallel.h"

namespace s2m {

VoxelGroups voxel_groups(const std::vector<Eigen::Vector3f>& points, double voxel, int threads) {
  const size_t n = points.size();
  VoxelGroups g;
  if (n == 0) return g;
  const IntrinsicFrame frame = intrinsic_frame(points);
  using Key = std::array<int64_t, 3>;
  std::vector<Key> keys(n);
  const double inv = 1.0 / voxel;
  const int t = omp_threads(threads);
#pragma omp parallel for num_threads(t) schedule(static) if (t > 1)
  for (long long i = 0; i < static_cast<long long>(n); ++i) {
    const Eigen::Vector3d c = (frame.local(points[i].cast<double>()) * inv).array().floor();
    keys[i] = {static_cast<int64_t>(c.x()), static_cast<int64_t>(c.y()), static_cast<int64_t>(c.z())};
  }
  // Grouped by key, ties by point index; the cells then go in the order of their first point.
  std::vector<uint32_t> sorted(n);
  std::iota(sorted.begin(), sorted.end(), 0u);
  std::sort(sorted.begin(), sorted.end(),
            [&](uint32_t a, uint32_t b) { return keys[a] != keys[b] ? keys[a] < keys[b] : a < b; });
  std::vector<size_t> start;  // cell c (key order) holds sorted[start[c] .. start[c + 1])
  for (size_t j = 0; j < n; ++j)
    if (j == 0 || keys[sorted[j]] != keys[sorted[j - 1]]) start.push_back(j);
  const size_t cells = start.size();
  start.push_back(n);
  std::vector<uint32_t> cell_order(cells);
  std::iota(cell_order.begin(), cell_order.end(), 0u);
  std::sort(cell_order.begin(), cell_order.end(),
            [&](uint32_t a, uint32_t b) { return sorted[start[a]] < sorted[start[b]]; });
  g.order.reserve(n);
  g.begin.reserve(cells + 1);
  for (uint32_t c : cell_order) {
    g.begin.push_back(g.order.size());
    g.order.insert(g.order.end(), sorted.begin() + static_cast<long>(start[c]),
                   sorted.begin() + static_cast<long>(start[c + 1]));
  }
  g.begin.push_back(n);
  return g;
}

}  // namespace s2m
