// Fitting scans to a model mesh (model_fit.h) on simulated scans of a bumpy blob against the blob's
// own mesh, the known answer being each scan's true pose: a scan the registration left unposed is
// placed alone by its features; a scan registered 0.5 degrees off stays off as part of the set and
// lands on its true pose when each scan is refined alone (model_fit: per_scan).
#include "stages/global_relaxation/model_fit.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "tests/bumpy_blob.h"
#include "tests/stages/pairwise_icp/surface.h"
#include "tests/stages/registration/scan_set.h"

namespace s2m::relax {
namespace {

using test::angle_error_deg;

const TriangleMesh& object() {
  static const TriangleMesh mesh = test::bumpy_blob();
  return mesh;
}

const test::ScanSet& scans() {
  static const test::ScanSet set =
      test::make_scan_set("bumpy_blob", object(), test::nine_view_rig(0), 0.1, 2);
  return set;
}

// The largest displacement of the scan's points between two poses.
double worst_offset(const PointCloud& cloud, const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  double worst = 0;
  for (const auto& p : cloud.points)
    worst = std::max(worst, (a * p.cast<double>() - b * p.cast<double>()).norm());
  return worst;
}

std::vector<std::optional<Eigen::Isometry3d>> true_poses() {
  std::vector<std::optional<Eigen::Isometry3d>> poses;
  for (const auto& p : scans().poses) poses.push_back(p);
  return poses;
}

const ScanDeviation& record(const ModelFit& fit, const std::string& name) {
  const auto it = std::find_if(fit.scans.begin(), fit.scans.end(),
                               [&](const ScanDeviation& d) { return d.scan == name; });
  EXPECT_NE(it, fit.scans.end()) << name;
  return *it;
}

TEST(ModelFit, AnUnposedScanIsPlacedAloneOnItsTruePose) {
  const test::ScanSet& s = scans();
  std::vector<std::optional<Eigen::Isometry3d>> poses = true_poses();
  const size_t lost = 4;
  poses[lost].reset();
  const ModelFit fit =
      fit_to_model(s.clouds, s.names, poses, object(), Eigen::Isometry3d::Identity(), s.resolution, 1, 2);
  ASSERT_TRUE(fit.unplaced.empty());
  ASSERT_EQ(fit.scans.size(), s.clouds.size());
  for (size_t i = 0; i < s.clouds.size(); ++i) {
    ASSERT_TRUE(fit.poses[i]) << s.names[i];
    EXPECT_LE(angle_error_deg(*fit.poses[i], s.poses[i]), 0.05) << s.names[i];
    EXPECT_LE(worst_offset(s.clouds[i], *fit.poses[i], s.poses[i]), 0.1 * s.resolution) << s.names[i];
    EXPECT_EQ(record(fit, s.names[i]).placed, i == lost ? "alone" : "set") << s.names[i];
  }
  EXPECT_LT(record(fit, s.names[lost]).median, s.noise_sigma);
}

TEST(ModelFit, PerScanRefinesAScanRegisteredOffTheSet) {
  const test::ScanSet& s = scans();
  std::vector<std::optional<Eigen::Isometry3d>> poses = true_poses();
  const size_t off = 2;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : s.clouds[off].points) centroid += s.poses[off] * p.cast<double>();
  centroid /= static_cast<double>(s.clouds[off].size());
  poses[off] = Eigen::Translation3d(centroid) *
               Eigen::AngleAxisd(0.5 * M_PI / 180, Eigen::Vector3d::UnitZ()) *
               Eigen::Translation3d(-centroid) * s.poses[off];
  const ModelFit set = fit_to_model(s.clouds, s.names, poses, object(), Eigen::Isometry3d::Identity(),
                                    s.resolution, 1, 2, false);
  EXPECT_GT(angle_error_deg(*set.poses[off], s.poses[off]), 0.3);  // the other eight hold the set
  EXPECT_EQ(record(set, s.names[off]).placed, "set");
  const ModelFit alone = fit_to_model(s.clouds, s.names, poses, object(), Eigen::Isometry3d::Identity(),
                                      s.resolution, 1, 2, true);
  for (size_t i = 0; i < s.clouds.size(); ++i) {
    EXPECT_LE(angle_error_deg(*alone.poses[i], s.poses[i]), 0.05) << s.names[i];
    EXPECT_LE(worst_offset(s.clouds[i], *alone.poses[i], s.poses[i]), 0.1 * s.resolution) << s.names[i];
    EXPECT_EQ(record(alone, s.names[i]).placed, "refined");
  }
  EXPECT_LT(record(alone, s.names[off]).median, record(set, s.names[off]).median);
}

}  // namespace
}  // namespace s2m::relax
