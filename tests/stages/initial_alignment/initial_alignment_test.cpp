// Tests of the pair alignment facade on simulated blob views: a large transform is recovered,
// non-overlapping pairs are rejected with a reason, results are deterministic; and the options
// schema.
#include "stages/initial_alignment/initial_alignment.h"

#include <gtest/gtest.h>

#include <chrono>
#include <random>

#include "config/schema.h"
#include "pipeline/core/errors.h"
#include "tests/stages/initial_alignment/align_test_data.h"

namespace s2m::align {
namespace {

// Resolution of the thinned views: their voxel.
double resolution() { return test::blob_views().voxel; }

// Source scan `s` turned by a large extra motion, target scan `t`, and the true source -> target.
struct Pair {
  PointCloud source;
  const PointCloud* target;
  Eigen::Isometry3d truth;
};
Pair make_pair(int s, int t) {
  const auto& v = test::blob_views();
  const Eigen::Isometry3d extra = test::make_transform(120, {0.2, 1, -0.4}, {1.5, -0.5, 0.8});
  return Pair{test::transformed(v.clouds[s], extra), &v.clouds[t],
              v.poses[t].inverse() * v.poses[s] * extra.inverse()};
}

TEST(AlignPair, FpfhRansacRecoversALargeTransformOfAPartialOverlap) {
  const Pair p = make_pair(0, 1);  // views 60 degrees apart
  const PairAlignment a = align_pair(p.source, *p.target, AlignOptions{}, resolution(), 1, 2);
  std::printf("[ info ] %zu + %zu points: %s\n", p.source.size(), p.target->size(), a.brief().c_str());
  ASSERT_TRUE(a.accepted) << a.reason;
  EXPECT_LT(test::rotation_error_deg(a.transform, p.truth), 3.0);
  EXPECT_LT((a.transform.translation() - p.truth.translation()).norm(), 3 * resolution());
  EXPECT_GT(a.overlap, 0.3);
  EXPECT_GE(a.inliers, AlignOptions{}.min_inliers);
  EXPECT_LT(a.ambiguity, AlignOptions{}.max_ambiguity);
}

TEST(AlignPair, NonOverlappingViewsAreRejected) {
  // Views 180 degrees apart on the equator see disjoint halves (incidence <= 80 degrees).
  for (const auto& [s, t] : {std::pair{0, 3}, std::pair{1, 4}, std::pair{2, 5}}) {
    const Pair p = make_pair(s, t);
    const PairAlignment a = align_pair(p.source, *p.target, AlignOptions{}, resolution(), 1, 2);
    std::printf("[ info ] views %d, %d: %s\n", s, t, a.brief().c_str());
    EXPECT_FALSE(a.accepted) << s << " " << t;
    EXPECT_FALSE(a.reason.empty());
  }
}

TEST(AlignPair, RejectionReasonsNameTheFailedCriterion) {
  const Pair p = make_pair(0, 1);
  AlignOptions o;
  o.min_inliers = 100000;
  const PairAlignment few = align_pair(p.source, *p.target, o, resolution(), 1, 2);
  EXPECT_FALSE(few.accepted);
  EXPECT_EQ(few.reason.rfind("too few inliers (", 0), 0u) << few.reason;
  o = AlignOptions{};
  o.min_overlap = 0.99;
  const PairAlignment low = align_pair(p.source, *p.target, o, resolution(), 1, 2);
  EXPECT_FALSE(low.accepted);
  EXPECT_NE(low.reason.find("% < 99.0 %"), std::string::npos) << low.reason;
}

TEST(AlignPair, DeterministicPerSeedAndThreadCount) {
  const Pair p = make_pair(1, 2);
  const PairAlignment a = align_pair(p.source, *p.target, AlignOptions{}, resolution(), 11, 1);
  const PairAlignment b = align_pair(p.source, *p.target, AlignOptions{}, resolution(), 11, 2);
  EXPECT_TRUE(a.transform.matrix() == b.transform.matrix());
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.correspondences, b.correspondences);
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.overlap_points, b.overlap_points);
  EXPECT_EQ(a.accepted, b.accepted);
}

TEST(AlignPair, GivenMethodChecksTheInitialTransform) {
  const Pair p = make_pair(0, 1);
  AlignOptions o;
  o.method = AlignMethod::kGiven;
  const PairAlignment right = align_pair(p.source, *p.target, o, resolution(), 1, 2, p.truth);
  EXPECT_TRUE(right.accepted) << right.reason;
  EXPECT_LT(test::rotation_error_deg(right.transform, p.truth), 0.5);
  const PairAlignment wrong =
      align_pair(p.source, *p.target, o, resolution(), 1, 2, Eigen::Isometry3d::Identity());
  EXPECT_FALSE(wrong.accepted);
}

TEST(AlignPair, MultistartMethodRecoversTheTransformOfAWholeShape) {
  // Multistart starts from matched centroids: it suits pairs that overlap nearly fully.
  const PointCloud target = test::blob_samples(4e-4, 0.03);
  const Eigen::Isometry3d truth = test::make_transform(150, {1, -2, 0.5}, {0.4, 0.1, -0.3});
  const PointCloud source = test::transformed(test::blob_samples(1e-3, 0.03), truth.inverse());
  AlignOptions o;
  o.method = AlignMethod::kMultistart;
  const PairAlignment a = align_pair(source, target, o, 0.03, 1, 2);
  std::printf("[ info ] multistart: %s\n", a.brief().c_str());
  ASSERT_TRUE(a.accepted) << a.reason;
  EXPECT_LT(test::rotation_error_deg(a.transform, truth), 0.5);
  EXPECT_GT(a.overlap, 0.9);
}

TEST(AlignPair, CloudsWithoutNormalsAreAStageError) {
  PointCloud bare;
  bare.points = test::blob_views().clouds[0].points;
  EXPECT_THROW(align_pair(bare, test::blob_views().clouds[1], AlignOptions{}, resolution(), 1, 1),
               StageError);
}

TEST(AlignFeatures, PlaneNoiseOfANoisyPlaneIsSqrtTwoSigma) {
  // Random points on z = 0 (density 1) with Gaussian z-noise sigma << spacing and exact normals
  // (0, 0, 1): the distance of a point to its nearest neighbour's tangent plane is z_p - z_q ~
  // N(0, 2 sigma^2), so the robust spread is sqrt(2) sigma. (On an exact grid the nearest of four
  // equidistant neighbours is the one closest in z, which biases the estimate low; range images
  // are nearly such grids, so pairs are compared with a ratio tuned on real and simulated scans.)
  const double sigma = 0.05;
  std::mt19937_64 rng(4);
  std::normal_distribution<float> g(0.0f, static_cast<float>(sigma));
  std::uniform_real_distribution<float> u(0.0f, 120.0f);
  PointCloud c;
  for (int i = 0; i < 14400; ++i) {
    c.points.emplace_back(u(rng), u(rng), g(rng));
    c.normals.emplace_back(0.0f, 0.0f, 1.0f);
  }
  AlignOptions o;
  o.method = AlignMethod::kMultistart;  // no descriptors needed
  const ScanFeatures f = compute_scan_features(c, o, 1.0, 2);
  EXPECT_GT(f.verify_points.size(), c.size() / 3);  // about one per resolution cell
  EXPECT_NEAR(f.plane_noise, std::sqrt(2.0) * sigma, 0.05 * std::sqrt(2.0) * sigma);
}

TEST(AlignPair, RightPairsLeaveAboutTheScansNoiseWrongOnesFarMore) {
  const Pair right = make_pair(0, 1);
  const PairAlignment a = align_pair(right.source, *right.target, AlignOptions{}, resolution(), 1, 2);
  ASSERT_TRUE(a.accepted) << a.reason;
  EXPECT_GT(a.expected_plane_rmse, 0);
  EXPECT_LT(a.plane_rmse, 1.5 * a.expected_plane_rmse);
  // Views 180 degrees apart: whatever transform wins, a noise ratio of 1 (right pairs ~1) rejects
  // it for its residual or an earlier criterion.
  const Pair wrong = make_pair(0, 3);
  AlignOptions o;
  o.min_inliers = 3;
  o.min_overlap = 0;
  const PairAlignment w = align_pair(wrong.source, *wrong.target, o, resolution(), 1, 2);
  EXPECT_FALSE(w.accepted);
  if (w.reason.rfind("plane RMSE", 0) == 0) {
    EXPECT_GT(w.plane_rmse, AlignOptions{}.max_noise_ratio * w.expected_plane_rmse);
  }
}

TEST(AlignFeatures, TimingsOfFeaturesAndRansac) {
  // Not a speed limit: prints the numbers the docs quote (FPFH per 10k points, RANSAC per pair).
  const Pair p = make_pair(0, 1);
  const AlignOptions o;
  const KdTree tt(p.target->points);
  const ScanFeatures fs = compute_scan_features(p.source, o, resolution(), 1);
  const ScanFeatures ft = compute_scan_features(*p.target, o, resolution(), 1);
  const auto t0 = std::chrono::steady_clock::now();
  const PairAlignment a = align_scans(fs, ft, *p.target, tt, o, resolution(), 1, 1);
  const double pair_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "[ info ] features: %zu points, %zu keypoints, %zu descriptors in %.3f s (%.3f s per 10k points)\n",
      p.source.size(), fs.keypoints.size(), fs.descriptors ? fs.descriptors->size() : size_t{0}, fs.seconds,
      fs.seconds * 1e4 / p.source.size());
  std::printf("[ info ] pair (1 thread): %.3f s, %d RANSAC samples; %s\n", pair_s, a.iterations,
              a.brief().c_str());
  EXPECT_TRUE(a.accepted);
}

TEST(AlignOptionsSchema, DecodesValidatesAndResolves) {
  const auto& schema = align_schema();
  EXPECT_EQ(schema.section(), "initial_alignment");
  IssueList issues("project.yaml");
  const AlignOptions d = schema.decode(YAML::Node(), "stages.initial_alignment", &issues);
  EXPECT_TRUE(issues.empty());
  EXPECT_EQ(d.method, AlignMethod::kAuto);
  EXPECT_TRUE(d.prior_translation == Length::Auto(4.0));
  EXPECT_EQ(d.prior_rotation_deg, 2.0);
  EXPECT_TRUE(d.feature_radius == Length::Auto(10.0));

  const YAML::Node node =
      YAML::Load("method: multistart\nfeature_radius: auto*4\nmax_correspondence_distance: 0.01\n");
  const AlignOptions o = schema.decode(node, "stages.initial_alignment", &issues);
  EXPECT_TRUE(issues.empty());
  EXPECT_EQ(o.method, AlignMethod::kMultistart);
  const ResolvedAlignLengths l = resolve_lengths(o, 0.002);
  EXPECT_DOUBLE_EQ(l.feature_radius, 0.008);
  EXPECT_DOUBLE_EQ(l.max_correspondence_distance, 0.01);
  EXPECT_DOUBLE_EQ(l.keypoint_voxel, 0.004);
  EXPECT_THROW(resolve_lengths(o, 0.0), StageError);

  IssueList bad("project.yaml");
  schema.decode(YAML::Load("method: fphf\nmin_overlap: 1.5\nbogus: 1\n"), "stages.initial_alignment", &bad);
  ASSERT_EQ(bad.issues().size(), 3u);
  EXPECT_NE(bad.issues()[0].message.find("did you mean 'fpfh'"), std::string::npos)
      << bad.issues()[0].message;
  EXPECT_NE(bad.issues()[1].message.find("min_overlap"), std::string::npos);
  EXPECT_NE(bad.issues()[2].message.find("unknown option 'bogus'"), std::string::npos);
}

TEST(AlignOptionsSchema, CheckOptionsNamesTheField) {
  AlignOptions o;
  EXPECT_NO_THROW(check_options(o));
  o.feature_radius = Length::Auto(1.5);
  try {
    check_options(o);
    FAIL() << "expected a StageError";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find("feature_radius"), std::string::npos) << e.what();
  }
  o = AlignOptions{};
  o.confidence = 1.0;
  EXPECT_THROW(check_options(o), StageError);
}

}  // namespace
}  // namespace s2m::align
