// Tests of voxel keypoints: the point nearest each voxel centre, deterministic tie-breaks.
#include "stages/initial_alignment/keypoints.h"

#include <gtest/gtest.h>

#include <algorithm>

namespace s2m {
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

}  // namespace
}  // namespace s2m
