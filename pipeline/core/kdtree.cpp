#include "pipeline/core/kdtree.h"

#include <algorithm>
#include <cmath>
#include <flann/flann.hpp>
#include <limits>

#include "pipeline/core/parallel.h"
#include "pipeline/core/robust_stats.h"

namespace s2m {

struct KdTree::Impl {
  // The index itself, not flann::Index: its findNeighbors() lets the batch loop below choose the
  // result set (plain k-NN or bounded) and the schedule, and writes into the caller's arrays.
  using Index = flann::KDTreeSingleIndex<flann::L2_Simple<float>>;
  std::unique_ptr<Index> index;
};

namespace {

// Queries per dynamically scheduled chunk: large enough to amortise the scheduling, small
// enough that a thread slowed by a busy core takes fewer chunks instead of stalling the batch.
constexpr int kChunk = 256;

// The k nearest within a bound: KNNSimpleResultSet's sorted insertion, its slots starting at the
// bound instead of +inf. FLANN's own KNNRadiusResultSet keeps a heap, which cost ICP's k = 1
// searches ~10 % of their time in heap upkeep (perf, bunny pair).
class BoundedKnnSet : public flann::ResultSet<float> {
 public:
  BoundedKnnSet(size_t k, float bound) : bound_(bound), dist_(k), index_(k) { clear(); }
  void clear() {
    count_ = 0;
    std::fill(dist_.begin(), dist_.end(), bound_);
  }
  size_t size() const { return count_; }
  bool full() const override { return count_ == dist_.size(); }
  float worstDist() const override { return dist_.back(); }
  void addPoint(float dist, size_t index) override {
    if (dist >= dist_.back()) return;
    if (count_ < dist_.size()) ++count_;
    size_t i = count_ - 1;
    for (; i > 0 && dist_[i - 1] > dist; --i) {
      dist_[i] = dist_[i - 1];
      index_[i] = index_[i - 1];
    }
    dist_[i] = dist;
    index_[i] = index;
  }
  void copy(size_t* indices, float* dists, size_t n, bool /*sorted: always*/) const {
    std::copy_n(index_.begin(), n, indices);
    std::copy_n(dist_.begin(), n, dists);
  }

 private:
  float bound_;
  size_t count_ = 0;
  std::vector<float> dist_;
  std::vector<size_t> index_;
};

// Runs the search for every query with a result set of the given kind and writes its k sorted
// neighbours into row i of the outputs (sized count x k), -1 / +inf past the last one found. Rows
// are written whole, so reused output buffers need no clearing first.
template <class MakeSet>
void batch_search(const flann::KDTreeSingleIndex<flann::L2_Simple<float>>& index, const Eigen::Vector3f* queries,
                  size_t count, int k, int threads, MakeSet make_set, std::vector<int>* indices,
                  std::vector<float>* squared_distances) {
  const flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
  const long n = static_cast<long>(count);
#pragma omp parallel num_threads(omp_threads(threads)) if (n > kChunk)
  {
    auto set = make_set();
    std::vector<size_t> idx(static_cast<size_t>(k));
    std::vector<float> dst(static_cast<size_t>(k));
#pragma omp for schedule(dynamic, kChunk)
    for (long i = 0; i < n; ++i) {
      set.clear();
      index.findNeighbors(set, queries[i].data(), params);
      const size_t found = std::min(set.size(), static_cast<size_t>(k));
      if (found > 0) set.copy(idx.data(), dst.data(), found, true);
      int* out_i = &(*indices)[static_cast<size_t>(i) * k];
      float* out_d = &(*squared_distances)[static_cast<size_t>(i) * k];
      for (size_t j = 0; j < found; ++j) {
        out_i[j] = static_cast<int>(idx[j]);
        out_d[j] = dst[j];
      }
      for (size_t j = found; j < static_cast<size_t>(k); ++j) {
        out_i[j] = -1;
        out_d[j] = std::numeric_limits<float>::infinity();
      }
    }
  }
}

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
  if (count == 0 || size_ == 0 || k <= 0) {
    indices->assign(count * static_cast<size_t>(std::max(k, 0)), -1);
    squared_distances->assign(count * static_cast<size_t>(std::max(k, 0)), std::numeric_limits<float>::infinity());
    return;
  }
  indices->resize(count * static_cast<size_t>(k));
  squared_distances->resize(count * static_cast<size_t>(k));
  const size_t kk = std::min<size_t>(static_cast<size_t>(k), size_);
  batch_search(
      *impl_->index, queries, count, k, threads, [kk] { return flann::KNNSimpleResultSet<float>(kk); }, indices,
      squared_distances);
}

void KdTree::knn_within(const Eigen::Vector3f* queries, size_t count, int k, float max_distance,
                        std::vector<int>* indices, std::vector<float>* squared_distances, int threads) const {
  if (count == 0 || size_ == 0 || k <= 0 || !(max_distance >= 0)) {
    indices->assign(count * static_cast<size_t>(std::max(k, 0)), -1);
    squared_distances->assign(count * static_cast<size_t>(std::max(k, 0)), std::numeric_limits<float>::infinity());
    return;
  }
  indices->resize(count * static_cast<size_t>(k));
  squared_distances->resize(count * static_cast<size_t>(k));
  const size_t kk = std::min<size_t>(static_cast<size_t>(k), size_);
  // FLANN keeps a neighbour only when strictly closer than the bound: nudge it up one ulp so a
  // point at exactly max_distance counts, as documented.
  const float bound = std::nextafter(max_distance * max_distance, std::numeric_limits<float>::infinity());
  batch_search(
      *impl_->index, queries, count, k, threads, [kk, bound] { return BoundedKnnSet(kk, bound); }, indices,
      squared_distances);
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
  tree.knn_within(moved.data(), moved.size(), 1, static_cast<float>(distance), &idx, &d2, threads);
  const size_t inside = std::count_if(idx.begin(), idx.end(), [](int i) { return i >= 0; });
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
  return upper_median(d);
}


SurfaceSpacing surface_spacing(const std::vector<Eigen::Vector3f>& points, size_t max_samples, int threads) {
  SurfaceSpacing out;
  if (points.size() < 2) return out;
  const size_t n = points.size();
  const size_t m = (max_samples == 0 || max_samples >= n) ? n : max_samples;
  std::vector<Eigen::Vector3f> queries(m);
  for (size_t i = 0; i < m; ++i) queries[i] = points[(i * n) / m];
  KdTree tree(points);
  constexpr double kCos45 = 0.7071067811865476;
  // The first neighbour at a positive distance sets the line; the first one after it more than 45
  // degrees off that line is the across neighbour. -1: none among the k listed; 0: none at all.
  const auto across_of = [&](const Eigen::Vector3f& query, const int* id, int k) -> double {
    Eigen::Vector3d u = Eigen::Vector3d::Zero();
    for (int j = 1; j < k; ++j) {
      if (id[j] < 0) return 0;  // the cloud has no more points
      const Eigen::Vector3d v = (points[id[j]] - query).cast<double>();
      const double len = v.norm();
      if (len <= 0) continue;  // duplicates say nothing about the line
      if (u.isZero()) {
        u = v / len;
        continue;
      }
      if (std::fabs(u.dot(v) / len) < kCos45) return len;
    }
    return -1;
  };
  // A few neighbours settle most points of a dense scan; only the rest (scan lines, LiDAR rings)
  // are searched again with kSpacingNeighbors. The nearest few come out the same, in the same
  // order, either way (ties keep the order the tree meets them), so this is the full search's result.
  constexpr int kFirst = 9;                 // the query itself and 8 neighbours
  const int k_all = kSpacingNeighbors + 1;  // the first hit is the query itself
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn(queries.data(), m, kFirst, &idx, &d2, threads);
  std::vector<double> along, across;
  along.reserve(m);
  across.reserve(m);
  std::vector<Eigen::Vector3f> again;
  for (size_t q = 0; q < m; ++q) {
    const int* id = &idx[q * kFirst];
    const float* dd = &d2[q * kFirst];
    if (id[1] < 0 || !std::isfinite(dd[1])) continue;
    along.push_back(std::sqrt(static_cast<double>(dd[1])));
    const double a = across_of(queries[q], id, kFirst);
    if (a > 0) across.push_back(a);
    if (a < 0) again.push_back(queries[q]);
  }
  if (!again.empty()) {
    tree.knn(again.data(), again.size(), k_all, &idx, &d2, threads);
    for (size_t q = 0; q < again.size(); ++q) {
      const double a = across_of(again[q], &idx[q * k_all], k_all);
      if (a > 0) across.push_back(a);
    }
  }
  out.along = upper_median(along);
  out.across = upper_median(across);
  return out;
}

}  // namespace s2m
