// Exact nearest-neighbour search over a cloud's points (FLANN single KD-tree), built once and
// queried in batches: per-call overhead, not the tree, dominates single queries. Batches are
// split over threads in small dynamic chunks, so a thread that shares its core with another
// process does not hold the others up.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <vector>

namespace s2m {

class KdTree {
 public:
  // The points must outlive the tree (it indexes them in place, no copy).
  explicit KdTree(const std::vector<Eigen::Vector3f>& points);
  ~KdTree();
  KdTree(const KdTree&) = delete;
  KdTree& operator=(const KdTree&) = delete;

  size_t size() const { return size_; }

  // k nearest neighbours of each query, row-major: indices[q * k + j], squared distances likewise,
  // nearest first. Missing neighbours (k > size) are -1 / +inf. Parallel over queries with
  // `threads` (0 = all); exact, so the result does not depend on the thread count.
  void knn(const Eigen::Vector3f* queries, size_t count, int k, std::vector<int>* indices,
           std::vector<float>* squared_distances, int threads = 1) const;

  // The same, but only neighbours within `max_distance` (inclusive) count: the search prunes
  // every branch beyond it, so a query far from the cloud costs about as little as one near it
  // (an unbounded exact search backtracks through much of the tree for such queries; ICP and
  // hypothesis checks from a poor pose are full of them). Missing neighbours are -1 / +inf.
  void knn_within(const Eigen::Vector3f* queries, size_t count, int k, float max_distance,
                  std::vector<int>* indices, std::vector<float>* squared_distances, int threads = 1) const;

  // Single-query conveniences (slower per query; for tests and small jobs).
  int nearest(const Eigen::Vector3f& query, float* squared_distance = nullptr) const;

  // All neighbours within radius of one query, nearest first.
  void radius(const Eigen::Vector3f& query, float radius, std::vector<int>* indices,
              std::vector<float>* squared_distances) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  size_t size_ = 0;
};

// Share of `points`, moved by `transform`, whose nearest neighbour in `tree` is within `distance`
// (0 for no points): the overlap of one scan with another under a candidate pose.
double share_within(const std::vector<Eigen::Vector3f>& points, const Eigen::Isometry3d& transform,
                    const KdTree& tree, double distance, int threads = 1);

// Median distance from each point to its nearest other point; the project's unit of "auto"
// lengths. Uses at most `max_samples` evenly spaced points (0 = all). 0 for fewer than 2 points.
double median_spacing(const std::vector<Eigen::Vector3f>& points, size_t max_samples = 20000, int threads = 1);

// How a scan samples its surface, in two directions. `along` is the median distance to the nearest
// other point (median_spacing); `across` the median distance to the nearest point that lies off
// the line through the first one (more than 45 degrees from it, either way), searched among the
// kSpacingNeighbors nearest. On an isotropic sampling across is about 1-1.6 x along; on scan lines
// or LiDAR rings it is the spacing between lines, many times along. Points whose neighbours all
// lie on one line do not count in `across` (0 when none has an off-line neighbour).
constexpr int kSpacingNeighbors = 64;
struct SurfaceSpacing {
  double along = 0;
  double across = 0;
};
SurfaceSpacing surface_spacing(const std::vector<Eigen::Vector3f>& points, size_t max_samples = 20000,
                               int threads = 1);

}  // namespace s2m
