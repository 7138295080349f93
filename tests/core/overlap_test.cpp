// overlap_spread on hand-computable cases: two samplings of a plane a known distance apart, the
// pose that closes the gap, reversed normals, and the distance bound.
#include "pipeline/core/overlap.h"

#include <gtest/gtest.h>

#include "pipeline/core/errors.h"

namespace s2m {
namespace {

// A 21 x 21 grid of spacing 0.1 on the plane z = height, normals +z (or -z when flipped).
PointCloud plane_grid(double height, bool flipped = false) {
  PointCloud c;
  for (int i = -10; i <= 10; ++i) {
    for (int j = -10; j <= 10; ++j) {
      c.points.emplace_back(0.1f * i, 0.1f * j, static_cast<float>(height));
      c.normals.emplace_back(0.0f, 0.0f, flipped ? -1.0f : 1.0f);
    }
  }
  return c;
}

TEST(OverlapSpread, ParallelPlanesGiveTheirGapTimesTheMadFactor) {
  const PointCloud target = plane_grid(0.0);
  const PointCloud source = plane_grid(0.01);
  const KdTree tree(target.points);
  const OverlapSpread apart = overlap_spread(source, target, tree, Eigen::Isometry3d::Identity(), 0.05);
  EXPECT_EQ(apart.pairs, 441u);
  EXPECT_NEAR(apart.spread, 1.4826 * 0.01, 1e-7);
  // The pose that puts the source onto the target leaves nothing.
  Eigen::Isometry3d down = Eigen::Isometry3d::Identity();
  down.translation() = Eigen::Vector3d(0, 0, -0.01);
  const OverlapSpread closed = overlap_spread(source, target, tree, down, 0.05);
  EXPECT_EQ(closed.pairs, 441u);
  EXPECT_NEAR(closed.spread, 0.0, 1e-7);
  // Sliding along the plane by half a grid step changes no plane distance.
  Eigen::Isometry3d slide = down;
  slide.translation().x() = 0.05;
  EXPECT_NEAR(overlap_spread(source, target, tree, slide, 0.08).spread, 0.0, 1e-7);
}

TEST(OverlapSpread, ReversedNormalsAndFarPointsAreNoPartners) {
  const PointCloud target = plane_grid(0.0);
  const KdTree tree(target.points);
  EXPECT_EQ(overlap_spread(plane_grid(0.01, true), target, tree, Eigen::Isometry3d::Identity(), 0.05).pairs, 0u);
  const OverlapSpread far = overlap_spread(plane_grid(0.2), target, tree, Eigen::Isometry3d::Identity(), 0.05);
  EXPECT_EQ(far.pairs, 0u);
  EXPECT_EQ(far.spread, 0.0);
  PointCloud bare = plane_grid(0.01);
  bare.normals.clear();
  EXPECT_THROW(overlap_spread(bare, target, tree, Eigen::Isometry3d::Identity(), 0.05), StageError);
}

}  // namespace
}  // namespace s2m
