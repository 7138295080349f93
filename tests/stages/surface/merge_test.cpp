// Merging posed scans (points moved, normals rotated, scan index kept, unposed scans left out)
// and grid thinning (centroids per cube, two-sided cubes kept apart), on hand-computed cases.
#include "stages/surface/merge.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>

#include "pipeline/core/errors.h"

namespace s2m::surface {
namespace {

PointCloud cloud_of(std::vector<Eigen::Vector3f> points, std::vector<Eigen::Vector3f> normals) {
  PointCloud c;
  c.points = std::move(points);
  c.normals = std::move(normals);
  return c;
}

TEST(MergeClouds, AppliesPosesRotatesNormalsAndRecordsTheScan) {
  // Scan 1 turned 90 degrees about z and moved by (1, 2, 3): (1, 0, 0) -> (1, 3, 3), normal
  // (1, 0, 0) -> (0, 1, 0).
  const std::vector<PointCloud> clouds = {
      cloud_of({{0, 0, 0}, {0, 0, 1}}, {{0, 0, 1}, {0, 0, 2}}),
      cloud_of({{1, 0, 0}}, {{1, 0, 0}}),
      cloud_of({{5, 5, 5}}, {{1, 0, 0}}),
  };
  Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
  turn.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  turn.translation() = Eigen::Vector3d(1, 2, 3);
  const std::vector<std::optional<Eigen::Isometry3d>> poses = {Eigen::Isometry3d::Identity(), turn,
                                                               std::nullopt};
  const MergedCloud m = merge_clouds(clouds, poses);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m.scan, (std::vector<uint16_t>{0, 0, 1}));
  EXPECT_TRUE(m.points[1].isApprox(Eigen::Vector3f(0, 0, 1)));
  EXPECT_TRUE(m.normals[1].isApprox(Eigen::Vector3f(0, 0, 1)));  // renormalised
  EXPECT_NEAR((m.points[2] - Eigen::Vector3f(1, 3, 3)).norm(), 0, 1e-6);
  EXPECT_NEAR((m.normals[2] - Eigen::Vector3f(0, 1, 0)).norm(), 0, 1e-6);
}

TEST(MergeClouds, DropsPointsWithoutUsableNormalOrCoordinates) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<PointCloud> clouds = {
      cloud_of({{0, 0, 0}, {1, 0, 0}, {nan, 0, 0}}, {{0, 0, 0}, {0, 1, 0}, {0, 1, 0}})};
  const MergedCloud m = merge_clouds(clouds, {Eigen::Isometry3d::Identity()});
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m.points[0], Eigen::Vector3f(1, 0, 0));
}

TEST(MergeClouds, MismatchesAndMissingNormalsAreErrors) {
  const std::vector<PointCloud> clouds = {cloud_of({{0, 0, 0}}, {})};
  EXPECT_THROW(merge_clouds(clouds, {}), StageError);
  EXPECT_THROW(merge_clouds(clouds, {Eigen::Isometry3d::Identity()}), StageError);
  // Without a pose the cloud is not looked at.
  EXPECT_EQ(merge_clouds(clouds, {std::nullopt}).size(), 0u);
}

MergedCloud merged_of(std::vector<Eigen::Vector3f> points, std::vector<Eigen::Vector3f> normals,
                      std::vector<uint16_t> scans) {
  MergedCloud m;
  m.points = std::move(points);
  m.normals = std::move(normals);
  m.scan = std::move(scans);
  return m;
}

TEST(ThinCloud, OnePointPerCubeAtTheCentroidOfAgreeingPoints) {
  // Cube (0,0,0) of edge 1 holds three points facing +z (one of them from scan 7, nearest the
  // centroid) and one facing -z (dropped from the average); cube (2,0,0) holds one point.
  const MergedCloud in = merged_of(
      {{0.1f, 0.1f, 0.5f}, {0.5f, 0.5f, 0.5f}, {0.9f, 0.9f, 0.5f}, {0.2f, 0.8f, 0.1f}, {2.5f, 0.5f, 0.5f}},
      {{0, 0, 1}, {0, 0, 1}, {0, 1, 0}, {0, 0, -1}, {1, 0, 0}}, {1, 7, 1, 2, 3});
  const MergedCloud out = thin_cloud(in, 1.0);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_NEAR((out.points[0] - Eigen::Vector3f(0.5f, 0.5f, 0.5f)).norm(), 0, 1e-6);
  // Mean of the three agreeing normals (0,0,1), (0,0,1), (0,1,0), renormalised.
  EXPECT_NEAR((out.normals[0] - Eigen::Vector3f(0, 1, 2).normalized()).norm(), 0, 1e-6);
  EXPECT_EQ(out.scan[0], 7);
  EXPECT_EQ(out.points[1], Eigen::Vector3f(2.5f, 0.5f, 0.5f));
  EXPECT_EQ(out.scan[1], 3);
}

TEST(ThinCloud, OppositeSidesOfASheetAreNotAveraged) {
  // Two sides of a thin plate in one cube: the normals cancel, so the point nearest the cube
  // centre (0.5, 0.5, 0.5) is kept with its own normal.
  const MergedCloud in =
      merged_of({{0.5f, 0.5f, 0.45f}, {0.5f, 0.5f, 0.6f}}, {{0, 0, -1}, {0, 0, 1}}, {0, 1});
  const MergedCloud out = thin_cloud(in, 1.0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out.points[0], Eigen::Vector3f(0.5f, 0.5f, 0.45f));
  EXPECT_EQ(out.normals[0], Eigen::Vector3f(0, 0, -1));
  EXPECT_EQ(out.scan[0], 0);
}

TEST(ThinCloud, NegativeCoordinatesAndZeroSpacing) {
  const MergedCloud in = merged_of({{-0.5f, 0, 0}, {0.5f, 0, 0}}, {{1, 0, 0}, {1, 0, 0}}, {0, 0});
  EXPECT_EQ(thin_cloud(in, 1.0).size(), 2u);  // cubes [-1, 0) and [0, 1)
  EXPECT_EQ(thin_cloud(in, 4.0).size(), 2u);  // still split at 0
  EXPECT_EQ(thin_cloud(in, 0.0).size(), 2u);  // off
  const MergedCloud one =
      thin_cloud(merged_of({{0.5f, 0, 0}, {1.5f, 0, 0}}, {{1, 0, 0}, {1, 0, 0}}, {0, 0}), 4.0);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one.points[0], Eigen::Vector3f(1.0f, 0, 0));
}

}  // namespace
}  // namespace s2m::surface
