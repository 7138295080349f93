#include "pipeline/core/spanning_tree.h"

#include <algorithm>
#include <cmath>

namespace s2m {

std::vector<PoseEdge> edges_from_pairs(const std::vector<PairResult>& pairs, const std::vector<std::string>& names) {
  std::vector<PoseEdge> edges;
  const auto index = [&](const std::string& n) {
    const auto it = std::find(names.begin(), names.end(), n);
    return it == names.end() ? -1 : static_cast<int>(it - names.begin());
  };
  for (const PairResult& p : pairs) {
    if (!p.accepted) continue;
    const int s = index(p.source);
    const int t = index(p.target);
    if (s < 0 || t < 0 || s == t) continue;
    edges.push_back(PoseEdge{s, t, p.transform, p.fitness * static_cast<double>(std::max<size_t>(p.inliers, 1))});
  }
  return edges;
}

SpanningTree spanning_tree_poses(int scan_count, const std::vector<PoseEdge>& edges, int root) {
  SpanningTree tree;
  tree.poses.assign(scan_count, std::nullopt);
  tree.parent.assign(scan_count, -1);
  if (root < 0 || root >= scan_count) return tree;
  tree.poses[root] = Eigen::Isometry3d::Identity();
  // Prim's algorithm over a small graph: repeatedly take the heaviest edge leaving the tree.
  while (true) {
    int best = -1;
    for (size_t e = 0; e < edges.size(); ++e) {
      const bool s_in = tree.poses[edges[e].source].has_value();
      const bool t_in = tree.poses[edges[e].target].has_value();
      if (s_in == t_in) continue;
      if (best < 0 || edges[e].weight > edges[best].weight) best = static_cast<int>(e);
    }
    if (best < 0) break;
    const PoseEdge& e = edges[best];
    // transform: source frame -> target frame. Pose of a scan = its frame -> root frame.
    if (tree.poses[e.target]) {
      tree.poses[e.source] = *tree.poses[e.target] * e.transform;
      tree.parent[e.source] = e.target;
    } else {
      tree.poses[e.target] = *tree.poses[e.source] * e.transform.inverse();
      tree.parent[e.target] = e.source;
    }
    tree.used_edges.push_back(best);
  }
  return tree;
}

}  // namespace s2m
