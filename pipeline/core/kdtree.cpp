#include "pipeline/core/kdtree.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <flann/flann.hpp>
#include <limits>

namespace s2m {

struct KdTree::Impl {
  using Index = flann::Index<flann::L2_Simple<float>>;
  std::unique_ptr<Index> index;
};

namespace {
int resolve_threads(int threads) { return threads > 0 ? threads : omp_get_max_threads(); }
}  // namespace

KdTree::KdTree(const std::vector<Eigen::Vector3f>& points) : impl_(new Impl), size_(points.size()) {
  if (points.empty()) return;
  // FLANN's matrix type wants a mutable pointer; the index does not write through it.
  flann::Matrix<float> data(const_cast<float*>(points.front().data()), points.size(), 3);
  impl_->index = std::make_unique<Impl::Index>(data, flann::KDTreeSingleIndexParams(12));
  impl_->index->buildIndex();
}

KdTree::~KdTree() = default;

void KdTree::knn(const Eigen::Vector3f* queries, size_t count, int k, std::vector<int>* indices,
                 std::vector<float>* squared_distances, int threads) const {
  indices->assign(count * static_cast<size_t>(k), -1);
  squared_distances->assign(count * static_cast<size_t>(k), std::numeric_limits<float>::infinity());
  if (count == 0 || size_ == 0 || k <= 0) return;
  const int kk = static_cast<int>(std::min<size_t>(static_cast<size_t>(k), size_));
  std::vector<int> idx(count * kk);
  std::vector<float> dst(count * kk);
  flann::Matrix<float> q(const_cast<float*>(queries->data()), count, 3);
  flann::Matrix<int> mi(idx.data(), count, kk);
  flann::Matrix<float> md(dst.data(), count, kk);
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
  params.cores = resolve_threads(threads);
  impl_->index->knnSearch(q, mi, md, kk, params);
  for (size_t i = 0; i < count; ++i) {
    std::copy_n(&idx[i * kk], kk, &(*indices)[i * k]);
    std::copy_n(&dst[i * kk], kk, &(*squared_distances)[i * k]);
  }
}

int KdTree::nearest(const Eigen::Vector3f& query, float* squared_distance) const {
  std::vector<int> idx;
  std::vector<float> dst;
  knn(&query, 1, 1, &idx, &dst, 1);
  if (squared_distance) *squared_distance = dst[0];
  return idx[0];
}

void KdTree::radius(const Eigen::Vector3f& query, float radius, std::vector<int>* indices,
                    std::vector<float>* squared_distances) const {
  indices->clear();
  squared_distances->clear();
  if (size_ == 0) return;
  std::vector<std::vector<int>> idx;
  std::vector<std::vector<float>> dst;
  flann::Matrix<float> q(const_cast<float*>(query.data()), 1, 3);
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
  impl_->index->radiusSearch(q, idx, dst, radius * radius, params);
  *indices = std::move(idx[0]);
  *squared_distances = std::move(dst[0]);
}

double share_within(const std::vector<Eigen::Vector3f>& points, const Eigen::Isometry3d& transform,
                    const KdTree& tree, double distance, int threads) {
  if (points.empty()) return 0.0;
  std::vector<Eigen::Vector3f> moved(points.size());
  const Eigen::Isometry3f t = transform.cast<float>();
  for (size_t i = 0; i < points.size(); ++i) moved[i] = t * points[i];
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn(moved.data(), moved.size(), 1, &idx, &d2, threads);
  const float limit = static_cast<float>(distance * distance);
  const size_t inside = std::count_if(d2.begin(), d2.end(), [&](float d) { return d <= limit; });
  return static_cast<double>(inside) / static_cast<double>(points.size());
}

double median_spacing(const std::vector<Eigen::Vector3f>& points, size_t max_samples, int threads) {
  if (points.size() < 2) return 0.0;
  const size_t n = points.size();
  const size_t m = (max_samples == 0 || max_samples >= n) ? n : max_samples;
  std::vector<Eigen::Vector3f> queries(m);
  for (size_t i = 0; i < m; ++i) queries[i] = points[(i * n) / m];
  KdTree tree(points);
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn(queries.data(), m, 2, &idx, &d2, threads);
  std::vector<double> d;
  d.reserve(m);
  for (size_t i = 0; i < m; ++i) {
    // The first neighbour is the query itself; a duplicate point gives 0, which is real spacing.
    const float s = d2[i * 2 + 1];
    if (std::isfinite(s)) d.push_back(std::sqrt(static_cast<double>(s)));
  }
  if (d.empty()) return 0.0;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2];
}

}  // namespace s2m
