// Tests of the pose graph with weakly constrained pairs and of the pose covariances: removing a
// pair's free motions from its information, a chain whose pairs all slide along x (held at the
// start, reported undetermined), a well-conditioned loop (determined), and a hand-computed
// two-scan covariance.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "pipeline/core/math.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/spanning_tree.h"
#include "stages/global_relaxation/pose_graph.h"

namespace s2m::relax {
namespace {

constexpr double kResolution = 1e-3;  // scan units per point spacing; information_sigma = auto = 1 x this

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Open3D's information over points q: sum of G^T G, G = [-[q]x | I].
Matrix6d open3d_information(const std::vector<Eigen::Vector3d>& points) {
  Matrix6d info = Matrix6d::Zero();
  for (const Eigen::Vector3d& q : points) {
    Eigen::Matrix<double, 3, 6> g;
    g << -skew(q), Eigen::Matrix3d::Identity();
    info += g.transpose() * g;
  }
  return info;
}

std::vector<Eigen::Vector3d> cube_points(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.05, 0.05);
  std::vector<Eigen::Vector3d> pts;
  for (int k = 0; k < 200; ++k) pts.emplace_back(u(rng), u(rng), u(rng));
  return pts;
}

RelaxOptions plain_options() {
  RelaxOptions o;
  o.robust_loss = RobustKernel::kNone;
  o.prune_threshold = 0;
  return o;
}

TEST(RemoveMotions, ZeroAlongTheMotionUnchangedElsewhere) {
  Matrix6d info = Matrix6d::Zero();
  info.diagonal() << 1, 2, 3, 4, 5, 6;
  Vector6d x_slide = Vector6d::Zero();
  x_slide(3) = 1;
  const Matrix6d out = remove_motions(info, {x_slide});
  Matrix6d expected = info;
  expected(3, 3) = 0;
  EXPECT_LT((out - expected).norm(), 1e-12);
  // A coupled matrix: the result annihilates the motion and keeps I-orthogonal motions' information.
  Matrix6d a = Matrix6d::Identity();
  a(0, 4) = a(4, 0) = 0.5;
  a(3, 5) = a(5, 3) = -0.3;
  Vector6d m;
  m << 0.2, 0, 0, 1, 0.1, 0;
  const Matrix6d b = remove_motions(a, {m});
  EXPECT_LT((b * m).norm(), 1e-12);
  Vector6d v;
  v << 0, 1, 0, 0, 0, 0;
  v -= m * (m.dot(a * v) / m.dot(a * m));  // I-orthogonal to m
  EXPECT_NEAR(v.dot(b * v), v.dot(a * v), 1e-12);
}

TEST(Covariance, TwoScansOneEdgeIsTheInverseInformationInThePoseFrame) {
  PoseGraph graph;
  graph.scans = {"a", "b"};
  RelaxEdge edge;
  edge.source = 1;
  edge.target = 0;
  edge.transform =
      Eigen::Translation3d(0.3, -0.2, 0.5) * Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, -1).normalized());
  edge.information.setZero();
  edge.information.diagonal() << 4, 9, 16, 25, 36, 49;
  graph.edges.push_back(edge);
  const RelaxResult r = relax(graph, plain_options());
  ASSERT_TRUE(r.uncertainty[1].computed) << r.covariance_message;
  EXPECT_FALSE(r.uncertainty[0].computed);  // the fixed scan
  // The edge weighs xi, a motion (w, tau) of b in a's frame about a's origin; the covariance is of
  // (w, d) with d the shift of b's origin: d = tau + w x t, so (w, d) = L (w, tau), L = [[I, 0], [-[t]x, I]].
  Matrix6d l = Matrix6d::Identity();
  l.bottomLeftCorner<3, 3>() = -skew(edge.transform.translation());
  const Matrix6d expected = l * edge.information.inverse() * l.transpose();
  EXPECT_LT((r.uncertainty[1].covariance - expected).norm(), 1e-9 * expected.norm())
      << r.uncertainty[1].covariance << "\nexpected\n"
      << expected;
  EXPECT_TRUE(r.uncertainty[1].determined);
  EXPECT_EQ(r.priors, 0);
}

// Marks the pair degenerate along x, as a corridor's pairs are.
void flag_free_along_x(PairResult* p) {
  p->constraint.assessed = true;
  p->constraint.degenerate = true;
  WeakDirection w;
  w.kind = "translation";
  w.direction = Eigen::Vector3d::UnitX();
  w.motion << 0, 0, 0, 1, 0, 0;
  p->constraint.weak.push_back(w);
}

// Scans 0..3 along x, 0.1 apart, each pair (i+1 -> i) measured with a slide of `slide` along x and
// flagged degenerate along x (as a corridor's pairs are); the pairs roll about x, which keeps every
// scan's x axis the world's.
std::vector<PairResult> corridor_pairs(const std::vector<std::string>& names, double slide) {
  std::vector<PairResult> pairs;
  for (int i = 0; i + 1 < 4; ++i) {
    PairResult p;
    p.source = names[i + 1];
    p.target = names[i];
    p.accepted = true;
    p.transform = Eigen::Translation3d(0.1 + slide, 0.002 * i, 0) *
                  Eigen::AngleAxisd(0.01 * i, Eigen::Vector3d::UnitX());
    p.fitness = 0.9;
    p.inliers = 200;
    p.has_information = true;
    p.information = open3d_information(cube_points(7 + i));
    flag_free_along_x(&p);
    pairs.push_back(p);
  }
  return pairs;
}

TEST(Relax, ChainWeakAlongXKeepsTheGivenPosesAlongXAndIsUndetermined) {
  const std::vector<std::string> names = {"s0", "s1", "s2", "s3"};
  const std::vector<PairResult> pairs = corridor_pairs(names, 0.05);  // each pair slid 5 cm along x
  const RelaxOptions o = plain_options();
  const PoseGraph graph = graph_from_pairs(pairs, names, o, kResolution);
  for (const RelaxEdge& e : graph.edges) {
    ASSERT_EQ(e.free_motions.size(), 1u);
    EXPECT_LT(e.information.row(3).norm(), 1e-9 * e.information.norm());
  }
  // Given poses: 0.1 apart along x (the truth), and a wrong y of 1 mm that the pairs correct.
  std::vector<Eigen::Isometry3d> given;
  for (int i = 0; i < 4; ++i) given.push_back(Eigen::Isometry3d(Eigen::Translation3d(0.1 * i, 0.001, 0)));
  const RelaxResult r = relax(graph, o, given);
  ASSERT_EQ(r.priors, 3);
  Eigen::Isometry3d chain = Eigen::Isometry3d::Identity();
  for (int i = 1; i < 4; ++i) {
    chain = chain * pairs[i - 1].transform;
    const Eigen::Vector3d t = r.poses[i]->translation();
    // Along x: the given poses, not the pairs' slides (which would put scan 3 15 cm further).
    EXPECT_NEAR(t.x(), 0.1 * i, 1e-6) << "scan " << i;
    // Across: the pairs (the chain of their transforms), not the given y.
    EXPECT_NEAR(t.y(), chain.translation().y(), 1e-6) << "scan " << i;
    // The rolls too (the given poses have none): within 1e-3 deg of the pairs' (up to 1.7 deg), the
    // prior's pull (its levers reach the scans 0.1-0.3 away, against the pairs' 5 cm overlaps).
    EXPECT_LT(rotation_angle_deg(r.poses[i]->rotation().transpose() * chain.rotation()), 1e-3);
    const PoseUncertainty& u = r.uncertainty[i];
    ASSERT_TRUE(u.computed);
    EXPECT_FALSE(u.determined) << "scan " << i;
    EXPECT_GT(std::fabs(u.translation_direction.x()), 0.999);
    EXPECT_GT(u.translation_std, 100 * graph.sigma);  // the prior's ~1000 sigma
    EXPECT_EQ(u.why.rfind("along [1.00 0.00 0.00] (translation std", 0), 0u) << u.why;
    // Across the corridor the data fix it: the y-y variance is that of a constrained scan.
    EXPECT_LT(std::sqrt(u.covariance(4, 4)), 30 * graph.sigma);
  }
  // Without given poses the start is the spanning tree (the pairs' chain): x stays there.
  const RelaxResult tree = relax(graph, o);
  EXPECT_NEAR(tree.poses[3]->translation().x(), 3 * 0.15, 1e-6);
  EXPECT_FALSE(tree.uncertainty[3].determined);
}

TEST(Relax, WellConditionedLoopIsDetermined) {
  // Six scans on a loop, every pair fully constrained: covariances at the sigma level, no prior.
  std::vector<std::string> names;
  std::vector<Eigen::Isometry3d> truth;
  for (int i = 0; i < 6; ++i) {
    names.push_back("s" + std::to_string(i));
    const double a = 2 * M_PI * i / 6;
    truth.push_back(Eigen::Translation3d(0.2 * std::cos(a), 0.2 * std::sin(a), 0) *
                    Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()));
  }
  std::vector<PairResult> pairs;
  for (int i = 0; i < 6; ++i) {
    PairResult p;
    p.source = names[(i + 1) % 6];
    p.target = names[i];
    p.accepted = true;
    p.transform = truth[i].inverse() * truth[(i + 1) % 6];
    p.fitness = 0.9;
    p.inliers = 200;
    p.has_information = true;
    p.information = open3d_information(cube_points(20 + i));
    pairs.push_back(p);
  }
  const PoseGraph graph = graph_from_pairs(pairs, names, RelaxOptions{}, kResolution);
  const RelaxResult r = relax(graph, RelaxOptions{});
  EXPECT_EQ(r.priors, 0);
  EXPECT_TRUE(r.covariance_message.empty()) << r.covariance_message;
  for (int i = 1; i < 6; ++i) {
    const PoseUncertainty& u = r.uncertainty[i];
    ASSERT_TRUE(u.computed) << i;
    EXPECT_TRUE(u.determined) << i << ": " << u.why;
    EXPECT_LT(u.translation_std, 10 * graph.sigma) << i;
    EXPECT_GT(u.translation_std, 0) << i;
    EXPECT_LT(u.rotation_std_deg * M_PI / 180 * 0.05, 10 * graph.sigma) << i;  // at the 5 cm cubes' edge
  }
  // The loop halves the variance of the scan opposite the fixed one against a chain's 3 hops.
  EXPECT_GT(r.uncertainty[3].translation_std, r.uncertainty[1].translation_std);
}

// A chain of 60 scans whose pairs (i+1 -> i and i+2 -> i) are exact, one of them also flagged
// free along x, started from given poses that drifted far (odometry over a long sequence: 0.5 deg
// and 1 cm more per scan). The fully constrained pairs alone join every scan, so no prior toward
// the drifted poses is added, and the relaxed poses are the pairs' exactly.
TEST(Relax, RedundantDegeneratePairAddsNoPriorTowardDriftedGivenPoses) {
  const int n = 60;
  std::vector<std::string> names;
  std::vector<Eigen::Isometry3d> truth, given;
  for (int i = 0; i < n; ++i) {
    names.push_back("s" + std::to_string(i));
    truth.push_back(Eigen::Translation3d(0.1 * i, 0.01 * std::sin(0.3 * i), 0) *
                    Eigen::AngleAxisd(0.02 * std::sin(0.2 * i), Eigen::Vector3d::UnitZ()));
    given.push_back(Eigen::Translation3d(0.01 * i, -0.01 * i, 0.005 * i) * truth.back() *
                    Eigen::AngleAxisd(0.5 * i * M_PI / 180, Eigen::Vector3d(0.3, 0.4, 1).normalized()));
  }
  std::vector<PairResult> pairs;
  for (int i = 0; i < n; ++i) {
    for (int step : {1, 2}) {
      if (i + step >= n) continue;
      PairResult p;
      p.source = names[i + step];
      p.target = names[i];
      p.accepted = true;
      p.transform = truth[i].inverse() * truth[i + step];
      p.fitness = 0.9;
      p.inliers = 200;
      p.has_information = true;
      p.information = open3d_information(cube_points(100 + 2 * i + step));
      if (i == 30 && step == 1) flag_free_along_x(&p);
      pairs.push_back(p);
    }
  }
  const PoseGraph graph = graph_from_pairs(pairs, names, RelaxOptions{}, kResolution);
  size_t free_edges = 0;
  for (const RelaxEdge& e : graph.edges) free_edges += e.free_motions.empty() ? 0 : 1;
  ASSERT_EQ(free_edges, 1u);
  const RelaxResult r = relax(graph, RelaxOptions{}, given);
  EXPECT_EQ(r.priors, 0);
  double worst_deg = 0, worst_t = 0;
  for (int i = 1; i < n; ++i) {
    ASSERT_TRUE(r.poses[i].has_value());
    const Eigen::Isometry3d e = truth[i].inverse() * *r.poses[i];
    worst_deg = std::max(worst_deg, Eigen::AngleAxisd(e.rotation()).angle() * 180 / M_PI);
    worst_t = std::max(worst_t, e.translation().norm());
  }
  EXPECT_LT(worst_deg, 1e-6);
  EXPECT_LT(worst_t, 1e-8);
}

}  // namespace
}  // namespace s2m::relax
