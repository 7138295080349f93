// FPFH: pair features -> SPFH per support point -> distance-weighted FPFH per query point.
#include "stages/initial_alignment/fpfh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <flann/flann.hpp>

#include "pipeline/core/math.h"
#include "pipeline/core/parallel.h"

namespace s2m::align {

namespace {

// Exact radius search without sorting the results (sorting triples the cost at ~300 neighbours;
// the histograms do not care about order, and FLANN's traversal order is deterministic).
class RadiusIndex {
 public:
  explicit RadiusIndex(const std::vector<Eigen::Vector3f>& points)
      : index_(flann::Matrix<float>(const_cast<float*>(points.front().data()), points.size(), 3),
               flann::KDTreeSingleIndexParams(15)) {
    index_.buildIndex();
  }
  void search(const Eigen::Vector3f& query, float radius_squared, std::vector<int>* indices,
              std::vector<float>* squared_distances) const {
    // FLANN's search is const in effect; its API is not.
    auto& index = const_cast<flann::Index<flann::L2_Simple<float>>&>(index_);
    flann::Matrix<float> q(const_cast<float*>(query.data()), 1, 3);
    std::vector<std::vector<int>> idx(1);
    std::vector<std::vector<float>> d2(1);
    index.radiusSearch(q, idx, d2, radius_squared,
                       flann::SearchParams(flann::FLANN_CHECKS_UNLIMITED, 0.0f, false));
    *indices = std::move(idx[0]);
    *squared_distances = std::move(d2[0]);
  }

 private:
  flann::Index<flann::L2_Simple<float>> index_;
};

int bin_of(double value, double lo, double hi) {
  const int b = static_cast<int>(std::floor((value - lo) / (hi - lo) * kFpfhBins));
  return std::clamp(b, 0, kFpfhBins - 1);
}

// Scales each of the three angle histograms of `h` to sum 100 (left zero when empty).
void normalize_per_angle(std::array<double, kFpfhDims>& h) {
  for (int a = 0; a < 3; ++a) {
    double sum = 0;
    for (int b = 0; b < kFpfhBins; ++b) sum += h[a * kFpfhBins + b];
    if (sum <= 0) continue;
    for (int b = 0; b < kFpfhBins; ++b) h[a * kFpfhBins + b] *= 100.0 / sum;
  }
}

}  // namespace

PairFeature pair_feature(const Eigen::Vector3f& p1, const Eigen::Vector3f& n1, const Eigen::Vector3f& p2,
                         const Eigen::Vector3f& n2) {
  PairFeature f;
  Eigen::Vector3d d = (p2 - p1).cast<double>();
  f.distance = d.norm();
  if (!(f.distance > 0)) return f;
  d /= f.distance;
  Eigen::Vector3d ns = n1.cast<double>();
  Eigen::Vector3d nt = n2.cast<double>();
  // The smaller angle between normal and line is the larger |cos|; the source takes that role.
  if (std::abs(ns.dot(d)) < std::abs(nt.dot(d))) {
    std::swap(ns, nt);
    d = -d;
  }
  Eigen::Vector3d v = d.cross(ns);
  const double vn = v.norm();
  if (!(vn > 1e-12)) return f;
  v /= vn;
  const Eigen::Vector3d w = ns.cross(v);
  f.alpha = v.dot(nt);
  f.phi = ns.dot(d);
  f.theta = std::atan2(w.dot(nt), ns.dot(nt));
  f.valid = true;
  return f;
}

bool fpfh_valid(const FpfhDescriptor& descriptor) {
  for (float v : descriptor)
    if (v != 0.0f) return true;
  return false;
}

double fpfh_distance(const FpfhDescriptor& a, const FpfhDescriptor& b) {
  double s = 0;
  for (int i = 0; i < kFpfhDims; ++i) s += static_cast<double>(a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s);
}

std::vector<FpfhDescriptor> compute_fpfh(const std::vector<Eigen::Vector3f>& points,
                                         const std::vector<Eigen::Vector3f>& normals,
                                         const std::vector<int>& queries, double radius, int threads,
                                         int min_neighbors) {
  const int nt = omp_threads(threads);
  const size_t n = points.size();
  std::vector<FpfhDescriptor> out(queries.size());
  for (auto& d : out) d.fill(0.0f);
  if (n == 0 || queries.empty()) return out;
  const RadiusIndex index(points);
  const float r2 = static_cast<float>(radius * radius);

  // Neighbourhoods of the queries, and which support points need an SPFH (the queries and their
  // neighbours).
  std::vector<std::vector<int>> q_idx(queries.size());
  std::vector<std::vector<float>> q_d2(queries.size());
#pragma omp parallel for schedule(dynamic, 64) num_threads(nt)
  for (long q = 0; q < static_cast<long>(queries.size()); ++q)
    index.search(points[queries[q]], r2, &q_idx[q], &q_d2[q]);

  std::vector<int> slot(n, -1);
  std::vector<int> query_of(n, -1);  // a query's neighbourhood is reused for its own SPFH
  for (size_t q = 0; q < queries.size(); ++q) {
    slot[queries[q]] = 0;
    query_of[queries[q]] = static_cast<int>(q);
    for (int j : q_idx[q]) slot[j] = 0;
  }
  std::vector<int> needed;
  for (size_t i = 0; i < n; ++i)
    if (slot[i] == 0) {
      slot[i] = static_cast<int>(needed.size());
      needed.push_back(static_cast<int>(i));
    }

  std::vector<std::array<double, kFpfhDims>> spfh(needed.size());
#pragma omp parallel num_threads(nt)
  {
    std::vector<int> own_idx;
    std::vector<float> own_d2;
#pragma omp for schedule(dynamic, 64)
    for (long s = 0; s < static_cast<long>(needed.size()); ++s) {
      const int i = needed[s];
      const std::vector<int>* idx = &own_idx;
      if (query_of[i] >= 0) {
        idx = &q_idx[query_of[i]];
      } else {
        index.search(points[i], r2, &own_idx, &own_d2);
      }
      std::array<double, kFpfhDims>& h = spfh[s];
      h.fill(0.0);
      for (int j : *idx) {
        if (j == i) continue;
        const PairFeature f = pair_feature(points[i], normals[i], points[j], normals[j]);
        if (!f.valid) continue;
        h[bin_of(f.theta, -kPi, kPi)] += 1.0;
        h[kFpfhBins + bin_of(f.alpha, -1.0, 1.0)] += 1.0;
        h[2 * kFpfhBins + bin_of(f.phi, -1.0, 1.0)] += 1.0;
      }
      normalize_per_angle(h);
    }
  }

#pragma omp parallel for schedule(dynamic, 64) num_threads(nt)
  for (long q = 0; q < static_cast<long>(queries.size()); ++q) {
    const int i = queries[q];
    std::array<double, kFpfhDims> weighted{};
    int others = 0;
    for (size_t k = 0; k < q_idx[q].size(); ++k) {
      const int j = q_idx[q][k];
      const double dist = std::sqrt(static_cast<double>(q_d2[q][k]));
      if (j == i || !(dist > 0)) continue;
      ++others;
      const std::array<double, kFpfhDims>& hj = spfh[slot[j]];
      for (int b = 0; b < kFpfhDims; ++b) weighted[b] += hj[b] / dist;
    }
    if (others < min_neighbors) continue;
    normalize_per_angle(weighted);
    const std::array<double, kFpfhDims>& hi = spfh[slot[i]];
    for (int b = 0; b < kFpfhDims; ++b) out[q][b] = static_cast<float>(hi[b] + weighted[b]);
  }
  return out;
}

}  // namespace s2m::align
