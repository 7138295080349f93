// The one voxel grid: points grouped into cubic cells laid out in the points' intrinsic frame
// (intrinsic_frame.h), so that a rigid motion of the points moves the cells with them, listed in
// the order of each cell's first point (the points' own order, which a motion does not change).
// Preprocess's downsampling and the ICP pyramid both group by it.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace s2m {

struct VoxelGroups {
  // Point indices grouped by cell, by index within a cell; cell g holds
  // order[begin[g] .. begin[g + 1]). begin has one entry per cell plus the end.
  std::vector<uint32_t> order;
  std::vector<size_t> begin;

  size_t size() const { return begin.empty() ? 0 : begin.size() - 1; }
};

// Cells of edge `voxel` (> 0). The points must be finite: one NaN would move every point's cell
// through the frame. `threads` <= 0: all (omp_threads). Deterministic and identical for any
// thread count.
VoxelGroups voxel_groups(const std::vector<Eigen::Vector3f>& points, double voxel, int threads = 1);

}  // namespace s2m
