#include "pipeline/core/overlap.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "pipeline/core/errors.h"

namespace s2m {

OverlapSpread overlap_spread(const PointCloud& source, const PointCloud& target, const KdTree& tree,
                             const Eigen::Isometry3d& transform, double max_distance, double max_normal_angle_deg,
                             int threads) {
  if (!source.has_normals() || !target.has_normals())
    throw StageError("overlap_spread", "both clouds need normals");
  if (tree.size() != target.size()) throw StageError("overlap_spread", "the KD-tree does not index the target");
  OverlapSpread out;
  if (source.size() == 0 || target.size() == 0) return out;
  const Eigen::Isometry3f x = transform.cast<float>();
  std::vector<Eigen::Vector3f> moved(source.size());
  for (size_t i = 0; i < source.size(); ++i) moved[i] = x * source.points[i];
  std::vector<int> nn;
  std::vector<float> d2;
  tree.knn_within(moved.data(), moved.size(), 1, static_cast<float>(max_distance), &nn, &d2, threads);
  const float min_cos = static_cast<float>(std::cos(max_normal_angle_deg * M_PI / 180.0));
  std::vector<double> d;
  d.reserve(source.size());
  for (size_t i = 0; i < moved.size(); ++i) {
    const int j = nn[i];
    if (j < 0) continue;
    if ((x.linear() * source.normals[i]).dot(target.normals[j]) < min_cos) continue;
    d.push_back(std::fabs(static_cast<double>(target.normals[j].dot(moved[i] - target.points[j]))));
  }
  out.pairs = d.size();
  if (d.empty()) return out;
  const auto mid = d.begin() + d.size() / 2;
  std::nth_element(d.begin(), mid, d.end());
  out.spread = 1.4826 * *mid;
  return out;
}

}  // namespace s2m
