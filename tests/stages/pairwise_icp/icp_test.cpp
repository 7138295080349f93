// Tests of icp::align on an analytic surface with a known motion: every metric x rejection x kernel
// recovers it, outliers, termination criteria, the pyramid, the information matrix, thread
// independence, and the options schema.
#include "stages/pairwise_icp/icp.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>
#include <tuple>

#include "config/schema.h"
#include "pipeline/core/errors.h"
#include "tests/stages/pairwise_icp/surface.h"

namespace s2m::icp {
namespace {

using test::angle_error_deg;
using test::make_motion;
using test::sample_surface;
using test::SampleSpec;
using test::translation_error;

constexpr double kCell = 2.0 / 80;  // nominal target spacing of the default problem

// A target patch [-1, 1]^2 and a source patch [-0.75, 0.75]^2 of the same surface, sampled
// independently with noise 0.1 x spacing; the source is stored in its own frame, so `truth`
// (source -> target) maps it back onto the target.
struct Problem {
  PointCloud source, target;
  std::unique_ptr<KdTree> tree;
  Eigen::Isometry3d truth;
  double resolution = 0;
};

Problem make_problem(const Eigen::Isometry3d& truth, double outlier_fraction = 0.0, double scale = 1.0) {
  Problem pr;
  pr.truth = truth;
  SampleSpec t;
  t.grid = 80;
  t.noise = 0.1 * kCell;
  t.seed = 11;
  SampleSpec s;
  s.half_extent = 0.75;
  s.grid = 60;
  s.noise = 0.1 * kCell;
  s.outlier_fraction = outlier_fraction;
  s.seed = 23;
  Eigen::Isometry3d scaling = Eigen::Isometry3d::Identity();
  scaling.linear() *= scale;
  pr.truth.translation() *= scale;
  pr.target = sample_surface(t, scaling);
  pr.source = sample_surface(s, pr.truth.inverse() * scaling);
  // Normals must stay unit under the scaling.
  for (auto& n : pr.target.normals) n.normalize();
  for (auto& n : pr.source.normals) n.normalize();
  pr.tree = std::make_unique<KdTree>(pr.target.points);
  pr.resolution = median_spacing(pr.target.points);
  return pr;
}

// 5 degrees about a skew axis and 0.1 x the patch size (2) of translation.
Eigen::Isometry3d default_truth() {
  return make_motion(5.0, {0.3, -0.6, 1.0}, Eigen::Vector3d(0.12, -0.1, 0.13).normalized() * 0.2);
}

const Problem& clean_problem() {
  static const Problem p = make_problem(default_truth());
  return p;
}

IcpOptions base_options() {
  IcpOptions o;
  o.max_iterations = 80;
  o.max_correspondence_distance = Length::Auto(20);
  o.correspondence_distance_decay = 0.85;
  o.min_correspondence_distance = Length::Auto(3);
  // The source patch lies inside the target here, so no source point reaches the target's border:
  // these tests are about the metrics, rejections and kernels alone (Boundary.* tests the rest).
  o.reject_boundaries = false;
  return o;
}

std::string describe(const IcpResult& r, const Problem& p) {
  return r.brief() + ", angle error " + std::to_string(angle_error_deg(r.transform, p.truth)) +
         " deg, translation error " + std::to_string(translation_error(r.transform, p.truth) / p.resolution) +
         " x resolution";
}

// ---- every metric x rejection x kernel ----------------------------------------------------------

enum class MetricCase { kPointToPointSvd, kPointToPointHorn, kPointToPlane, kSymmetric, kGicp };
enum class Rejection { kDistanceOnly, kKSigma, kTrim, kNormalAngle, kRansac };

using Combo = std::tuple<MetricCase, Rejection, RobustKernel>;

void apply(MetricCase m, Rejection r, RobustKernel k, IcpOptions* o) {
  switch (m) {
    case MetricCase::kPointToPointSvd:
      o->metric = Metric::kPointToPoint;
      o->point_to_point_solver = PointToPointSolver::kSvd;
      break;
    case MetricCase::kPointToPointHorn:
      o->metric = Metric::kPointToPoint;
      o->point_to_point_solver = PointToPointSolver::kHorn;
      break;
    case MetricCase::kPointToPlane:
      o->metric = Metric::kPointToPlane;
      break;
    case MetricCase::kSymmetric:
      o->metric = Metric::kSymmetric;
      break;
    case MetricCase::kGicp:
      o->metric = Metric::kGeneralized;
      break;
  }
  switch (r) {
    case Rejection::kDistanceOnly:
      break;
    case Rejection::kKSigma:
      o->outlier_k_sigma = 2.5;
      break;
    case Rejection::kTrim:
      o->trim_fraction = 0.8;
      break;
    case Rejection::kNormalAngle:
      o->max_normal_angle_deg = 30;
      break;
    case Rejection::kRansac:
      o->ransac_rejection = true;
      o->ransac_threshold = Length::Auto(3);
      break;
  }
  o->kernel = k;
}

class IcpCombo : public ::testing::TestWithParam<Combo> {};

TEST_P(IcpCombo, RecoversAKnownMotion) {
  const auto [m, r, k] = GetParam();
  const Problem& p = clean_problem();
  IcpOptions o = base_options();
  apply(m, r, k, &o);
  if (o.metric == Metric::kPointToPoint) o.accelerate = true;  // plain point-to-point converges slowly
  const ResolvedIcpOptions s = resolve(o, p.resolution);
  const IcpResult res = align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), s);
  EXPECT_TRUE(res.converged) << describe(res, p);
  EXPECT_LT(angle_error_deg(res.transform, p.truth), 0.05) << describe(res, p);
  EXPECT_LT(translation_error(res.transform, p.truth), 0.1 * p.resolution) << describe(res, p);
  EXPECT_GT(res.fitness, 0.99) << describe(res, p);
  EXPECT_LT(res.inlier_rmse, 1.0 * p.resolution) << describe(res, p);
}

std::string combo_name(const ::testing::TestParamInfo<Combo>& info) {
  static const char* metrics[] = {"p2p_svd", "p2p_horn", "p2plane", "symmetric", "gicp"};
  static const char* rejections[] = {"distance", "ksigma", "trim", "normal", "ransac"};
  static const char* kernels[] = {"none", "huber", "cauchy", "tukey"};
  return std::string(metrics[static_cast<int>(std::get<0>(info.param))]) + "_" +
         rejections[static_cast<int>(std::get<1>(info.param))] + "_" +
         kernels[static_cast<int>(std::get<2>(info.param))];
}

INSTANTIATE_TEST_SUITE_P(
    All, IcpCombo,
    ::testing::Combine(::testing::Values(MetricCase::kPointToPointSvd, MetricCase::kPointToPointHorn,
                                         MetricCase::kPointToPlane, MetricCase::kSymmetric,
                                         MetricCase::kGicp),
                       ::testing::Values(Rejection::kDistanceOnly, Rejection::kKSigma, Rejection::kTrim,
                                         Rejection::kNormalAngle, Rejection::kRansac),
                       ::testing::Values(RobustKernel::kNone, RobustKernel::kHuber, RobustKernel::kCauchy,
                                         RobustKernel::kTukey)),
    combo_name);

// ---- properties of the loop ---------------------------------------------------------------------

TEST(Icp, PointToPointErrorNeverIncreasesWithoutRejection) {
  // Every source point keeps a partner (no distance limit, no rejection, no kernel, no
  // extrapolation): each step then lowers the sum of squared distances (Besl & McKay's theorem).
  const Problem& p = clean_problem();
  IcpOptions o;
  o.metric = Metric::kPointToPoint;
  o.max_correspondence_distance = Length::Absolute(0);
  o.reject_boundaries = false;  // rejections too
  o.max_normal_angle_deg = 0;
  o.max_iterations = 40;
  o.transformation_epsilon = Length::Absolute(0);
  o.rotation_epsilon_deg = 0;
  o.euclidean_fitness_epsilon = 0;
  const IcpResult r =
      align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution));
  ASSERT_EQ(r.trace.size(), 40u);
  for (size_t i = 1; i < r.trace.size(); ++i) {
    EXPECT_EQ(r.trace[i].inliers, p.source.size());
    // Rounding of float coordinates only.
    EXPECT_LE(r.trace[i].mse, r.trace[i - 1].mse * (1 + 1e-6)) << "iteration " << i;
  }
  EXPECT_LT(r.trace.back().mse, 0.1 * r.trace.front().mse);
}

Problem& outlier_problem() {
  static Problem p = make_problem(default_truth(), 0.3);
  return p;
}

// 30 % of the source lies 5..22 resolutions off the surface, all inside the (fixed) distance limit.
IcpOptions outlier_options(Metric metric) {
  IcpOptions o;
  o.metric = metric;
  o.max_iterations = 60;
  o.max_correspondence_distance = Length::Auto(25);
  o.accelerate = metric == Metric::kPointToPoint;
  o.reject_boundaries = false;  // as in base_options(): the source lies inside the target
  return o;
}

TEST(Icp, OutliersPullPlainIcpAway) {
  // The control: without rejection the outliers bias the result beyond the tolerances below.
  const Problem& p = outlier_problem();
  for (Metric m : {Metric::kPointToPoint, Metric::kPointToPlane}) {
    const IcpResult r = align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(),
                              resolve(outlier_options(m), p.resolution));
    EXPECT_TRUE(angle_error_deg(r.transform, p.truth) > 0.1 ||
                translation_error(r.transform, p.truth) > 0.2 * p.resolution)
        << describe(r, p);
  }
}

// Point-to-point has only 70 % of the source left and pairs with the nearest sample, not the
// surface: it ends within 0.1 degrees here; the normal-based metrics keep the 0.05 of the clean case.
double angle_tolerance(Metric m) { return m == Metric::kPointToPoint ? 0.15 : 0.05; }

TEST(Icp, TrimmingSurvivesThirtyPercentOutliers) {
  const Problem& p = outlier_problem();
  for (Metric m : {Metric::kPointToPoint, Metric::kPointToPlane, Metric::kSymmetric, Metric::kGeneralized}) {
    IcpOptions o = outlier_options(m);
    o.trim_fraction = 0.6;
    const IcpResult r =
        align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution));
    EXPECT_LT(angle_error_deg(r.transform, p.truth), angle_tolerance(m))
        << static_cast<int>(m) << " " << describe(r, p);
    EXPECT_LT(translation_error(r.transform, p.truth), 0.1 * p.resolution)
        << static_cast<int>(m) << " " << describe(r, p);
  }
}

TEST(Icp, RansacRejectionSurvivesThirtyPercentOutliers) {
  const Problem& p = outlier_problem();
  for (Metric m : {Metric::kPointToPoint, Metric::kPointToPlane, Metric::kSymmetric, Metric::kGeneralized}) {
    IcpOptions o = outlier_options(m);
    o.ransac_rejection = true;
    o.ransac_threshold = Length::Auto(3);
    o.max_iterations = 100;  // a new consensus set each iteration: convergence takes longer
    const IcpResult r =
        align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution));
    EXPECT_LT(angle_error_deg(r.transform, p.truth), angle_tolerance(m))
        << static_cast<int>(m) << " " << describe(r, p);
    EXPECT_LT(translation_error(r.transform, p.truth), 0.1 * p.resolution)
        << static_cast<int>(m) << " " << describe(r, p);
    EXPECT_LT(static_cast<double>(r.trace.back().inliers), 0.8 * static_cast<double>(p.source.size()));
  }
}

// ---- termination ---------------------------------------------------------------------------------

IcpOptions no_stop_options() {
  IcpOptions o = base_options();
  o.transformation_epsilon = Length::Absolute(0);
  o.rotation_epsilon_deg = 0;
  o.euclidean_fitness_epsilon = 0;
  return o;
}

TEST(IcpTermination, MaxIterations) {
  const Problem& p = clean_problem();
  IcpOptions o = no_stop_options();
  o.max_iterations = 7;
  const IcpResult r =
      align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution));
  EXPECT_EQ(r.termination, TerminationReason::kMaxIterations);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.iterations, 7);
  EXPECT_EQ(r.trace.size(), 7u);
}

TEST(IcpTermination, TransformationEpsilon) {
  const Problem& p = clean_problem();
  IcpOptions o = no_stop_options();
  o.transformation_epsilon = Length::Auto(1e-3);
  o.rotation_epsilon_deg = 1e-3;
  const IcpResult r =
      align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution));
  EXPECT_EQ(r.termination, TerminationReason::kTransformationEpsilon);
  EXPECT_TRUE(r.converged);
  ASSERT_GE(r.trace.size(), 2u);
  EXPECT_LT(r.iterations, o.max_iterations);
  const auto& last = r.trace.back();
  EXPECT_LE(last.update_rotation_deg, 1e-3);
  EXPECT_LE(last.update_translation, 1e-3 * p.resolution);
  for (size_t i = 0; i + 1 < r.trace.size(); ++i)
    EXPECT_TRUE(r.trace[i].update_rotation_deg > 1e-3 || r.trace[i].update_translation > 1e-3 * p.resolution);
}

TEST(IcpTermination, EuclideanFitnessEpsilon) {
  const Problem& p = clean_problem();
  IcpOptions o = no_stop_options();
  o.euclidean_fitness_epsilon = 1e-3;
  const IcpResult r =
      align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution));
  EXPECT_EQ(r.termination, TerminationReason::kFitnessEpsilon);
  EXPECT_TRUE(r.converged);
  ASSERT_GE(r.trace.size(), 2u);
  auto change = [&](size_t i) { return std::fabs(r.trace[i - 1].mse - r.trace[i].mse) / r.trace[i - 1].mse; };
  EXPECT_LE(change(r.trace.size() - 1), 1e-3);
  for (size_t i = 1; i + 1 < r.trace.size(); ++i) EXPECT_GT(change(i), 1e-3) << i;
}

TEST(IcpTermination, TooFewCorrespondences) {
  const Problem& p = clean_problem();
  IcpOptions o = base_options();
  o.max_correspondence_distance = Length::Auto(0.02);  // the 5 degree offset leaves nearly no pair this close
  o.min_correspondence_distance = Length::Auto(0.02);
  o.min_correspondences = 100;
  const IcpResult r =
      align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution));
  EXPECT_EQ(r.termination, TerminationReason::kTooFewCorrespondences);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_TRUE(r.transform.isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_LT(r.fitness, 0.05);
}

TEST(IcpTermination, RelativeTolerancesDoNotDependOnUnits) {
  // The same scene in metres and in millimetres with `auto` lengths: same iterations, same stop,
  // same relative accuracy (absolute tolerances would stop the metre run early, FIELD-NOTES).
  const Problem small = make_problem(default_truth(), 0.0, 1e-3);
  const Problem large = make_problem(default_truth(), 0.0, 1e3);
  const IcpOptions o = base_options();
  const IcpResult a = align(small.source, small.target, *small.tree, Eigen::Isometry3d::Identity(),
                            resolve(o, small.resolution));
  const IcpResult b = align(large.source, large.target, *large.tree, Eigen::Isometry3d::Identity(),
                            resolve(o, large.resolution));
  EXPECT_TRUE(a.converged);
  EXPECT_TRUE(b.converged);
  EXPECT_EQ(a.termination, b.termination);
  EXPECT_NEAR(a.iterations, b.iterations, 1);
  EXPECT_LT(angle_error_deg(a.transform, small.truth), 0.05);
  EXPECT_LT(angle_error_deg(b.transform, large.truth), 0.05);
  EXPECT_LT(translation_error(a.transform, small.truth), 0.1 * small.resolution);
  EXPECT_LT(translation_error(b.transform, large.truth), 0.1 * large.resolution);
}

// ---- the pyramid and acceleration ---------------------------------------------------------------

TEST(Icp, PyramidConvergesFromALargerInitialError) {
  // 30 degrees about an axis in the surface's plane: point-to-point with a 5 x resolution gate
  // crawls (still 1.6 degrees off after 40 iterations); the pyramid's cheap coarse levels (gates
  // 20 and 10, 1/16 and 1/4 of the points) bring it close, and the full level then converges.
  static const Problem p =
      make_problem(make_motion(30.0, {1.0, 0.4, 0.1}, Eigen::Vector3d(0.05, -0.05, 0.1)));
  IcpOptions o;
  o.metric = Metric::kPointToPoint;
  o.accelerate = true;
  o.max_correspondence_distance = Length::Auto(5);
  o.max_iterations = 40;  // per level
  const IcpResult single =
      align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution));
  o.levels = 3;  // voxels 4, 2, 1 x resolution; correspondence distances 20, 10, 5 x resolution
  const ResolvedIcpOptions s = resolve(o, p.resolution);
  ASSERT_EQ(s.level_voxel_sizes.size(), 3u);
  const IcpResult pyramid = align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), s);
  EXPECT_GT(angle_error_deg(single.transform, p.truth), 1.0) << describe(single, p);
  EXPECT_TRUE(pyramid.converged) << describe(pyramid, p);
  EXPECT_LT(angle_error_deg(pyramid.transform, p.truth), 0.05) << describe(pyramid, p);
  EXPECT_LT(translation_error(pyramid.transform, p.truth), 0.1 * p.resolution) << describe(pyramid, p);
  // Every level ran, coarse to fine, with its own correspondence distance.
  EXPECT_EQ(pyramid.trace.front().level, 0);
  EXPECT_EQ(pyramid.trace.back().level, 2);
  EXPECT_NEAR(pyramid.trace.front().max_distance, 20 * p.resolution, 1e-9);
  EXPECT_NEAR(pyramid.trace.back().max_distance, 5 * p.resolution, 1e-9);
  size_t finest_iterations = 0;
  for (const auto& it : pyramid.trace) finest_iterations += it.level == 2 ? 1 : 0;
  EXPECT_LT(finest_iterations, 40u);
  EXPECT_LT(pyramid.trace.front().correspondences, p.source.size() / 4);  // the coarsest level is sparse
}

TEST(Icp, BeslMcKayAccelerationSavesIterations) {
  const Problem& p = clean_problem();
  IcpOptions o = base_options();
  o.metric = Metric::kPointToPoint;
  o.max_iterations = 200;
  const IcpResult plain =
      align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution));
  o.accelerate = true;
  const IcpResult fast =
      align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution));
  EXPECT_TRUE(plain.converged);
  EXPECT_TRUE(fast.converged);
  EXPECT_LT(fast.iterations, plain.iterations) << plain.iterations << " vs " << fast.iterations;
  size_t jumps = 0;
  for (const auto& it : fast.trace) jumps += it.accelerated ? 1 : 0;
  EXPECT_GT(jumps, 0u);
  for (const auto& it : plain.trace) EXPECT_FALSE(it.accelerated);
  EXPECT_LT(angle_error_deg(fast.transform, p.truth), 0.05) << describe(fast, p);
}

// ---- information matrix ---------------------------------------------------------------------------

TEST(InformationMatrix, MatchesAHandComputedExample) {
  // Target points q = (1,0,0), (0,2,0), (0,0,3), matched by the identical source points; the
  // fourth source point is beyond the distance limit. Per point G^T G = [[|q|^2 I - q q^T, [q]x],
  // [-[q]x, I]], so the sum is [[diag(13, 10, 5), [s]x], [-[s]x, 3 I]] with s = (1, 2, 3).
  const std::vector<Eigen::Vector3f> target{{1, 0, 0}, {0, 2, 0}, {0, 0, 3}};
  const std::vector<Eigen::Vector3f> source{{1, 0, 0}, {0, 2, 0}, {0, 0, 3}, {10, 10, 10}};
  const KdTree tree(target);
  Matrix6d expected;
  expected << 13, 0, 0, 0, -3, 2,  //
      0, 10, 0, 3, 0, -1,          //
      0, 0, 5, -2, 1, 0,           //
      0, 3, -2, 3, 0, 0,           //
      -3, 0, 1, 0, 3, 0,           //
      2, -1, 0, 0, 0, 3;
  const Matrix6d info = information_matrix(source, target, tree, Eigen::Isometry3d::Identity(), 1.0);
  EXPECT_LT((info - expected).cwiseAbs().maxCoeff(), 1e-12) << info;
  // Moving the source by 0.1 keeps every pair within 1.0: G uses the target points, unchanged.
  Eigen::Isometry3d shift = Eigen::Isometry3d::Identity();
  shift.translation() = Eigen::Vector3d(0.1, 0, 0);
  EXPECT_LT((information_matrix(source, target, tree, shift, 1.0) - expected).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(InformationMatrix, ResultCarriesItAtTheFinalPose) {
  const Problem& p = clean_problem();
  const IcpResult r = align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(),
                            resolve(base_options(), p.resolution));
  const Matrix6d expected =
      information_matrix(p.source.points, p.target.points, *p.tree, r.transform, r.max_distance);
  EXPECT_LT((r.information - expected).cwiseAbs().maxCoeff(), 1e-9 * expected.cwiseAbs().maxCoeff());
  EXPECT_NEAR(r.information(5, 5), static_cast<double>(r.correspondences), 1e-9);
  EXPECT_EQ(r.max_distance, r.trace.back().max_distance);  // the distance of the last iteration
}

// ---- scan boundaries -------------------------------------------------------------------------------

TEST(Boundary, FlagsTheOuterRingOfAPatchAndNoInteriorPoint) {
  const Problem& p = clean_problem();  // target: an 80 x 80 jittered grid, row-major
  const std::vector<uint8_t> flags = boundary_points(p.target, *p.tree, 4 * p.resolution, 90, 2);
  ASSERT_EQ(flags.size(), p.target.size());
  // The steep parts of the surface thin out a point's neighbourhood, so a few samples go either
  // way; the test asks for the outer ring and the interior to be told apart almost everywhere.
  constexpr int kGrid = 80;
  int edge = 0, edge_flagged = 0, interior = 0, interior_flagged = 0;
  for (int r = 0; r < kGrid; ++r)
    for (int c = 0; c < kGrid; ++c) {
      const int ring = std::min({r, c, kGrid - 1 - r, kGrid - 1 - c});  // 0 = the outermost samples
      const uint8_t f = flags[static_cast<size_t>(r * kGrid + c)];
      if (ring == 0) {
        ++edge;
        edge_flagged += f;
      } else if (ring >= 2) {
        ++interior;
        interior_flagged += f;
      }
    }
  EXPECT_GE(edge_flagged, 0.98 * edge) << edge_flagged << " of " << edge << " edge samples flagged";
  EXPECT_LE(interior_flagged, 0.002 * interior)
      << interior_flagged << " of " << interior << " interior samples flagged";
  // Without normals there is no tangent plane: nothing is flagged.
  PointCloud bare;
  bare.points = p.target.points;
  const std::vector<uint8_t> none = boundary_points(bare, *p.tree, 4 * p.resolution, 90);
  EXPECT_EQ(std::count(none.begin(), none.end(), 1), 0);
}

// A source patch hanging over one side of the target: its samples beyond the target's border pair
// with the border, off the surface's continuation. With reject_boundaries exactly the pairs whose
// target point is flagged drop out (counted by hand at the start pose), and the fit still holds.
TEST(Boundary, RejectionDropsThePairsWithATargetBoundaryPoint) {
  SampleSpec t;
  t.grid = 80;
  t.seed = 11;
  SampleSpec s;
  s.half_extent = 1.5;
  s.grid = 90;
  s.seed = 23;
  const Eigen::Isometry3d truth = default_truth();
  const PointCloud target = sample_surface(t);
  // The part of the big patch with x > 0 (surface coordinates): x in (0, 1.5] against the target's [-1, 1].
  const PointCloud big = sample_surface(s);
  PointCloud source;
  for (size_t i = 0; i < big.size(); ++i) {
    if (big.points[i].x() <= 0) continue;
    source.points.push_back((truth.inverse() * big.points[i].cast<double>()).cast<float>());
    source.normals.push_back((truth.inverse().linear() * big.normals[i].cast<double>()).cast<float>());
  }
  const KdTree tree(target.points);
  const double resolution = median_spacing(target.points);
  IcpOptions o;  // defaults: symmetric metric, auto*3 pairing bound, reject_boundaries on
  const ResolvedIcpOptions settings = resolve(o, resolution);
  const std::vector<uint8_t> flags =
      boundary_points(target, tree, settings.boundary_radius, settings.options.boundary_angle_deg);
  // By hand, at the start pose: pairs within the bound, and those whose target point is flagged.
  size_t within = 0, on_boundary = 0;
  for (const auto& q : source.points) {
    float d2 = 0;
    const int j = tree.nearest(truth.cast<float>() * q, &d2);  // float, as align() moves the points
    if (!(d2 <=
          static_cast<float>(settings.max_correspondence_distance * settings.max_correspondence_distance)))
      continue;
    ++within;
    on_boundary += flags[j];
  }
  ASSERT_GT(on_boundary, 50u);
  const IcpResult on = align(source, target, tree, truth, settings);
  o.reject_boundaries = false;
  const IcpResult off = align(source, target, tree, truth, resolve(o, resolution));
  EXPECT_EQ(off.trace.front().correspondences, within);
  EXPECT_EQ(on.trace.front().correspondences, within - on_boundary);
  EXPECT_LT(angle_error_deg(on.transform, truth), 0.01);
  EXPECT_LT(translation_error(on.transform, truth), 0.05 * resolution);
  // The same with the flags computed once and given.
  const IcpResult given = align(source, target, tree, truth, settings, flags);
  EXPECT_TRUE(given.transform.matrix() == on.transform.matrix());
  EXPECT_THROW(align(source, target, tree, truth, settings, std::vector<uint8_t>(3, 0)), StageError);
}

// ---- determinism -----------------------------------------------------------------------------------

void expect_identical(const IcpResult& a, const IcpResult& b) {
  EXPECT_EQ(0, std::memcmp(a.transform.matrix().data(), b.transform.matrix().data(), sizeof(double) * 16));
  EXPECT_EQ(0, std::memcmp(a.information.data(), b.information.data(), sizeof(double) * 36));
  EXPECT_EQ(a.fitness, b.fitness);
  EXPECT_EQ(a.inlier_rmse, b.inlier_rmse);
  ASSERT_EQ(a.trace.size(), b.trace.size());
  for (size_t i = 0; i < a.trace.size(); ++i) {
    EXPECT_EQ(a.trace[i].mse, b.trace[i].mse);
    EXPECT_EQ(a.trace[i].inliers, b.trace[i].inliers);
  }
}

TEST(Icp, OneAndTwoThreadsGiveIdenticalResults) {
  const Problem& p = outlier_problem();
  std::vector<IcpOptions> variants;
  IcpOptions a = outlier_options(Metric::kPointToPlane);
  a.trim_fraction = 0.7;
  a.kernel = RobustKernel::kTukey;
  a.ransac_rejection = true;
  a.levels = 2;
  variants.push_back(a);
  IcpOptions b = outlier_options(Metric::kSymmetric);
  b.outlier_k_sigma = 2.5;
  b.kernel = RobustKernel::kHuber;
  b.max_normal_angle_deg = 45;
  variants.push_back(b);
  IcpOptions c = outlier_options(Metric::kPointToPoint);
  c.trim_fraction = 0.6;
  c.point_to_point_solver = PointToPointSolver::kHorn;
  variants.push_back(c);
  for (const IcpOptions& o : variants) {
    const IcpResult one =
        align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution, 1));
    const IcpResult two =
        align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution, 2));
    expect_identical(one, two);
  }
}

// ---- inputs and options --------------------------------------------------------------------------

TEST(Icp, RejectsMissingNormalsAndBadInputs) {
  const Problem& p = clean_problem();
  PointCloud bare_target = p.target;
  bare_target.normals.clear();
  const KdTree bare_tree(bare_target.points);
  const ResolvedIcpOptions plane = resolve(base_options(), p.resolution);
  EXPECT_THROW(align(p.source, bare_target, bare_tree, Eigen::Isometry3d::Identity(), plane), StageError);
  IcpOptions o = base_options();
  o.metric = Metric::kPointToPoint;
  o.max_normal_angle_deg = 0;  // the normal check needs normals too
  o.max_iterations = 3;
  EXPECT_NO_THROW(
      align(p.source, bare_target, bare_tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution)));
  PointCloud bare_source = p.source;
  bare_source.normals.clear();
  o.metric = Metric::kSymmetric;
  EXPECT_THROW(align(bare_source, p.target, *p.tree, Eigen::Isometry3d::Identity(), resolve(o, p.resolution)),
               StageError);
  EXPECT_THROW(align(PointCloud{}, p.target, *p.tree, Eigen::Isometry3d::Identity(), plane), StageError);
  const KdTree wrong_tree(p.source.points);  // indexes another cloud
  EXPECT_THROW(align(p.source, p.target, wrong_tree, Eigen::Isometry3d::Identity(), plane), StageError);
}

TEST(Icp, HonoursCancellation) {
  const Problem& p = clean_problem();
  CancelToken cancel;
  cancel.request();
  EXPECT_THROW(align(p.source, p.target, *p.tree, Eigen::Isometry3d::Identity(),
                     resolve(base_options(), p.resolution), &cancel),
               Cancelled);
}

TEST(IcpOptions, ResolveTurnsAutoLengthsIntoScanUnits) {
  IcpOptions o;
  const ResolvedIcpOptions s = resolve(o, 0.5);
  EXPECT_DOUBLE_EQ(s.max_correspondence_distance, 1.5);  // auto*3
  EXPECT_DOUBLE_EQ(s.min_correspondence_distance, 1.0);  // auto*2
  EXPECT_DOUBLE_EQ(s.ransac_threshold, 1.5);
  EXPECT_DOUBLE_EQ(s.kernel_scale, 0.5);
  EXPECT_DOUBLE_EQ(s.transformation_epsilon, 5e-5);
  EXPECT_EQ(s.level_voxel_sizes, std::vector<double>{0.0});
  o.levels = 3;
  o.max_correspondence_distance = Length::Absolute(0);  // no limit
  o.transformation_epsilon = Length::Absolute(1e-6);
  const ResolvedIcpOptions t = resolve(o, 0.5, 4);
  EXPECT_EQ(t.level_voxel_sizes, (std::vector<double>{2.0, 1.0, 0.5}));
  EXPECT_TRUE(std::isinf(t.max_correspondence_distance));
  EXPECT_DOUBLE_EQ(t.transformation_epsilon, 1e-6);
  EXPECT_EQ(t.threads, 4);
}

TEST(IcpOptions, ResolveNamesTheBadField) {
  try {
    resolve(IcpOptions{}, 0.0);
    FAIL() << "auto lengths need a resolution";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find("max_correspondence_distance"), std::string::npos) << e.what();
  }
  IcpOptions o;
  o.trim_fraction = 0;
  try {
    resolve(o, 1.0);
    FAIL() << "trim_fraction 0 keeps nothing";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find("trim_fraction"), std::string::npos) << e.what();
  }
  o = IcpOptions{};
  o.levels = 2;
  o.level_ratio = 1.0;
  EXPECT_THROW(resolve(o, 1.0), StageError);
}

TEST(IcpOptions, SchemaDecodesYaml) {
  const YAML::Node node = YAML::Load(
      "metric: symmetric\nkernel: tukey\nmax_correspondence_distance: auto*4\ntrim_fraction: 0.9\n"
      "levels: 3\nransac_threshold: 0.002\n");
  IssueList issues("project.yaml");
  const IcpOptions o = icp_schema().decode(node, "stages.pairwise_icp", &issues);
  EXPECT_TRUE(issues.empty());
  EXPECT_EQ(o.metric, Metric::kSymmetric);
  EXPECT_EQ(o.kernel, RobustKernel::kTukey);
  EXPECT_EQ(o.max_correspondence_distance, Length::Auto(4));
  EXPECT_EQ(o.ransac_threshold, Length::Absolute(0.002));
  EXPECT_DOUBLE_EQ(o.trim_fraction, 0.9);
  EXPECT_EQ(o.levels, 3);
  EXPECT_EQ(icp_schema().section(), "pairwise_icp");

  IssueList bad("project.yaml");
  icp_schema().decode(YAML::Load("max_corespondence_distance: 3\nkernel: welsch\ntrim_fraction: 0\n"),
                      "stages.pairwise_icp", &bad);
  ASSERT_EQ(bad.issues().size(), 3u);
  EXPECT_NE(bad.issues()[0].message.find("did you mean 'max_correspondence_distance'"), std::string::npos)
      << bad.issues()[0].message;
  EXPECT_NE(bad.issues()[1].message.find("huber"), std::string::npos) << bad.issues()[1].message;
  EXPECT_EQ(bad.issues()[2].line, 3);
}

}  // namespace
}  // namespace s2m::icp
