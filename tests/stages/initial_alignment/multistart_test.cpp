// Tests of the multistart search: the start rotation sets and the recovery of a large rotation on
// the asymmetric blob.
#include "stages/initial_alignment/multistart.h"

#include <gtest/gtest.h>

#include <random>

#include "tests/stages/initial_alignment/align_test_data.h"

namespace s2m::align {
namespace {

// Largest angle from a random rotation to its nearest member of `set`, over `trials` rotations.
double covering_angle_deg(const std::vector<Eigen::Quaterniond>& set, int trials) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  double worst = 0;
  for (int i = 0; i < trials; ++i) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
    double best = 180;
    for (const auto& s : set)
      best = std::min(best, 2 * std::acos(std::min(1.0, std::abs(s.dot(q)))) * 180 / test::kPi);
    worst = std::max(worst, best);
  }
  return worst;
}

TEST(StartRotations, CubeGroupIsTheTwentyFourSignedPermutations) {
  const auto q = cube_rotations();
  ASSERT_EQ(q.size(), 24u);
  for (size_t i = 0; i < q.size(); ++i) {
    const Eigen::Matrix3d r = q[i].toRotationMatrix();
    EXPECT_LT((r.array().round() - r.array()).abs().maxCoeff(), 1e-12);  // entries 0 / +-1
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
    for (size_t j = 0; j < i; ++j) EXPECT_LT(std::abs(q[i].dot(q[j])), 1 - 1e-9) << i << " " << j;
  }
  // The cube group's covering radius is 62.8 degrees.
  EXPECT_LT(covering_angle_deg(q, 3000), 62.9);
  EXPECT_GT(covering_angle_deg(q, 3000), 50.0);
}

TEST(StartRotations, SuperFibonacciCoversBetterWithMorePoints) {
  const auto q = super_fibonacci_rotations(64);
  ASSERT_EQ(q.size(), 64u);
  for (const auto& r : q) EXPECT_NEAR(r.norm(), 1.0, 1e-12);
  const double c64 = covering_angle_deg(q, 3000);
  const double c512 = covering_angle_deg(super_fibonacci_rotations(512), 3000);
  EXPECT_LT(c64, 62.8);  // 64 spiral rotations cover better than the 24 of the cube group
  // Uniform sets cover like n^(-1/3): 8x the points, about half the angle.
  EXPECT_LT(c512, 0.65 * c64);
  EXPECT_EQ(start_rotations(24).size(), 24u);
}

TEST(Multistart, RecoversALargeRotationOfTheBlob) {
  // Two samplings of the whole blob (the multistart assumption: the centroids correspond), the
  // source turned by 150 degrees about an oblique axis: 40+ degrees from every cube rotation.
  const PointCloud coarse = test::blob_samples(1e-3, 0.06);
  const PointCloud target = test::blob_samples(4e-4, 0.03);
  const Eigen::Isometry3d truth = test::make_transform(150, {1, -2, 0.5}, {0.4, 0.1, -0.3});
  const PointCloud source = test::transformed(coarse, truth.inverse());
  const KdTree tree(target.points);
  MultistartOptions o;
  o.max_correspondence_distance = 0.03;
  const MultistartResult r =
      multistart_registration(source.points, source.normals, target.points, target.normals, tree, o, 2);
  ASSERT_TRUE(r.found);
  EXPECT_LT(test::rotation_error_deg(r.transform, truth), 0.1);
  EXPECT_LT((r.transform.translation() - truth.translation()).norm(), 0.003);
  EXPECT_GT(r.fitness, 0.98);
  EXPECT_LT(r.second_fitness, 0.9 * r.fitness);
  EXPECT_EQ(r.starts, 64);
  const MultistartResult one =
      multistart_registration(source.points, source.normals, target.points, target.normals, tree, o, 1);
  EXPECT_TRUE(one.transform.matrix() == r.transform.matrix());
  EXPECT_EQ(one.best_start, r.best_start);
}

}  // namespace
}  // namespace s2m::align
