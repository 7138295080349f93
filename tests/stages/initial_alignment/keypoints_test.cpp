// Tests of voxel keypoints: the point nearest each voxel centre, deterministic tie-breaks.
#include "stages/initial_alignment/keypoints.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

namespace s2m::align {
namespace {

TEST(VoxelKeypoints, PicksThePointNearestEachVoxelCentre) {
  const std::vector<Eigen::Vector3f> points = {
      {0.1f, 0.1f, 0.1f},     // voxel (0,0,0), 0.69 from its centre
      {0.5f, 0.5f, 0.4f},     // voxel (0,0,0), 0.1 from its centre: the pick
      {1.9f, 0.2f, 0.3f},     // voxel (1,0,0) alone
      {-0.5f, -0.5f, -0.5f},  // voxel (-1,-1,-1), exactly at its centre
      {-0.9f, -0.1f, -0.2f},  // same voxel, farther
  };
  EXPECT_EQ(voxel_keypoints(points, 1.0), (std::vector<int>{1, 2, 3}));
}

TEST(VoxelKeypoints, TieGoesToTheLowerIndexAndOrderDoesNotMatter) {
  // Two points symmetric about the centre (0.5, 0.5, 0.5) of voxel (0,0,0).
  const std::vector<Eigen::Vector3f> points = {{0.25f, 0.5f, 0.5f}, {0.75f, 0.5f, 0.5f}, {3.2f, 0.1f, 0.1f}};
  EXPECT_EQ(voxel_keypoints(points, 1.0), (std::vector<int>{0, 2}));
  const std::vector<Eigen::Vector3f> swapped = {points[1], points[0], points[2]};
  EXPECT_EQ(voxel_keypoints(swapped, 1.0), (std::vector<int>{0, 2}));
}

TEST(VoxelKeypoints, OnePerOccupiedVoxelOfAGrid) {
  // 20 x 20 grid at spacing 0.1 thinned by voxels of 0.4: 5 x 5 voxels (4 x 4 points each).
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j) points.emplace_back(0.05f + 0.1f * i, 0.05f + 0.1f * j, 0.2f);
  const std::vector<int> k = voxel_keypoints(points, 0.4);
  EXPECT_EQ(k.size(), 25u);
  EXPECT_TRUE(std::is_sorted(k.begin(), k.end()));
}

TEST(VoxelKeypoints, NonPositiveVoxelKeepsEveryPoint) {
  const std::vector<Eigen::Vector3f> points = {{0, 0, 0}, {0, 0, 0}, {1, 2, 3}};
  EXPECT_EQ(voxel_keypoints(points, 0.0), (std::vector<int>{0, 1, 2}));
}

TEST(VoxelKeypoints, ThrowsWhenTheGridWouldOverflow) {
  const std::vector<Eigen::Vector3f> points = {{0, 0, 0}, {1e6f, 0, 0}};
  EXPECT_THROW(voxel_keypoints(points, 1e-9), std::invalid_argument);
}

// A rigid motion moves the intrinsic grid with the cloud: the same points are picked. A grid fixed
// in the frame does not have that property (checked too, so the test shows what it guards).
TEST(IntrinsicVoxelKeypoints, SamePointsAfterARigidMotion) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 4000; ++i) points.emplace_back(2.0f * u(rng), 1.0f * u(rng), 0.3f * u(rng));  // distinct spreads
  Eigen::Isometry3f motion = Eigen::Isometry3f::Identity();
  motion.linear() = Eigen::AngleAxisf(1.1f, Eigen::Vector3f(0.3f, -0.5f, 0.8f).normalized()).toRotationMatrix();
  motion.translation() = Eigen::Vector3f(5.3f, -2.1f, 0.7f);
  std::vector<Eigen::Vector3f> moved;
  for (const auto& p : points) moved.push_back(motion * p);
  const std::vector<int> a = intrinsic_voxel_keypoints(points, 0.25);
  const std::vector<int> b = intrinsic_voxel_keypoints(moved, 0.25);
  std::vector<int> common;
  std::set_intersection(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(common));
  // Float rounding may move a point across a cell boundary or swap a near tie: a handful at most.
  EXPECT_GE(common.size(), a.size() - a.size() / 100) << a.size() << " vs " << b.size();
  const std::vector<int> fa = voxel_keypoints(points, 0.25);
  const std::vector<int> fb = voxel_keypoints(moved, 0.25);
  std::vector<int> fixed_common;
  std::set_intersection(fa.begin(), fa.end(), fb.begin(), fb.end(), std::back_inserter(fixed_common));
  EXPECT_LT(fixed_common.size(), fa.size() / 2);
}

TEST(IntrinsicVoxelKeypoints, GridCellsAreCentredOnTheCentroidAlongThePrincipalAxes) {
  // A lattice about the centroid (3, -1, 2), spreads 3.8 > 0.6 > 0.3 along x, y, z (so the
  // principal axes are x, y, z), x at 0.1 steps from -1.9 to 1.9, y in +-0.1, +-0.3, z in
  // +-0.05, +-0.15. Voxels of 1 from the centroid (either axis sign gives the same cells):
  // 4 x 2 x 2 cells, each picking the point nearest its centre (+-0.5 or +-1.5, +-0.5, +-0.5).
  std::vector<Eigen::Vector3f> points;
  for (int i = -19; i <= 19; ++i)
    for (float y : {-0.3f, -0.1f, 0.1f, 0.3f})
      for (float z : {-0.15f, -0.05f, 0.05f, 0.15f}) points.emplace_back(0.1f * i + 3.0f, y - 1.0f, z + 2.0f);
  const std::vector<int> picks = intrinsic_voxel_keypoints(points, 1.0);
  ASSERT_EQ(picks.size(), 16u);
  for (int i : picks) {
    const Eigen::Vector3f p = points[i] - Eigen::Vector3f(3.0f, -1.0f, 2.0f);
    const float ax = std::fabs(p.x());
    EXPECT_TRUE(std::fabs(ax - 0.5f) < 1e-4f || std::fabs(ax - 1.5f) < 1e-4f) << p.transpose();
    EXPECT_NEAR(std::fabs(p.y()), 0.3f, 1e-4f);
    EXPECT_NEAR(std::fabs(p.z()), 0.15f, 1e-4f);
  }
}

}  // namespace
}  // namespace s2m::align
