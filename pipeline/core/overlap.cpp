#include "pipeline/core/overlap.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "pipeline/core/errors.h"
#include "pipeline/core/math.h"
#include "pipeline/core/robust_stats.h"

namespace s2m {

std::vector<double> overlap_plane_distances(const PointCloud& source, const PointCloud& target, const KdTree& tree,
                                            const Eigen::Isometry3d& transform, double max_distance, double min_cos,
                                            const std::vector<uint8_t>& target_excluded, int threads) {
  if (!source.has_normals() || !target.has_normals())
    throw StageError("overlap_plane_distances", "both clouds need normals");
  if (tree.size() != target.size()) throw StageError("overlap_plane_distances", "the KD-tree does not index the target");
  std::vector<double> d;
  if (source.size() == 0 || target.size() == 0) return d;
  const Eigen::Isometry3f x = transform.cast<float>();
  std::vector<Eigen::Vector3f> moved(source.size());
  for (size_t i = 0; i < source.size(); ++i) moved[i] = x * source.points[i];
  std::vector<int> nn;
  std::vector<float> d2;
  tree.knn_within(moved.data(), moved.size(), 1, static_cast<float>(max_distance), &nn, &d2, threads);
  const Eigen::Matrix3f r = x.linear();
  d.reserve(source.size());
  for (size_t i = 0; i < moved.size(); ++i) {
    const int j = nn[i];
    if (j < 0 || (!target_excluded.empty() && target_excluded[j])) continue;
    if ((r * source.normals[i]).dot(target.normals[j]) < min_cos) continue;
    d.push_back(target.normals[j].cast<double>().dot((moved[i] - target.points[j]).cast<double>()));
  }
  return d;
}

OverlapSpread overlap_spread(const PointCloud& source, const PointCloud& target, const KdTree& tree,
                             const Eigen::Isometry3d& transform, double max_distance, double max_normal_angle_deg,
                             int threads) {
  std::vector<double> d = overlap_plane_distances(source, target, tree, transform, max_distance,
                                                  std::cos(max_normal_angle_deg * kPi / 180.0), {}, threads);
  OverlapSpread out;
  out.pairs = d.size();
  if (d.empty()) return out;
  for (double& v : d) v = std::fabs(v);
  out.spread = kMadToSigma * upper_median(d);
  return out;
}

double self_plane_noise(const PointCloud& cloud, const KdTree& tree, const std::vector<Eigen::Vector3f>& queries,
                        int threads) {
  if (cloud.size() < 3 || queries.empty() || !cloud.has_normals()) return 0;
  const int k = kNoiseNeighbors + 1;  // the first hit is the query itself
  std::vector<int> idx;
  std::vector<float> d2;
  constexpr double kCos45 = 0.7071067811865476;
  std::vector<double> residual;
  residual.reserve(queries.size());
  // Neighbour lists in batches of queries, so a scan of tens of millions of points does not hold
  // them all at once.
  constexpr size_t kBatch = size_t{1} << 18;
  for (size_t first = 0; first < queries.size(); first += kBatch) {
    const size_t count = std::min(kBatch, queries.size() - first);
    tree.knn(queries.data() + first, count, k, &idx, &d2, threads);
    for (size_t b = 0; b < count; ++b) {
      const size_t q = first + b;
      const int* id = &idx[b * k];
      if (id[0] < 0) continue;
      // Directions are compared in the query's tangent plane (hit 0 is the query itself), so the
      // noise along the normal does not sway which neighbour counts as off the line.
      const Eigen::Vector3d n0 = cloud.normals[id[0]].cast<double>();
      Eigen::Vector3d line = Eigen::Vector3d::Zero();
      for (int j = 1; j < k && id[j] >= 0; ++j) {
        const Eigen::Vector3d v = (queries[q] - cloud.points[id[j]]).cast<double>();
        const Eigen::Vector3d tangent = v - v.dot(n0) * n0;
        const double len = tangent.norm();
        if (len <= 0) continue;
        if (line.isZero()) {
          line = tangent / len;
        } else if (std::fabs(line.dot(tangent) / len) < kCos45) {
          residual.push_back(std::fabs(cloud.normals[id[j]].cast<double>().dot(v)));
          break;
        }
      }
    }
  }
  if (residual.empty()) return 0;
  return kMadToSigma * upper_median(residual);
}

}  // namespace s2m
