// Tests of the compact ICP: exact convergence and the surface between grid points for each factor
// (point_to_plane, symmetric, gicp), and the fitness of a known partial overlap.
#include "stages/initial_alignment/refine.h"

#include <gtest/gtest.h>

#include "tests/stages/initial_alignment/align_test_data.h"

namespace s2m::align {
namespace {

class Refine : public ::testing::TestWithParam<icp::Metric> {};

TEST_P(Refine, ConvergesExactlyOnASubsetOfTheTarget) {
  // Every third target point, moved: the answer is exact, with zero residual.
  const PointCloud target = test::sample_height_field(-1, 1, -1, 1, 0.02);
  PointCloud subset;
  for (size_t i = 0; i < target.size(); i += 3) {
    subset.points.push_back(target.points[i]);
    subset.normals.push_back(target.normals[i]);
  }
  const Eigen::Isometry3d truth = test::make_transform(25, {1, 1, 0.2}, {0.3, -0.2, 0.1});
  const PointCloud source = test::transformed(subset, truth.inverse());
  const KdTree tree(target.points);
  const Eigen::Isometry3d start = test::make_transform(4, {0, 1, 1}, {0.03, 0.02, -0.02}) * truth;
  RefineOptions o;
  o.metric = GetParam();
  o.iterations = 40;
  o.max_correspondence_distance = 0.03;
  o.initial_distance = 0.2;
  o.convergence_distance = 1e-7;
  const RefineResult r =
      refine_icp(source.points, source.normals, target.points, target.normals, tree, start, o);
  EXPECT_LT(test::rotation_error_deg(r.transform, truth), 1e-3);
  EXPECT_LT((r.transform.translation() - truth.translation()).norm(), 1e-4);
  EXPECT_GT(r.fitness, 0.999);
  EXPECT_LT(r.rmse, 1e-4);
  EXPECT_LT(r.iterations, 40);  // stopped on convergence
}

// The plane factors only: gicp's in-plane term (weight 1e-3 of the normal's) pulls a lattice offset
// by half a cell toward the target's points along the height field's weakly held slides, 0.18
// degrees / 4.4 mm here; an offset the same for every point is what it cannot average out.
class RefinePlane : public Refine {};

TEST_P(RefinePlane, FindsTheSurfaceBetweenGridPoints) {
  // Source grid offset by (0.01, 0.01) from the target's 0.02 grid: at the answer every source
  // point lies on the surface, sqrt(2) * 0.01 from its nearest target point.
  const PointCloud target = test::sample_height_field(-1, 1, -1, 1, 0.02);
  const PointCloud grid = test::sample_height_field(-0.69, 0.71, -0.69, 0.71, 0.04);
  const Eigen::Isometry3d truth = test::make_transform(25, {1, 1, 0.2}, {0.3, -0.2, 0.1});
  const PointCloud source = test::transformed(grid, truth.inverse());
  const KdTree tree(target.points);
  RefineOptions o;
  o.metric = GetParam();
  o.iterations = 40;
  o.max_correspondence_distance = 0.03;
  o.initial_distance = 0.2;
  const RefineResult r = refine_icp(source.points, source.normals, target.points, target.normals, tree,
                                    test::make_transform(4, {0, 1, 1}, {0.03, 0.02, -0.02}) * truth, o);
  EXPECT_LT(test::rotation_error_deg(r.transform, truth), 0.1);
  EXPECT_LT((r.transform.translation() - truth.translation()).norm(), 0.002);
  EXPECT_NEAR(r.rmse, std::sqrt(2.0) * 0.01, 0.001);
  EXPECT_LT(r.plane_rmse, 0.001);  // the tangent planes' sag over 0.014 is below 1e-3
}

std::string metric_name(const ::testing::TestParamInfo<icp::Metric>& info) {
  return info.param == icp::Metric::kPointToPlane ? "point_to_plane"
         : info.param == icp::Metric::kSymmetric  ? "symmetric"
                                                  : "gicp";
}

INSTANTIATE_TEST_SUITE_P(Factors, Refine,
                         ::testing::Values(icp::Metric::kPointToPlane, icp::Metric::kSymmetric,
                                           icp::Metric::kGeneralized),
                         metric_name);
INSTANTIATE_TEST_SUITE_P(Factors, RefinePlane,
                         ::testing::Values(icp::Metric::kPointToPlane, icp::Metric::kSymmetric), metric_name);

TEST(EvaluateAlignment, FitnessIsTheOverlappingShare) {
  // Target plane x, y in [0, 3] on a 0.01 grid; source 200 x 50 points at x = -0.995 .. 0.995,
  // halfway between grid columns. Within 0.006: the 100 columns at x > 0 and the one at -0.005.
  const PointCloud target = test::sample_plane(301, 0.01);
  PointCloud source;
  for (int i = 0; i < 200; ++i)
    for (int j = 0; j < 50; ++j) {
      source.points.emplace_back(-0.995f + 0.01f * i, 0.5f + 0.01f * j, 0.0f);
      source.normals.emplace_back(0.f, 0.f, 1.f);
    }
  const KdTree tree(target.points);
  const RefineResult r = evaluate_alignment(source.points, source.normals, target.points, target.normals,
                                            tree, Eigen::Isometry3d::Identity(), 0.006, 30);
  EXPECT_NEAR(r.fitness, 101.0 / 200.0, 1e-9);
  EXPECT_NEAR(r.rmse, 0.005, 1e-5);
  EXPECT_NEAR(r.plane_rmse, 0.0, 1e-7);
  // Flipped normals never pair.
  for (auto& n : source.normals) n = -n;
  EXPECT_EQ(evaluate_alignment(source.points, source.normals, target.points, target.normals, tree,
                               Eigen::Isometry3d::Identity(), 0.006, 30)
                .pairs,
            0);
}

}  // namespace
}  // namespace s2m::align
