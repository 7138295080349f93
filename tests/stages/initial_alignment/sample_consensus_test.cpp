// Tests of the sample consensus: rigid fit, prerejection of hand-made samples, RANSAC on
// correspondences with known outliers, determinism per seed and thread count.
#include "stages/initial_alignment/sample_consensus.h"

#include <gtest/gtest.h>

#include <random>

#include "tests/stages/initial_alignment/align_test_data.h"

namespace s2m::align {
namespace {

const Eigen::Isometry3d kTruth = test::make_transform(120, {0.3, -1, 0.6}, {0.5, 2.0, -1.0});

TEST(FitRigid, RecoversATransformAndIgnoresZeroWeights) {
  std::vector<Eigen::Vector3d> s = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}, {0, 0, 3}, {1, 1, 1}};
  std::vector<Eigen::Vector3d> t;
  for (const auto& p : s) t.push_back(kTruth * p);
  t[4] += Eigen::Vector3d(5, 5, 5);  // an outlier, weighted out
  Eigen::Isometry3d fit;
  ASSERT_TRUE(fit_rigid(s, t, {1, 1, 1, 1, 0}, &fit));
  EXPECT_LT((fit.matrix() - kTruth.matrix()).norm(), 1e-9);
}

TEST(FitRigid, CollinearPointsAreRejected) {
  Eigen::Isometry3d fit;
  EXPECT_FALSE(fit_rigid({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {}, &fit));
}

TEST(CheckSample, PrerejectsBadSamplesForTheRightReason) {
  RansacOptions o;
  o.max_correspondence_distance = 0.05;
  const std::array<Eigen::Vector3d, 3> s = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0),
                                            Eigen::Vector3d(0, 1, 0)};
  std::array<Eigen::Vector3d, 3> t;
  for (int k = 0; k < 3; ++k) t[k] = kTruth * s[k];
  Eigen::Isometry3d fit;
  ASSERT_EQ(check_sample(s, t, nullptr, nullptr, o, &fit), SampleCheck::kAccepted);
  EXPECT_LT((fit.matrix() - kTruth.matrix()).norm(), 1e-9);

  // Edge 0-1 stretched by 1.5: 1 / 1.5 = 0.67 < 0.9.
  std::array<Eigen::Vector3d, 3> stretched = s;
  stretched[1] = Eigen::Vector3d(1.5, 0, 0);
  for (int k = 0; k < 3; ++k) stretched[k] = kTruth * stretched[k];
  EXPECT_FALSE(edge_lengths_similar(s, stretched, 0.9));
  EXPECT_EQ(check_sample(s, stretched, nullptr, nullptr, o, &fit), SampleCheck::kEdgeLength);

  // Stretched by 1.05: passes the 0.9 edge test, but the best rigid fit leaves the stretched
  // point ~0.03 off its match, beyond a 0.01 bound.
  std::array<Eigen::Vector3d, 3> slightly = s;
  slightly[1] = Eigen::Vector3d(1.05, 0, 0);
  for (int k = 0; k < 3; ++k) slightly[k] = kTruth * slightly[k];
  RansacOptions tight = o;
  tight.max_correspondence_distance = 0.01;
  EXPECT_TRUE(edge_lengths_similar(s, slightly, 0.9));
  EXPECT_EQ(check_sample(s, slightly, nullptr, nullptr, tight, &fit), SampleCheck::kDistance);

  // Collinear.
  const std::array<Eigen::Vector3d, 3> line = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0),
                                               Eigen::Vector3d(2, 0, 0.001)};
  EXPECT_EQ(check_sample(line, line, nullptr, nullptr, o, &fit), SampleCheck::kDegenerate);

  // Normals: the third target normal flipped.
  const std::array<Eigen::Vector3d, 3> ns = {Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ(),
                                             Eigen::Vector3d::UnitZ()};
  std::array<Eigen::Vector3d, 3> nt;
  for (int k = 0; k < 3; ++k) nt[k] = kTruth.linear() * ns[k];
  EXPECT_EQ(check_sample(s, t, &ns, &nt, o, &fit), SampleCheck::kAccepted);
  nt[2] = -nt[2];
  EXPECT_EQ(check_sample(s, t, &ns, &nt, o, &fit), SampleCheck::kNormal);
}

struct Synthetic {
  std::vector<Eigen::Vector3f> sp, sn, tp, tn;
  std::vector<Correspondence> matches;
  std::vector<bool> is_inlier;
};

// 300 points of the height field, target = truth * source; 70 % of the correspondences point to
// a random wrong target point.
Synthetic make_synthetic() {
  Synthetic s;
  const PointCloud src = test::sample_height_field(-1, 1, -1, 1, 0.12);
  const PointCloud dst = test::transformed(src, kTruth);
  s.sp = src.points;
  s.sn = src.normals;
  s.tp = dst.points;
  s.tn = dst.normals;
  std::mt19937_64 rng(42);
  const int n = static_cast<int>(src.size());
  for (int i = 0; i < n; ++i) {
    const bool inlier = (rng() % 10) < 3;
    int j = i;
    if (!inlier) {
      do j = static_cast<int>(rng() % n);
      while ((s.sp[i] - s.sp[j]).norm() < 0.3f);
    }
    s.matches.push_back(Correspondence{i, j, 0.0f});
    s.is_inlier.push_back(inlier);
  }
  return s;
}

TEST(Ransac, RecoversTheTransformAndExactlyTheInliers) {
  const Synthetic s = make_synthetic();
  RansacOptions o;
  o.max_correspondence_distance = 0.02;
  const RansacResult r = ransac_registration(s.sp, s.sn, s.tp, s.tn, s.matches, o, 1, 2);
  ASSERT_TRUE(r.found);
  EXPECT_LT(rotation_difference_deg(r.transform, kTruth), 1e-3);
  EXPECT_LT((r.transform.translation() - kTruth.translation()).norm(), 1e-4);
  int true_inliers = 0;
  for (bool b : s.is_inlier) true_inliers += b;
  EXPECT_EQ(r.inliers, true_inliers);
  for (int i : r.inlier_indices) EXPECT_TRUE(s.is_inlier[i]);
  // 30 % inliers: log(0.001) / log(1 - 0.027) ~ 253 samples suffice, well below the cap.
  EXPECT_LT(r.iterations, 2000);
  EXPECT_GT(r.rejected_edge_length, 0);
}

TEST(Ransac, DeterministicPerSeedAndIdenticalForAnyThreadCount) {
  const Synthetic s = make_synthetic();
  RansacOptions o;
  o.max_correspondence_distance = 0.02;
  o.confidence = 0.9999;
  o.batch_size = 64;
  const RansacResult a = ransac_registration(s.sp, s.sn, s.tp, s.tn, s.matches, o, 5, 1);
  const RansacResult b = ransac_registration(s.sp, s.sn, s.tp, s.tn, s.matches, o, 5, 2);
  const RansacResult c = ransac_registration(s.sp, s.sn, s.tp, s.tn, s.matches, o, 5, 2);
  EXPECT_TRUE(a.transform.matrix() == b.transform.matrix());
  EXPECT_TRUE(b.transform.matrix() == c.transform.matrix());
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.evaluated, b.evaluated);
  EXPECT_EQ(a.inlier_indices, b.inlier_indices);
  // Another seed draws other samples but finds the same answer.
  const RansacResult d = ransac_registration(s.sp, s.sn, s.tp, s.tn, s.matches, o, 6, 2);
  EXPECT_EQ(d.inliers, a.inliers);
  EXPECT_LT(rotation_difference_deg(d.transform, a.transform), 1e-3);
}

TEST(Ransac, TooFewCorrespondencesFindNothing) {
  const Synthetic s = make_synthetic();
  RansacOptions o;
  o.max_correspondence_distance = 0.02;
  std::vector<Correspondence> two(s.matches.begin(), s.matches.begin() + 2);
  EXPECT_FALSE(ransac_registration(s.sp, s.sn, s.tp, s.tn, two, o, 1, 1).found);
}

}  // namespace
}  // namespace s2m::align
