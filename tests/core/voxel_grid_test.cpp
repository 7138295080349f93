// Tests of the shared voxel grid: known clusters become one cell each, in first-point order, and
// a rigid motion of the points leaves the grouping as it was.
#include "pipeline/core/voxel_grid.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

namespace s2m {
namespace {

// 27 tight clusters of 5 points, 10 cells apart, points interleaved across clusters.
std::vector<Eigen::Vector3f> clusters(std::vector<int>* cluster_of) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> jitter(-0.05f, 0.05f);
  std::vector<Eigen::Vector3f> pts;
  for (int k = 0; k < 5; ++k)
    for (int c = 0; c < 27; ++c) {
      const Eigen::Vector3f centre(10.0f * (c % 3), 10.0f * ((c / 3) % 3), 10.0f * (c / 9) + 0.3f * c);
      pts.push_back(centre + Eigen::Vector3f(jitter(rng), jitter(rng), jitter(rng)));
      cluster_of->push_back(c);
    }
  return pts;
}

TEST(VoxelGrid, ClustersAreCellsInFirstPointOrder) {
  std::vector<int> cluster_of;
  const std::vector<Eigen::Vector3f> pts = clusters(&cluster_of);
  // Cells of edge 4: each cluster (0.1 wide) lies in one cell unless it straddles a border; with
  // the clusters 10 apart no cell holds two clusters.
  const VoxelGroups g = voxel_groups(pts, 4.0, 2);
  ASSERT_EQ(g.order.size(), pts.size());
  ASSERT_GE(g.size(), 27u);
  size_t previous_first = 0;
  for (size_t c = 0; c < g.size(); ++c) {
    const int cluster = cluster_of[g.order[g.begin[c]]];
    for (size_t j = g.begin[c]; j < g.begin[c + 1]; ++j) {
      EXPECT_EQ(cluster_of[g.order[j]], cluster);
      if (j > g.begin[c]) {
        EXPECT_LT(g.order[j - 1], g.order[j]);  // by index within a cell
      }
    }
    if (c > 0) {
      EXPECT_LT(previous_first, g.order[g.begin[c]]);  // cells in first-point order
    }
    previous_first = g.order[g.begin[c]];
  }
}

TEST(VoxelGrid, RigidMotionKeepsTheGrouping) {
  std::vector<int> cluster_of;
  const std::vector<Eigen::Vector3f> pts = clusters(&cluster_of);
  Eigen::Isometry3f motion = Eigen::Isometry3f::Identity();
  motion.linear() = Eigen::AngleAxisf(0.7f, Eigen::Vector3f(1, -2, 0.5f).normalized()).toRotationMatrix();
  motion.translation() = Eigen::Vector3f(120.0f, -35.0f, 8.0f);
  std::vector<Eigen::Vector3f> moved;
  for (const Eigen::Vector3f& p : pts) moved.push_back(motion * p);
  const VoxelGroups a = voxel_groups(pts, 4.0), b = voxel_groups(moved, 4.0);
  EXPECT_EQ(a.order, b.order);
  EXPECT_EQ(a.begin, b.begin);
  // A world-aligned grid would split the moved clusters differently; this one does not care where
  // the points sit, but it does care about the cell size.
  EXPECT_NE(voxel_groups(pts, 30.0).size(), a.size());
}

}  // namespace
}  // namespace s2m
