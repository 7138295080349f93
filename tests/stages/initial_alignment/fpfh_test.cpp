// Tests of FPFH: hand-computed pair features, the exact descriptor of a plane, rigid invariance,
// plane vs sphere, thread independence.
#include "stages/initial_alignment/fpfh.h"

#include <gtest/gtest.h>

#include "tests/stages/initial_alignment/align_test_data.h"

namespace s2m::align {
namespace {

using test::kPi;

TEST(PairFeature, CoplanarNormalsGiveZeroAngles) {
  const PairFeature f = pair_feature({0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 0, 1});
  ASSERT_TRUE(f.valid);
  EXPECT_NEAR(f.theta, 0, 1e-12);
  EXPECT_NEAR(f.alpha, 0, 1e-12);
  EXPECT_NEAR(f.phi, 0, 1e-12);
  EXPECT_NEAR(f.distance, 1, 1e-12);
}

TEST(PairFeature, HandComputedTiltedNormalAndOrderIndependence) {
  // n2 tilted 30 degrees toward +x: it makes the smaller angle with the line, so p2 is the source:
  // d = (-1,0,0), u = n2, v = (0,1,0), w = (-cos30, 0, sin30); phi = u.d = -sin30,
  // alpha = v.n1 = 0, theta = atan2(w.n1, u.n1) = atan2(sin30, cos30) = 30 degrees.
  const Eigen::Vector3f n2(0.5f, 0.0f, std::sqrt(3.0f) / 2);
  const PairFeature f = pair_feature({0, 0, 0}, {0, 0, 1}, {1, 0, 0}, n2);
  ASSERT_TRUE(f.valid);
  EXPECT_NEAR(f.theta, kPi / 6, 1e-6);
  EXPECT_NEAR(f.alpha, 0, 1e-6);
  EXPECT_NEAR(f.phi, -0.5, 1e-6);
  const PairFeature g = pair_feature({1, 0, 0}, n2, {0, 0, 0}, {0, 0, 1});
  EXPECT_NEAR(g.theta, f.theta, 1e-9);
  EXPECT_NEAR(g.alpha, f.alpha, 1e-9);
  EXPECT_NEAR(g.phi, f.phi, 1e-9);
}

TEST(PairFeature, CoincidentPointsAreInvalid) {
  EXPECT_FALSE(pair_feature({1, 2, 3}, {0, 0, 1}, {1, 2, 3}, {0, 0, 1}).valid);
}

TEST(Fpfh, PlaneHasAllMassInTheCentreBins) {
  // Every pair on a plane has theta = alpha = phi = 0: bin 5 of each angle, 100 from SPFH(p) and
  // 100 from the weighted neighbours.
  const PointCloud plane = test::sample_plane(30, 0.01);
  const std::vector<FpfhDescriptor> d = compute_fpfh(plane.points, plane.normals, {465}, 0.05, 1);
  ASSERT_EQ(d.size(), 1u);
  for (int b = 0; b < kFpfhDims; ++b) EXPECT_NEAR(d[0][b], (b % kFpfhBins == 5) ? 200.0f : 0.0f, 1e-3) << b;
}

TEST(Fpfh, PlaneAndSphereDiffer) {
  const PointCloud plane = test::sample_plane(40, 0.01);
  // Radius 0.1, spacing ~0.005: over the support radius 0.05 normals turn by up to ~30 degrees.
  const PointCloud sphere = test::sample_sphere(5000, 0.1);
  const auto dp = compute_fpfh(plane.points, plane.normals, {820}, 0.05, 1);
  const auto ds = compute_fpfh(sphere.points, sphere.normals, {1000, 3500}, 0.05, 1);
  ASSERT_TRUE(fpfh_valid(dp[0]) && fpfh_valid(ds[0]) && fpfh_valid(ds[1]));
  // A sphere is the same everywhere: two of its points agree far better than with the plane.
  const double sphere_vs_plane = fpfh_distance(ds[0], dp[0]);
  const double sphere_vs_sphere = fpfh_distance(ds[0], ds[1]);
  EXPECT_GT(sphere_vs_plane, 50.0);
  EXPECT_LT(sphere_vs_sphere, 0.2 * sphere_vs_plane);
}

TEST(Fpfh, InvariantUnderRigidMotion) {
  const PointCloud a = test::sample_height_field(-1, 1, -1, 1, 0.02);
  const PointCloud b = test::transformed(a, test::make_transform(120, {1, 2, -0.5}, {3, -1, 2}));
  std::vector<int> queries;
  for (int i = 0; i < static_cast<int>(a.size()); i += 97) queries.push_back(i);
  const auto da = compute_fpfh(a.points, a.normals, queries, 0.12, 2);
  const auto db = compute_fpfh(b.points, b.normals, queries, 0.12, 2);
  double worst = 0;
  int valid = 0;
  for (size_t q = 0; q < queries.size(); ++q) {
    ASSERT_EQ(fpfh_valid(da[q]), fpfh_valid(db[q]));
    if (!fpfh_valid(da[q])) continue;
    ++valid;
    double norm = 0;
    for (float v : da[q]) norm += static_cast<double>(v) * v;
    worst = std::max(worst, fpfh_distance(da[q], db[q]) / std::sqrt(norm));
  }
  EXPECT_GT(valid, 40);
  // Float rounding can move a neighbour across a bin edge or the radius; nothing more.
  EXPECT_LT(worst, 0.03);
}

TEST(Fpfh, SameForAnyThreadCountAndInvalidWhenIsolated) {
  PointCloud c = test::sample_height_field(-0.5, 0.5, -0.5, 0.5, 0.02);
  c.points.emplace_back(10.f, 10.f, 10.f);
  c.normals.emplace_back(0.f, 0.f, 1.f);
  std::vector<int> all(c.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  const auto one = compute_fpfh(c.points, c.normals, all, 0.1, 1);
  const auto two = compute_fpfh(c.points, c.normals, all, 0.1, 2);
  EXPECT_EQ(one, two);
  EXPECT_FALSE(fpfh_valid(one.back()));
  EXPECT_TRUE(fpfh_valid(one[all.size() / 2]));
}

}  // namespace
}  // namespace s2m::align
