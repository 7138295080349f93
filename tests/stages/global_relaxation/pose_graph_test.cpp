// Tests of the pose-graph relaxation on simulated rings of scans with known poses: drift removal,
// false loop closures pruned, disconnected graphs, the solver actually used, thread invariance.
#include "stages/global_relaxation/pose_graph.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <ostream>
#include <random>
#include <string>
#include <vector>

#include "config/schema.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/math.h"
#include "pipeline/core/spanning_tree.h"

namespace s2m::relax {
namespace {

constexpr double kResolution = 1e-3;  // scan units (metres): 1 mm point spacing
constexpr int kPointsPerScan = 300;

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Eigen::Isometry3d small_motion(const Eigen::Vector3d& rotation, const Eigen::Vector3d& translation) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (rotation.norm() > 0)
    t.linear() = Eigen::AngleAxisd(rotation.norm(), rotation.normalized()).toRotationMatrix();
  t.translation() = translation;
  return t;
}

// Open3D's information matrix of a pair: sum over the target-frame points q of G^T G, G = [-[q]x | I].
Matrix6d open3d_information(const std::vector<Eigen::Vector3d>& target_points) {
  Matrix6d info = Matrix6d::Zero();
  for (const Eigen::Vector3d& q : target_points) {
    Eigen::Matrix<double, 3, 6> g;
    g.leftCols<3>() = -skew(q);
    g.rightCols<3>() = Eigen::Matrix3d::Identity();
    info += g.transpose() * g;
  }
  return info;
}

struct Scene {
  std::vector<std::string> names;
  std::vector<Eigen::Isometry3d> truth;              // scan -> world, scan 0 = identity
  std::vector<std::vector<Eigen::Vector3d>> points;  // each scan's points in its own frame
  std::vector<PairResult> pairs;
};

// `count` scans on a circle of radius 0.2 m looking inwards, each with a 10 cm cube of points.
Scene make_ring(int count, uint32_t seed) {
  Scene s;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.05, 0.05);
  std::normal_distribution<double> tilt(0.0, 0.05);
  for (int i = 0; i < count; ++i) {
    s.names.push_back("scan" + std::to_string(i));
    const double a = 2 * M_PI * i / count;
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.translation() = Eigen::Vector3d(0.2 * std::cos(a), 0.2 * std::sin(a), 0.01 * std::sin(3 * a));
    p.linear() = (Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(tilt(rng), Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
    s.truth.push_back(p);
    std::vector<Eigen::Vector3d> pts;
    for (int k = 0; k < kPointsPerScan; ++k) pts.emplace_back(u(rng), u(rng), u(rng));
    s.points.push_back(pts);
  }
  const Eigen::Isometry3d first_inv = s.truth[0].inverse();
  for (auto& p : s.truth) p = first_inv * p;
  return s;
}

// A pair source -> target whose transform is the truth moved by `error` (applied in the target
// frame), with Open3D's information over the target's points.
void add_pair(Scene* s, int source, int target, const Eigen::Isometry3d& error, double fitness) {
  PairResult p;
  p.source = s->names[source];
  p.target = s->names[target];
  p.accepted = true;
  p.transform = error * (s->truth[target].inverse() * s->truth[source]);
  p.fitness = fitness;
  p.inliers = kPointsPerScan;
  p.has_information = true;
  p.information = open3d_information(s->points[target]);
  s->pairs.push_back(p);
}

// Odometry i -> i+1 with noise growing along the ring (so the spanning-tree chain drifts), loop
// closures i -> i+2 (even i) and the closing one, all less trusted than the odometry.
Scene make_noisy_ring(int count, uint32_t seed, double noise_scale = 1.0) {
  Scene s = make_ring(count, seed);
  std::mt19937 rng(seed + 1);
  std::normal_distribution<double> n(0.0, 1.0);
  const auto noise = [&](double rot_deg, double trans) {
    const Eigen::Vector3d r(n(rng), n(rng), n(rng));
    const Eigen::Vector3d t(n(rng), n(rng), n(rng));
    return small_motion(noise_scale * rot_deg * M_PI / 180.0 * r, noise_scale * trans * t);
  };
  for (int i = 0; i + 1 < count; ++i)
    add_pair(&s, i, i + 1, noise(0.1 * (1 + i / 3.0), 2e-4 * (1 + i / 3.0)), 0.9);
  for (int i = 0; i + 2 < count; i += 2) add_pair(&s, i, i + 2, noise(0.1, 2e-4), 0.5);
  add_pair(&s, count - 1, 0, noise(0.1, 2e-4), 0.5);
  return s;
}

struct PoseErrors {
  double max_rotation_deg = 0;
  double max_translation = 0;
};

PoseErrors errors_of(const std::vector<std::optional<Eigen::Isometry3d>>& poses, const Scene& s) {
  PoseErrors e;
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_TRUE(poses[i].has_value()) << "scan " << i;
    if (!poses[i]) continue;
    const Eigen::Isometry3d d = s.truth[i].inverse() * *poses[i];
    e.max_rotation_deg = std::max(e.max_rotation_deg, rotation_angle_deg(d.rotation()));
    e.max_translation =
        std::max(e.max_translation, (poses[i]->translation() - s.truth[i].translation()).norm());
  }
  return e;
}

PoseGraph graph_of(const Scene& s, const RelaxOptions& o = {}) {
  return graph_from_pairs(s.pairs, s.names, o, kResolution);
}

TEST(EdgeError, HandComputedTranslationOnly) {
  RelaxEdge edge;
  edge.transform.translation() = Eigen::Vector3d(1, 0, 0);
  edge.information = Matrix6d::Identity() * 4.0;
  // Both poses identity: the estimate is identity, D = T^-1 = translation (-1, 0, 0).
  const auto xi = edge_error(edge, Eigen::Isometry3d::Identity(), Eigen::Isometry3d::Identity());
  EXPECT_NEAR(xi[3], -1.0, 1e-15);
  EXPECT_NEAR(xi.head<3>().norm() + std::abs(xi[4]) + std::abs(xi[5]), 0.0, 1e-15);
  EXPECT_NEAR(whitened_residual(edge, Eigen::Isometry3d::Identity(), Eigen::Isometry3d::Identity()), 2.0,
              1e-12);
}

TEST(EdgeError, MatchesOpen3dInformationConvention) {
  // The estimate is the measurement moved by a small motion (w, v) in the target frame; then
  // xi ~ (w, v) and xi^T I xi ~ the sum of squared displacements of the target-frame points.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<Eigen::Vector3d> source_points;
  for (int k = 0; k < 50; ++k) source_points.emplace_back(u(rng), u(rng), u(rng) + 2.0);
  RelaxEdge edge;
  edge.transform = small_motion(Eigen::Vector3d(0.3, -0.2, 0.5), Eigen::Vector3d(0.4, 0.1, -0.3));
  std::vector<Eigen::Vector3d> target_points;
  for (const auto& p : source_points) target_points.push_back(edge.transform * p);
  edge.information = open3d_information(target_points);
  const Eigen::Vector3d w(1e-5, -2e-5, 1.5e-5), v(3e-5, 1e-5, -2e-5);
  const Eigen::Isometry3d target_pose =
      small_motion(Eigen::Vector3d(0.1, 0.2, -0.4), Eigen::Vector3d(1, 2, 3));
  const Eigen::Isometry3d source_pose = target_pose * small_motion(w, v) * edge.transform;
  const auto xi = edge_error(edge, source_pose, target_pose);
  EXPECT_NEAR((xi.head<3>() - w).norm(), 0.0, 1e-9);
  EXPECT_NEAR((xi.tail<3>() - v).norm(), 0.0, 1e-9);
  double displacement2 = 0;
  const Eigen::Isometry3d estimated = target_pose.inverse() * source_pose;
  for (const auto& p : source_points) displacement2 += (estimated * p - edge.transform * p).squaredNorm();
  const double r = whitened_residual(edge, source_pose, target_pose);
  EXPECT_NEAR(r * r / displacement2, 1.0, 1e-4);
}

TEST(GraphFromPairs, NormalisesByMedianInliersAndSigma) {
  Scene s = make_ring(3, 1);
  add_pair(&s, 0, 1, Eigen::Isometry3d::Identity(), 0.9);
  add_pair(&s, 1, 2, Eigen::Isometry3d::Identity(), 0.9);
  s.pairs.back().inliers = 3 * kPointsPerScan;
  PairResult rejected = s.pairs.front();
  rejected.accepted = false;
  s.pairs.push_back(rejected);
  const PoseGraph g = graph_of(s);
  ASSERT_EQ(g.edges.size(), 2u);  // the rejected pair is not an edge
  // Median of {300, 900} = 600; sigma = 1 x resolution.
  const Matrix6d expected = s.pairs[0].information / (600.0 * kResolution * kResolution);
  EXPECT_NEAR((g.edges[0].information - expected).norm() / expected.norm(), 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(g.edges[0].weight, 0.9 * kPointsPerScan);
  EXPECT_THROW(graph_from_pairs(s.pairs, s.names, RelaxOptions{}, 0.0), StageError);
}

TEST(Relax, NoiseFreeGraphGivesTheExactPoses) {
  Scene s = make_noisy_ring(12, 3, 0.0);
  // Start far from the truth (given poses, several degrees and centimetres off).
  std::vector<Eigen::Isometry3d> start = s.truth;
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0.0, 1.0);
  for (size_t i = 1; i < start.size(); ++i)
    start[i] = start[i] * small_motion(Eigen::Vector3d(n(rng), n(rng), n(rng)) * 0.05,
                                       Eigen::Vector3d(n(rng), n(rng), n(rng)) * 0.01);
  const RelaxResult r = relax(graph_of(s), RelaxOptions{}, start);
  const PoseErrors e = errors_of(r.poses, s);
  EXPECT_LT(e.max_rotation_deg, 1e-7);
  EXPECT_LT(e.max_translation, 1e-9);
  EXPECT_TRUE(r.pruned.empty());
  EXPECT_TRUE(r.converged) << r.brief();
  EXPECT_LT(r.final_cost, 1e-12);
  EXPECT_GT(r.initial_cost, 1.0);
}

TEST(Relax, RemovesSpanningTreeDrift) {
  Scene s = make_noisy_ring(16, 7);
  const PoseGraph g = graph_of(s);
  const RelaxResult r = relax(g, RelaxOptions{});
  const PoseErrors start = errors_of(r.initial_poses, s);
  const PoseErrors relaxed = errors_of(r.poses, s);
  // The start is the odometry chain (the heaviest edges): check it really drifted.
  EXPECT_GT(start.max_rotation_deg, 0.5);
  EXPECT_LE(relaxed.max_rotation_deg * 2, start.max_rotation_deg);
  EXPECT_LE(relaxed.max_translation * 2, start.max_translation);
  EXPECT_TRUE(r.pruned.empty());
  EXPECT_EQ(r.used_edges.size(), g.edges.size());
  EXPECT_LT(r.final_cost, r.initial_cost);
  EXPECT_EQ(r.fixed, 0);
  EXPECT_TRUE(r.poses[0]->isApprox(Eigen::Isometry3d::Identity(), 1e-15));
}

TEST(Relax, ReportsTheSolverActuallyUsed) {
  Scene s = make_noisy_ring(12, 11);
  const RelaxResult r = relax(graph_of(s), RelaxOptions{});
  EXPECT_EQ(r.linear_solver, "SPARSE_NORMAL_CHOLESKY");
  EXPECT_EQ(r.sparse_library, "SUITE_SPARSE");
  ASSERT_FALSE(r.solves.empty());
  EXPECT_FALSE(r.message.empty());
  EXPECT_GT(r.iterations, 0);
  EXPECT_NE(r.brief().find("SPARSE_NORMAL_CHOLESKY/SUITE_SPARSE"), std::string::npos);
}

struct LossCase {
  const char* name;
  RobustKernel loss;
  double scale;  // 0 = auto
};

// gtest prints the parameter in test listings; without this it dumps the struct's bytes.
void PrintTo(const LossCase& c, std::ostream* os) { *os << c.name; }

class FalseLoopClosures : public ::testing::TestWithParam<LossCase> {};

TEST_P(FalseLoopClosures, ArePrunedAndThePosesStayAsAccurateAsTheCleanRun) {
  RelaxOptions options;
  options.robust_loss = GetParam().loss;
  options.robust_scale = GetParam().scale;
  Scene clean = make_noisy_ring(16, 7);
  const RelaxResult clean_result = relax(graph_of(clean), options);
  const PoseErrors clean_errors = errors_of(clean_result.poses, clean);

  Scene bad = clean;
  const size_t first_false = bad.pairs.size();
  // 30 degrees off about an axis through the target origin, and 100 x resolution off in translation.
  add_pair(&bad, 3, 10, small_motion(Eigen::Vector3d(0, 30.0 * M_PI / 180.0, 0), Eigen::Vector3d::Zero()),
           0.3);
  add_pair(&bad, 5, 13, small_motion(Eigen::Vector3d::Zero(), Eigen::Vector3d(100 * kResolution, 0, 0)), 0.3);
  const PoseGraph g = graph_of(bad);

  const RelaxResult r = relax(g, options);
  ASSERT_EQ(r.pruned.size(), 2u) << r.brief();
  std::vector<int> pruned{r.pruned[0].edge, r.pruned[1].edge};
  std::sort(pruned.begin(), pruned.end());
  EXPECT_EQ(pruned[0], static_cast<int>(first_false));
  EXPECT_EQ(pruned[1], static_cast<int>(first_false + 1));
  for (const PrunedEdge& p : r.pruned) EXPECT_GT(p.residual, options.prune_threshold);
  EXPECT_EQ(r.used_edges.size(), g.edges.size() - 2);
  EXPECT_EQ(r.edge_residuals[first_false], -1.0);  // not in the final solve
  const PoseErrors e = errors_of(r.poses, bad);
  EXPECT_LE(e.max_rotation_deg, clean_errors.max_rotation_deg * 1.05 + 1e-6);
  EXPECT_LE(e.max_translation, clean_errors.max_translation * 1.05 + 1e-9);

  // Plain least squares without pruning: the same false edges do move the poses, so the checks
  // above can fail. (A robust loss alone already keeps them harmless: Cauchy at scale 2 left
  // 0.85 degrees against 0.95 clean.)
  RelaxOptions plain = options;
  plain.robust_loss = RobustKernel::kNone;
  plain.prune_threshold = 0;
  const PoseErrors harmed = errors_of(relax(g, plain).poses, bad);
  EXPECT_GT(harmed.max_rotation_deg, 3 * clean_errors.max_rotation_deg);
}

INSTANTIATE_TEST_SUITE_P(Losses, FalseLoopClosures,
                         ::testing::Values(LossCase{"cauchy_auto", RobustKernel::kCauchy, 0},
                                           LossCase{"huber_auto", RobustKernel::kHuber, 0},
                                           LossCase{"tukey_auto", RobustKernel::kTukey, 0},
                                           LossCase{"cauchy_2", RobustKernel::kCauchy, 2.0},
                                           LossCase{"none", RobustKernel::kNone, 0}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Relax, IdenticalForOneAndTwoThreads) {
  Scene s = make_noisy_ring(16, 13);
  add_pair(&s, 2, 9, small_motion(Eigen::Vector3d(0.5, 0, 0), Eigen::Vector3d::Zero()), 0.3);
  const PoseGraph g = graph_of(s);
  const RelaxResult one = relax(g, RelaxOptions{}, {}, 1);
  const RelaxResult two = relax(g, RelaxOptions{}, {}, 2);
  ASSERT_EQ(one.poses.size(), two.poses.size());
  for (size_t i = 0; i < one.poses.size(); ++i)
    EXPECT_TRUE(one.poses[i]->matrix() == two.poses[i]->matrix()) << i;
  ASSERT_EQ(one.solves.size(), two.solves.size());
  for (size_t k = 0; k < one.solves.size(); ++k) {
    EXPECT_EQ(one.solves[k].initial_cost, two.solves[k].initial_cost) << k;
    EXPECT_EQ(one.solves[k].final_cost, two.solves[k].final_cost) << k;
    EXPECT_EQ(one.solves[k].iterations, two.solves[k].iterations) << k;
  }
  EXPECT_EQ(one.edge_residuals, two.edge_residuals);
  ASSERT_EQ(one.pruned.size(), 1u);  // the 0.5 rad false closure
  ASSERT_EQ(two.pruned.size(), 1u);
  EXPECT_EQ(one.pruned[0].edge, two.pruned[0].edge);
}

TEST(Relax, GivenPosesAreReexpressedInTheFixedScanFrame) {
  Scene s = make_noisy_ring(12, 17, 0.0);
  const Eigen::Isometry3d world = small_motion(Eigen::Vector3d(0.3, 0.1, -0.2), Eigen::Vector3d(5, -2, 1));
  std::vector<Eigen::Isometry3d> given;
  for (const auto& p : s.truth) given.push_back(world * p);
  RelaxOptions o;
  o.fixed_scan = "scan4";
  const RelaxResult r = relax(graph_of(s), o, given);
  EXPECT_EQ(r.fixed, 4);
  for (size_t i = 0; i < s.truth.size(); ++i) {
    const Eigen::Isometry3d expected = s.truth[4].inverse() * s.truth[i];
    EXPECT_LT((r.poses[i]->matrix() - expected.matrix()).norm(), 1e-9) << i;
  }
  o.fixed_scan = "nope";
  EXPECT_THROW(relax(graph_of(s), o), StageError);
}

// A repetitive scene's sequence: six scans with every consecutive pair right, every pair two
// apart right, and five pairs across the cut between scans 0-2 and 3-5 slid along x by about
// 100 resolutions (a whole pole spacing), each by its own amount, so they outnumber the three
// right pairs across the cut (3 -> 2, 3 -> 1, 4 -> 2) but close no triangle with each other.
Scene make_slid_sequence() {
  Scene s = make_ring(6, 5);
  for (int i = 0; i + 1 < 6; ++i) add_pair(&s, i + 1, i, Eigen::Isometry3d::Identity(), 0.9);
  for (int i = 0; i + 2 < 6; ++i) add_pair(&s, i + 2, i, Eigen::Isometry3d::Identity(), 0.7);
  const std::vector<std::pair<int, int>> slid = {{3, 0}, {4, 0}, {4, 1}, {5, 1}, {5, 2}};
  for (size_t k = 0; k < slid.size(); ++k)
    add_pair(&s, slid[k].first, slid[k].second,
             small_motion(Eigen::Vector3d::Zero(), Eigen::Vector3d((100.0 + 20.0 * k) * kResolution, 0, 0)), 0.6);
  return s;
}

TEST(CycleCheck, RemovesSlidPairsThatOutnumberTheRightOnesAcrossACut) {
  const Scene s = make_slid_sequence();
  const RelaxResult r = relax(graph_of(s), RelaxOptions{});
  std::vector<int> by_cycles;
  for (const PrunedEdge& p : r.pruned)
    if (p.by_cycles) by_cycles.push_back(p.edge);
  std::sort(by_cycles.begin(), by_cycles.end());
  EXPECT_EQ(by_cycles, (std::vector<int>{9, 10, 11, 12, 13})) << r.brief();
  const PoseErrors e = errors_of(r.poses, s);
  EXPECT_LT(e.max_rotation_deg, 1e-6);
  EXPECT_LT(e.max_translation, 1e-9);

  // Without the check the slid pairs win: the residual pruning removes right pairs instead.
  RelaxOptions off;
  off.cycle_tolerance = 0;
  const PoseErrors wrong = errors_of(relax(graph_of(s), off).poses, s);
  EXPECT_GT(wrong.max_translation, 50 * kResolution);
}

TEST(CycleCheck, LeavesDegeneratePairsAndWhatOnlyUnconfirmedPairsContradict) {
  // A slid pair marked degenerate along its slide is not judged (the slide is free), nor used
  // to judge others; the other slid pairs still go.
  Scene s = make_slid_sequence();
  PairResult& degenerate = s.pairs[9];  // 3 -> 0, slid along x
  degenerate.constraint.assessed = true;
  degenerate.constraint.degenerate = true;
  WeakDirection w;
  w.kind = "translation";
  w.motion << 0, 0, 0, 1, 0, 0;
  degenerate.constraint.weak.push_back(w);
  const RelaxResult r = relax(graph_of(s), RelaxOptions{});
  std::vector<int> by_cycles;
  for (const PrunedEdge& p : r.pruned)
    if (p.by_cycles) by_cycles.push_back(p.edge);
  std::sort(by_cycles.begin(), by_cycles.end());
  EXPECT_EQ(by_cycles, (std::vector<int>{10, 11, 12, 13})) << r.brief();

  // Without the pairs two apart, the right 1 -> 0 closes no triangle either (its triangles run
  // through slid pairs only): nothing confirmed contradicts it, so it stays.
  Scene sparse = make_slid_sequence();
  sparse.pairs.erase(sparse.pairs.begin() + 5, sparse.pairs.begin() + 9);
  const RelaxResult q = relax(graph_of(sparse), RelaxOptions{});
  for (const PrunedEdge& p : q.pruned) EXPECT_FALSE(p.by_cycles && p.edge == 0) << q.brief();
}

// Scans 0-5 on a ring, scans 6-7 linked to each other only, scan 8 alone.
Scene make_broken_graph() {
  Scene s = make_ring(9, 21);
  for (int i = 0; i < 6; ++i) add_pair(&s, i, (i + 1) % 6, Eigen::Isometry3d::Identity(), 0.9);
  add_pair(&s, 6, 7, Eigen::Isometry3d::Identity(), 0.9);
  return s;
}

TEST(Relax, DisconnectedGraphFailsByDefaultNamingTheScans) {
  const Scene s = make_broken_graph();
  try {
    relax(graph_of(s), RelaxOptions{});
    FAIL() << "expected StageError";
  } catch (const StageError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("scan6"), std::string::npos) << what;
    EXPECT_NE(what.find("scan7"), std::string::npos) << what;
    EXPECT_NE(what.find("scan8"), std::string::npos) << what;
    EXPECT_EQ(what.find("scan5"), std::string::npos) << what;
  }
}

TEST(Relax, DisconnectedGraphLargestComponent) {
  const Scene s = make_broken_graph();
  RelaxOptions o;
  o.on_disconnected = OnDisconnected::kLargestComponent;
  const RelaxResult r = relax(graph_of(s), o);
  EXPECT_EQ(r.disconnected, (std::vector<int>{6, 7, 8}));
  for (int i = 0; i < 9; ++i) {
    EXPECT_EQ(r.poses[i].has_value(), i < 6) << i;
    if (i < 6) {
      EXPECT_LT((r.poses[i]->matrix() - s.truth[i].matrix()).norm(), 1e-9) << i;
    }
  }
  EXPECT_EQ(r.used_edges.size(), 6u);
  o.fixed_scan = "scan7";  // not in the largest piece: no silent choice of another frame
  EXPECT_THROW(relax(graph_of(s), o), StageError);
}

TEST(ConnectedComponents, LargestFirstTiesBySmallestNode) {
  std::vector<RelaxEdge> edges(3);
  edges[0].source = 4, edges[0].target = 5;
  edges[1].source = 1, edges[1].target = 2;
  edges[2].source = 2, edges[2].target = 3;
  const auto c = connected_components(7, edges);
  ASSERT_EQ(c.size(), 4u);
  EXPECT_EQ(c[0], (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(c[1], (std::vector<int>{4, 5}));
  EXPECT_EQ(c[2], (std::vector<int>{0}));
  EXPECT_EQ(c[3], (std::vector<int>{6}));
}

TEST(RelaxSchema, DecodesAndRejects) {
  const YAML::Node node = YAML::Load(
      "on_disconnected: largest_component\nrobust_loss: huber\nrobust_scale: 2.5\nprune_threshold: 7\n"
      "fixed_scan: bun045\nmax_iterations: 30\ninformation_sigma: auto*2\n");
  IssueList issues("project.yaml");
  const RelaxOptions o = relax_schema().decode(node, "stages.global_relaxation", &issues);
  EXPECT_TRUE(issues.empty());
  EXPECT_EQ(o.on_disconnected, OnDisconnected::kLargestComponent);
  EXPECT_EQ(o.robust_loss, RobustKernel::kHuber);
  EXPECT_EQ(o.robust_scale, 2.5);
  EXPECT_EQ(o.prune_threshold, 7);
  EXPECT_EQ(o.fixed_scan, "bun045");
  EXPECT_EQ(o.max_iterations, 30);
  EXPECT_EQ(o.information_sigma, Length::Auto(2.0));
  EXPECT_EQ(relax_schema().section(), "global_relaxation");

  IssueList bad("project.yaml");
  relax_schema().decode(YAML::Load("on_disconnected: ignore\nprune_treshold: 3\n"),
                        "stages.global_relaxation", &bad);
  ASSERT_EQ(bad.issues().size(), 2u);
  EXPECT_THROW(bad.throw_if_any(), ConfigError);
}

}  // namespace
}  // namespace s2m::relax
