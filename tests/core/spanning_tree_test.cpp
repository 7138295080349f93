// The spanning-tree start: poses composed through the heaviest edges, bad light edges ignored.
#include "pipeline/core/spanning_tree.h"

#include <gtest/gtest.h>

#include <random>

namespace s2m {
namespace {

Eigen::Isometry3d random_pose(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
  return Eigen::Translation3d(u(rng), u(rng), u(rng)) * Eigen::AngleAxisd(2.5 * u(rng), axis);
}

// Edge i -> j from true poses (scan -> world): T = P_j^-1 P_i.
PoseEdge edge(const std::vector<Eigen::Isometry3d>& truth, int i, int j, double w) {
  return PoseEdge{i, j, truth[j].inverse() * truth[i], w};
}

TEST(PoseGraph, SpanningTreeRecoversPosesRelativeToRoot) {
  std::mt19937_64 rng(7);
  std::vector<Eigen::Isometry3d> truth;
  for (int i = 0; i < 5; ++i) truth.push_back(random_pose(rng));
  std::vector<PoseEdge> edges = {edge(truth, 1, 0, 5), edge(truth, 2, 1, 4), edge(truth, 3, 2, 3),
                                 edge(truth, 4, 0, 2)};
  // A wrong but light loop edge must not be used.
  PoseEdge bad = edge(truth, 3, 0, 0.5);
  bad.transform = bad.transform * Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ());
  edges.push_back(bad);
  const SpanningTree tree = spanning_tree_poses(5, edges, 0);
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(tree.poses[i].has_value()) << i;
    const Eigen::Isometry3d expected = truth[0].inverse() * truth[i];
    EXPECT_LT((tree.poses[i]->matrix() - expected.matrix()).norm(), 1e-12) << i;
  }
  EXPECT_EQ(tree.used_edges.size(), 4u);
  EXPECT_EQ(std::count(tree.used_edges.begin(), tree.used_edges.end(), 4), 0);
  EXPECT_EQ(tree.parent[3], 2);
}

TEST(PoseGraph, UnreachableScansHaveNoPose) {
  std::mt19937_64 rng(3);
  std::vector<Eigen::Isometry3d> truth;
  for (int i = 0; i < 4; ++i) truth.push_back(random_pose(rng));
  const SpanningTree tree = spanning_tree_poses(4, {edge(truth, 0, 1, 1), edge(truth, 2, 3, 1)}, 0);
  EXPECT_TRUE(tree.poses[1].has_value());
  EXPECT_FALSE(tree.poses[2].has_value());
  EXPECT_FALSE(tree.poses[3].has_value());
}

TEST(PoseGraph, EdgesFromPairsUseAcceptedPairsOnly) {
  PairResult a;
  a.source = "b";
  a.target = "a";
  a.accepted = true;
  a.fitness = 0.5;
  a.inliers = 100;
  PairResult r = a;
  r.accepted = false;
  PairResult unknown = a;
  unknown.source = "zzz";
  const auto edges = edges_from_pairs({a, r, unknown}, {"a", "b"});
  ASSERT_EQ(edges.size(), 1u);
  EXPECT_EQ(edges[0].source, 1);
  EXPECT_EQ(edges[0].target, 0);
  EXPECT_DOUBLE_EQ(edges[0].weight, 50.0);
}

}  // namespace
}  // namespace s2m
