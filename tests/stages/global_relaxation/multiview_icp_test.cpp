// Tests of multiview ICP on simulated range scans of an analytic blob with known poses: it brings
// every pose of a noisy graph solve closer to the truth, leaves the truth in place, is identical
// for one and two threads, and reports scans it cannot anchor.
#include "stages/global_relaxation/multiview_icp.h"

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "config/schema.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/math.h"
#include "pipeline/core/spanning_tree.h"
#include "stages/global_relaxation/pose_graph.h"
#include "tools/simulator/simulator.h"

namespace s2m::relax {
namespace {

using Poses = std::vector<std::optional<Eigen::Isometry3d>>;

struct Scans {
  std::vector<PointCloud> clouds;
  std::vector<std::string> names;
  std::vector<Eigen::Isometry3d> truth;  // scan -> scan 0's frame
  double resolution = 0;
  std::vector<const PointCloud*> refs() const {
    std::vector<const PointCloud*> out;
    for (const PointCloud& c : clouds) out.push_back(&c);
    return out;
  }
};

// Eight views around a 5 cm blob plus one from above, 120 x 160 images with the surface normals.
const Scans& blob_scans() {
  static const Scans s = [] {
    Scans out;
    const TriangleMesh mesh = make_shape(Shape::kBlob, shape_params_for_size(Shape::kBlob, 0.05));
    ScannerRig rig;
    rig.ring_views = 8;
    rig.top_view = true;
    rig.rows = 120;
    rig.cols = 160;
    rig.store_normals = true;
    rig.seed = 3;
    const std::vector<SimulatedScan> scans = simulate_scans(mesh, rig);
    for (const SimulatedScan& v : scans) {
      out.clouds.push_back(v.cloud);
      out.names.push_back(v.name);
      out.truth.push_back(scans.front().pose.inverse() * v.pose);
    }
    out.resolution = median_spacing(out.clouds.front().points);
    return out;
  }();
  return s;
}

Eigen::Isometry3d small_motion(const Eigen::Vector3d& rotation, const Eigen::Vector3d& translation) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (rotation.norm() > 0)
    t.linear() = Eigen::AngleAxisd(rotation.norm(), rotation.normalized()).toRotationMatrix();
  t.translation() = translation;
  return t;
}

double rotation_error_deg(const Eigen::Isometry3d& pose, const Eigen::Isometry3d& truth) {
  return rotation_angle_deg((truth.inverse() * pose).linear());
}

double translation_error(const Eigen::Isometry3d& pose, const Eigen::Isometry3d& truth) {
  return (pose.translation() - truth.translation()).norm();
}

ResolvedMultiviewOptions settings_for(const Scans& s) {
  RelaxOptions o;
  o.multiview_max_points = 2000;
  return resolve_multiview(o, s.resolution);
}

// The ring's pairs (each view with its two neighbours and with the top view), their relative
// poses the truth moved by 0.3-1 degree and about one resolution, relaxed as a pose graph.
RelaxResult noisy_graph_solve(const Scans& s) {
  std::mt19937 rng(21);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> deg(0.3, 1.0);
  std::vector<PairResult> pairs;
  const auto add = [&](int source, int target) {
    PairResult p;
    p.source = s.names[source];
    p.target = s.names[target];
    p.accepted = true;
    p.fitness = 0.5;
    p.inliers = 1000;
    const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    const Eigen::Vector3d shift = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized() * s.resolution;
    p.transform =
        small_motion(axis * deg(rng) * M_PI / 180.0, shift) * (s.truth[target].inverse() * s.truth[source]);
    pairs.push_back(p);
  };
  for (int i = 0; i < 8; ++i) {
    add(i, (i + 1) % 8);
    add(8, i);
  }
  const PoseGraph g = graph_from_pairs(pairs, s.names, RelaxOptions{}, s.resolution);
  return relax(g, RelaxOptions{});
}

TEST(MultiviewIcp, BringsEveryPoseOfANoisyGraphSolveCloserToTheTruth) {
  const Scans& s = blob_scans();
  const RelaxResult graph = noisy_graph_solve(s);
  const MultiviewResult m = multiview_icp(s.refs(), graph.poses, graph.fixed, settings_for(s), 2);
  ASSERT_EQ(m.poses.size(), s.truth.size());
  EXPECT_TRUE(m.poses[0]->isApprox(Eigen::Isometry3d::Identity(), 1e-15));
  double graph_max_deg = 0;
  for (size_t i = 1; i < s.truth.size(); ++i) {
    const double graph_deg = rotation_error_deg(*graph.poses[i], s.truth[i]);
    const double graph_t = translation_error(*graph.poses[i], s.truth[i]);
    const double mv_deg = rotation_error_deg(*m.poses[i], s.truth[i]);
    const double mv_t = translation_error(*m.poses[i], s.truth[i]);
    graph_max_deg = std::max(graph_max_deg, graph_deg);
    EXPECT_LT(mv_deg, graph_deg) << s.names[i];
    EXPECT_LT(mv_t, graph_t) << s.names[i];
    // Noise-free range data: the point level pins every scan far below the edges' noise.
    EXPECT_LT(mv_deg, 0.05) << s.names[i];
    EXPECT_LT(mv_t, 0.1 * s.resolution) << s.names[i];
  }
  EXPECT_GT(graph_max_deg, 0.2);  // the graph solve really was off
  EXPECT_LT(m.rms_after, m.rms_before);
  EXPECT_TRUE(m.converged) << m.brief();
  EXPECT_TRUE(m.unrefined.empty());
  EXPECT_EQ(m.linear_solver, "SPARSE_NORMAL_CHOLESKY");
  EXPECT_EQ(m.sparse_library, "SUITE_SPARSE");
  ASSERT_FALSE(m.rounds.empty());
  EXPECT_EQ(m.rounds.front().max_distance, settings_for(s).max_distance);
  EXPECT_EQ(m.rounds.back().max_distance, settings_for(s).min_distance);
}

// A cap on the partners per scan bounds the pairs (a long sequence grows linearly) and, with each
// scan still tied to its nearest neighbours, every pose still ends closer to the truth.
TEST(MultiviewIcp, APartnerCapBoundsThePairsAndStillRefinesEveryPose) {
  const Scans& s = blob_scans();
  const RelaxResult graph = noisy_graph_solve(s);
  ResolvedMultiviewOptions all = settings_for(s), capped = settings_for(s);
  all.max_partners = 0;
  capped.max_partners = 2;
  const MultiviewResult a = multiview_icp(s.refs(), graph.poses, graph.fixed, all, 2);
  const MultiviewResult c = multiview_icp(s.refs(), graph.poses, graph.fixed, capped, 2);
  EXPECT_LE(c.pairs, 2u * 2u * s.truth.size());  // each scan picks 2; a pair counts both ways
  EXPECT_LT(c.pairs, a.pairs);
  for (size_t i = 1; i < s.truth.size(); ++i) {
    EXPECT_LT(rotation_error_deg(*c.poses[i], s.truth[i]), rotation_error_deg(*graph.poses[i], s.truth[i]))
        << s.names[i];
  }
  capped.max_partners = -1;
  EXPECT_THROW(multiview_icp(s.refs(), graph.poses, graph.fixed, capped, 1), StageError);
}

TEST(MultiviewIcp, TheTruthIsAFixedPoint) {
  const Scans& s = blob_scans();
  const Poses truth(s.truth.begin(), s.truth.end());
  const MultiviewResult m = multiview_icp(s.refs(), truth, 0, settings_for(s), 1);
  for (size_t i = 1; i < s.truth.size(); ++i) {
    // Started at the truth it stays within the accuracy it reaches from a noisy start (measured:
    // up to 0.024 deg and 0.06 x resolution, the bias of tangent planes through the samples).
    EXPECT_LT(rotation_error_deg(*m.poses[i], s.truth[i]), 0.05) << s.names[i];
    EXPECT_LT(translation_error(*m.poses[i], s.truth[i]), 0.1 * s.resolution) << s.names[i];
  }
}

TEST(MultiviewIcp, IdenticalForOneAndTwoThreads) {
  const Scans& s = blob_scans();
  const RelaxResult graph = noisy_graph_solve(s);
  ResolvedMultiviewOptions settings = settings_for(s);
  settings.max_points = 800;  // the property does not need many points; the test's time does
  const MultiviewResult one = multiview_icp(s.refs(), graph.poses, graph.fixed, settings, 1);
  const MultiviewResult two = multiview_icp(s.refs(), graph.poses, graph.fixed, settings, 2);
  for (size_t i = 0; i < s.truth.size(); ++i)
    EXPECT_TRUE(one.poses[i]->matrix() == two.poses[i]->matrix()) << i;
  ASSERT_EQ(one.rounds.size(), two.rounds.size());
  for (size_t k = 0; k < one.rounds.size(); ++k) {
    EXPECT_EQ(one.rounds[k].correspondences, two.rounds[k].correspondences) << k;
    EXPECT_EQ(one.rounds[k].rms_after, two.rounds[k].rms_after) << k;
  }
  EXPECT_EQ(one.rms_after, two.rms_after);
}

TEST(MultiviewIcp, ScansWithoutOverlapAreReportedAndLeftInPlace) {
  const Scans& s = blob_scans();
  Poses poses(s.truth.begin(), s.truth.end());
  // One metre away: no partner for any of its points.
  poses[4] = small_motion(Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 0, 0)) * *poses[4];
  poses[6] = std::nullopt;  // left out altogether
  const MultiviewResult m = multiview_icp(s.refs(), poses, 0, settings_for(s), 2);
  EXPECT_EQ(m.unrefined, std::vector<int>{4});
  EXPECT_TRUE(m.poses[4]->matrix() == poses[4]->matrix());
  EXPECT_FALSE(m.poses[6].has_value());
  EXPECT_LT(rotation_error_deg(*m.poses[2], s.truth[2]), 0.05);
}

TEST(MultiviewIcp, RejectsBadInput) {
  const Scans& s = blob_scans();
  const Poses truth(s.truth.begin(), s.truth.end());
  ResolvedMultiviewOptions bad = settings_for(s);
  bad.min_distance = 2 * bad.max_distance;
  EXPECT_THROW(multiview_icp(s.refs(), truth, 0, bad, 1), StageError);
  Poses no_fixed = truth;
  no_fixed[0] = std::nullopt;
  EXPECT_THROW(multiview_icp(s.refs(), no_fixed, 0, settings_for(s), 1), StageError);
  std::vector<PointCloud> clouds = s.clouds;
  clouds[3].normals.clear();
  std::vector<const PointCloud*> refs;
  for (const PointCloud& c : clouds) refs.push_back(&c);
  EXPECT_THROW(multiview_icp(refs, truth, 0, settings_for(s), 1), StageError);
}

TEST(ResolveMultiview, AutoLengthsAreMultiplesOfTheResolution) {
  RelaxOptions o;
  const ResolvedMultiviewOptions s = resolve_multiview(o, 0.002);
  EXPECT_DOUBLE_EQ(s.max_distance, 0.008);
  EXPECT_DOUBLE_EQ(s.min_distance, 0.004);
  EXPECT_DOUBLE_EQ(s.robust_scale, 0.002);
  EXPECT_DOUBLE_EQ(s.translation_epsilon, 4e-6);
  EXPECT_EQ(s.max_points, 10000u);
  EXPECT_THROW(resolve_multiview(o, 0.0), StageError);
  o.multiview_max_distance = Length::Absolute(0.001);  // below the auto minimum at this resolution
  EXPECT_THROW(resolve_multiview(o, 0.002), StageError);

  const YAML::Node node = YAML::Load(
      "multiview_icp: true\nmultiview_metric: symmetric\nmultiview_rounds: 4\nmultiview_max_distance: 0.01\n"
      "multiview_min_distance: auto*1.5\nmultiview_max_points: 0\nmultiview_reject_boundary: false\n");
  IssueList issues("project.yaml");
  const RelaxOptions d = relax_schema().decode(node, "stages.global_relaxation", &issues);
  EXPECT_TRUE(issues.empty());
  EXPECT_EQ(d.multiview_icp, MultiviewMode::kOn);
  EXPECT_EQ(d.multiview_metric, icp::Metric::kSymmetric);
  EXPECT_EQ(d.multiview_rounds, 4);
  EXPECT_EQ(d.multiview_max_distance, Length::Absolute(0.01));
  EXPECT_EQ(d.multiview_min_distance, Length::Auto(1.5));
  EXPECT_EQ(d.multiview_max_points, 0);
  EXPECT_FALSE(d.multiview_reject_boundary);
}

// auto runs multiview ICP exactly when preprocess found the scans noise-limited (resolution above
// the sampling spacing); true and false override it either way.
TEST(MultiviewRuns, AutoFollowsTheNoiseLimitedRuleAndTheSwitchesOverrideIt) {
  IssueList issues("project.yaml");
  const RelaxOptions defaults = relax_schema().decode(YAML::Node(), "stages.global_relaxation", &issues);
  EXPECT_EQ(defaults.multiview_icp, MultiviewMode::kAuto);
  EXPECT_TRUE(multiview_runs(MultiviewMode::kAuto, 0.0315, 0.0172));       // the corridor: 3 sigma > spacing
  EXPECT_FALSE(multiview_runs(MultiviewMode::kAuto, 0.000534, 0.000534));  // the bunny: resolution = spacing
  EXPECT_TRUE(multiview_runs(MultiviewMode::kOn, 0.000534, 0.000534));
  EXPECT_FALSE(multiview_runs(MultiviewMode::kOff, 0.0315, 0.0172));
  const RelaxOptions off =
      relax_schema().decode(YAML::Load("multiview_icp: false"), "stages.global_relaxation", &issues);
  EXPECT_EQ(off.multiview_icp, MultiviewMode::kOff);
  EXPECT_TRUE(issues.empty());
  relax_schema().decode(YAML::Load("multiview_icp: yes please"), "stages.global_relaxation", &issues);
  ASSERT_EQ(issues.issues().size(), 1u);
  EXPECT_NE(issues.issues()[0].message.find("expected one of auto | true | false"), std::string::npos)
      << issues.issues()[0].message;
}

}  // namespace
}  // namespace s2m::relax
