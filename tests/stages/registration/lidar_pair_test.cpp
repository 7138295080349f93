// The real outdoor LiDAR pair of the shared data registered with every default, from the scans'
// own frames and with the source moved by random rigid motions (its sensor origin moved along),
// against T_target_source.txt and against ICP started from that reference (ten motions: the
// pair as delivered is only 0.72 deg / 0.5 m from the reference, so the motions are the test of
// registering from nothing).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <random>

#include "pipeline/core/kdtree.h"
#include "pipeline/core/math.h"
#include "pipeline/core/spanning_tree.h"
#include "pipeline/core/scan_io.h"
#include "stages/initial_alignment/initial_alignment_stage.h"
#include "stages/pairwise_icp/pairwise_icp_stage.h"
#include "stages/preprocess/preprocess.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

std::string lidar_dir() {
  const std::string d = test::datasets_dir();
  if (d.empty()) return "";
  const std::string l = d + "/lidar-pair";
  return std::filesystem::exists(l + "/T_target_source.txt") ? l : "";
}

Eigen::Isometry3d read_matrix(const std::string& path) {
  std::ifstream in(path);
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) in >> m(i / 4, i % 4);
  EXPECT_TRUE(in) << path;
  return Eigen::Isometry3d(m);
}

struct Outcome {
  bool accepted = false;
  Eigen::Isometry3d estimate = Eigen::Isometry3d::Identity();  // p_target = estimate * p_source
  Eigen::Isometry3d from_reference = Eigen::Isometry3d::Identity();  // ICP started at the reference
};

// The registration stages in memory with their defaults, as `scan2mesh run` makes them; the
// source scan is moved by `motion` first (points and sensor origin) and the estimate is expressed
// back in the delivered frames.
Outcome register_pair(const Eigen::Isometry3d& motion, const Eigen::Isometry3d& reference) {
  const std::string dir = lidar_dir();
  PointCloud source = read_point_cloud(dir + "/source.ply");
  PointCloud target = read_point_cloud(dir + "/target.ply");
  const Eigen::Isometry3f m = motion.cast<float>();
  for (auto& p : source.points)
    if (preprocess::is_valid_point(p)) p = m * p;  // no-returns stay the exact zeros the reader drops
  source.sensor.origin = motion.translation();
  const double r0 = preprocess::scan_resolution(source, 2), r1 = preprocess::scan_resolution(target, 2);
  const double resolution = 0.5 * (r0 + r1);  // the stage's median of two scans
  const preprocess::PreprocessOptions pre;
  std::vector<PointCloud> clouds = {preprocess::preprocess_scan(source, pre, resolution, 2).cloud,
                                    preprocess::preprocess_scan(target, pre, resolution, 2).cloud};
  const std::vector<std::string> names = {"source", "target"};
  const align::PairSetAlignment initial =
      align_all_pairs(clouds, names, {}, align::AlignOptions{}, resolution, 1, 2);
  const icp::IcpOptions icp_options;
  const std::vector<PairResult> refined = refine_pairs(clouds, names, initial.pairs, icp_options, resolution, 2).pairs;
  Outcome out;
  if (refined.size() != 1) return out;
  const PairResult& p = refined.front();
  out.accepted = p.accepted;
  // Every pair is stored with the later scan as source: bring it to source -> target.
  const Eigen::Isometry3d moved = p.source == "source" ? p.transform : p.transform.inverse();
  out.estimate = moved * motion;
  // ICP from the reference in the direction the stage refined the pair.
  const bool forward = p.source == "source";
  const PointCloud& from = clouds[forward ? 0 : 1];
  const PointCloud& onto = clouds[forward ? 1 : 0];
  const Eigen::Isometry3d start = reference * motion.inverse();
  const KdTree tree(onto.points);
  const Eigen::Isometry3d from_start =
      icp::align(from, onto, tree, forward ? start : start.inverse(), icp::resolve(icp_options, resolution, 2))
          .transform;
  out.from_reference = (forward ? from_start : from_start.inverse()) * motion;
  return out;
}

double rotation_error_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return rotation_angle_deg((a.inverse() * b).linear());
}
double translation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

void expect_registered(const Outcome& o, const Eigen::Isometry3d& reference, const std::string& what) {
  ASSERT_TRUE(o.accepted) << what;
  std::printf("[ info ] %s: %.3f deg / %.4f from the reference, %.4f deg / %.5f from ICP started there\n",
              what.c_str(), rotation_error_deg(reference, o.estimate), translation_error(reference, o.estimate),
              rotation_error_deg(o.from_reference, o.estimate), translation_error(o.from_reference, o.estimate));
  // The reference is itself a registration result good to 1-2 cm; the estimate must be within
  // 0.3 deg / 3 cm of it and sit where ICP started at the reference converges (what the data allow).
  EXPECT_LT(rotation_error_deg(reference, o.estimate), 0.3) << what;
  EXPECT_LT(translation_error(reference, o.estimate), 0.03) << what;
  EXPECT_LT(rotation_error_deg(o.from_reference, o.estimate), 0.05) << what;
  EXPECT_LT(translation_error(o.from_reference, o.estimate), 0.005) << what;
}

TEST(LidarPair, RegisteredWithDefaultsFromTheScansOwnFrames) {
  if (lidar_dir().empty()) GTEST_SKIP() << "shared lidar-pair data not found";
  const Eigen::Isometry3d reference = read_matrix(lidar_dir() + "/T_target_source.txt");
  expect_registered(register_pair(Eigen::Isometry3d::Identity(), reference), reference, "as delivered");
}

TEST(LidarPair, RegisteredAfterRandomRigidMotionsOfTheSource) {
  if (lidar_dir().empty()) GTEST_SKIP() << "shared lidar-pair data not found";
  const Eigen::Isometry3d reference = read_matrix(lidar_dir() + "/T_target_source.txt");
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 10; ++k) {
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Eigen::Vector3d shift = 20 * std::fabs(u(rng)) * Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Eigen::Isometry3d motion = Eigen::Translation3d(shift) * Eigen::AngleAxisd(M_PI * u(rng), axis);
    expect_registered(register_pair(motion, reference), reference, "motion " + std::to_string(k));
  }
}

}  // namespace
}  // namespace s2m
