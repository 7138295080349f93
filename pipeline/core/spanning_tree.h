// Poses from pair results: a maximum-weight spanning tree of the accepted pairs, rooted at a
// fixed scan, composes each scan's pose through its best chain of pairs (one bad link cannot
// misplace scans that have a better path), and the relative-pose errors used in evaluation.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/core/pairs.h"

namespace s2m {

// An edge of the pair graph: transform maps points of scan `source` into scan `target`'s frame.
struct PoseEdge {
  int source = 0;
  int target = 0;
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  double weight = 0;  // larger = more trusted
};

// Edges of the accepted pairs, with scan indices from `names`; weight = fitness x inliers.
// Pairs naming unknown scans are skipped.
std::vector<PoseEdge> edges_from_pairs(const std::vector<PairResult>& pairs, const std::vector<std::string>& names);

struct SpanningTree {
  std::vector<std::optional<Eigen::Isometry3d>> poses;  // scan -> frame of the root; empty when unreachable
  std::vector<int> parent;                              // -1 for the root and unreachable scans
  std::vector<int> used_edges;                          // indices into the edge list
};

// Maximum-weight spanning tree (Prim, ties broken by edge order) from `root`; deterministic.
SpanningTree spanning_tree_poses(int scan_count, const std::vector<PoseEdge>& edges, int root = 0);

}  // namespace s2m
