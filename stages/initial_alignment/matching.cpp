// Descriptor matching over FLANN's single KD-tree (exact: unlimited checks, no epsilon), batched.
#include "stages/initial_alignment/matching.h"

#include <cmath>
#include <flann/flann.hpp>
#include <memory>

#include "pipeline/core/parallel.h"

namespace s2m::align {

namespace {

using DescriptorIndex = flann::Index<flann::L2<float>>;

// Builds an exact index over `data` (which must outlive it) and returns, for each query, the k
// nearest indices and squared distances (row-major, k per query).
void knn_descriptors(const std::vector<FpfhDescriptor>& data, const std::vector<FpfhDescriptor>& queries,
                     int k, int threads, std::vector<int>* indices, std::vector<float>* d2) {
  indices->assign(queries.size() * k, -1);
  d2->assign(queries.size() * k, INFINITY);
  if (data.empty() || queries.empty()) return;
  // FLANN's matrix wants mutable pointers; neither build nor search writes through them.
  flann::Matrix<float> m(const_cast<float*>(data.front().data()), data.size(), kFpfhDims);
  DescriptorIndex index(m, flann::KDTreeSingleIndexParams(10));
  index.buildIndex();
  flann::Matrix<float> q(const_cast<float*>(queries.front().data()), queries.size(), kFpfhDims);
  flann::Matrix<int> mi(indices->data(), queries.size(), k);
  flann::Matrix<float> md(d2->data(), queries.size(), k);
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
  params.cores = omp_threads(threads);
  index.knnSearch(q, mi, md, k, params);
}

}  // namespace

std::vector<Correspondence> match_features(const std::vector<FpfhDescriptor>& source,
                                           const std::vector<FpfhDescriptor>& target,
                                           const MatchOptions& options, int threads) {
  std::vector<Correspondence> out;
  if (source.empty() || target.empty()) return out;
  const bool use_ratio = options.ratio < 1.0 && target.size() >= 2;
  const int k = use_ratio ? 2 : 1;
  std::vector<int> s2t;
  std::vector<float> s2t_d2;
  knn_descriptors(target, source, k, threads, &s2t, &s2t_d2);
  // The mutual check reads the nearest source of the matched target descriptors only: query just
  // those (about half of them on bunny scans), not every target descriptor.
  std::vector<int> t2s(target.size(), -1);
  if (options.mutual_filter) {
    std::vector<char> matched(target.size(), 0);
    for (size_t i = 0; i < source.size(); ++i)
      if (s2t[i * k] >= 0) matched[s2t[i * k]] = 1;
    std::vector<int> which;
    std::vector<FpfhDescriptor> queries;
    for (size_t j = 0; j < target.size(); ++j) {
      if (!matched[j]) continue;
      which.push_back(static_cast<int>(j));
      queries.push_back(target[j]);
    }
    std::vector<int> nearest;
    std::vector<float> nearest_d2;
    knn_descriptors(source, queries, 1, threads, &nearest, &nearest_d2);
    for (size_t q = 0; q < which.size(); ++q) t2s[which[q]] = nearest[q];
  }

  for (size_t i = 0; i < source.size(); ++i) {
    const int j = s2t[i * k];
    if (j < 0) continue;
    if (options.mutual_filter && t2s[j] != static_cast<int>(i)) continue;
    const float d = std::sqrt(s2t_d2[i * k]);
    if (use_ratio) {
      const float d_second = std::sqrt(s2t_d2[i * k + 1]);
      if (!(d < options.ratio * d_second)) continue;
    }
    out.push_back(Correspondence{static_cast<int>(i), j, d});
  }
  return out;
}

}  // namespace s2m::align
