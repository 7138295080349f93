// Descriptor matching over FLANN's single KD-tree (exact: unlimited checks, no epsilon) in the
// descriptors' principal axes, batched.
#include "stages/initial_alignment/matching.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <flann/flann.hpp>

#include "pipeline/core/parallel.h"

namespace s2m::align {

namespace {
// Neighbours beyond the k asked for that the rotated search returns for the re-ranking.
constexpr int kExtraCandidates = 3;
}  // namespace

struct DescriptorIndex::Tree {
  flann::Index<flann::L2<float>> index;
  explicit Tree(const std::vector<FpfhDescriptor>& data)
      // FLANN's matrix wants mutable pointers; neither build nor search writes through them.
      : index(flann::Matrix<float>(const_cast<float*>(data.front().data()), data.size(), kFpfhDims),
              flann::KDTreeSingleIndexParams(10)) {
    index.buildIndex();
  }
};

DescriptorIndex::DescriptorIndex(const std::vector<FpfhDescriptor>& descriptors) : original_(descriptors) {
  if (descriptors.empty()) return;
  // Principal axes from the covariance in double: a fixed order of sums, so the same basis for
  // any thread count.
  Eigen::Matrix<double, kFpfhDims, 1> mean = Eigen::Matrix<double, kFpfhDims, 1>::Zero();
  for (const FpfhDescriptor& d : descriptors) mean += Eigen::Map<const Vector>(d.data()).cast<double>();
  mean /= static_cast<double>(descriptors.size());
  Eigen::Matrix<double, kFpfhDims, kFpfhDims> cov = Eigen::Matrix<double, kFpfhDims, kFpfhDims>::Zero();
  for (const FpfhDescriptor& d : descriptors) {
    const Eigen::Matrix<double, kFpfhDims, 1> x = Eigen::Map<const Vector>(d.data()).cast<double>() - mean;
    cov.selfadjointView<Eigen::Lower>().rankUpdate(x);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, kFpfhDims, kFpfhDims>> eigen(
      cov.selfadjointView<Eigen::Lower>());
  mean_ = mean.cast<float>();
  // Eigen sorts the eigenvalues ascending: the last eigenvector is the widest axis.
  basis_ = eigen.eigenvectors().rowwise().reverse().transpose().cast<float>();
  // The tree reorders a copy of the points it indexes (KDTreeSingleIndexParams' reorder, on by
  // default) and searches only that copy, so the rotated points need not outlive the build.
  const std::vector<FpfhDescriptor> rotated = rotate(descriptors);
  tree_ = std::make_unique<Tree>(rotated);
}

DescriptorIndex::~DescriptorIndex() = default;

std::vector<FpfhDescriptor> DescriptorIndex::rotate(const std::vector<FpfhDescriptor>& in) const {
  std::vector<FpfhDescriptor> out(in.size());
  for (size_t i = 0; i < in.size(); ++i)
    Eigen::Map<Vector>(out[i].data()).noalias() = basis_ * (Eigen::Map<const Vector>(in[i].data()) - mean_);
  return out;
}

void DescriptorIndex::knn(const std::vector<FpfhDescriptor>& queries, int k, int threads,
                          std::vector<int>* indices, std::vector<float>* squared_distances) const {
  indices->assign(queries.size() * k, -1);
  squared_distances->assign(queries.size() * k, INFINITY);
  if (!tree_ || queries.empty()) return;
  std::vector<FpfhDescriptor> rotated = rotate(queries);
  // Candidates in the rotated space, then the k nearest of them by the distance in the
  // descriptors' own coordinates (ties to the lower index): rounding in the rotation can reorder
  // near-equal neighbours, and the matches should not depend on how the search is accelerated.
  const int kc = std::min<int>(k + kExtraCandidates, static_cast<int>(original_.size()));
  std::vector<int> ci(queries.size() * kc, -1);
  std::vector<float> cd(queries.size() * kc, INFINITY);
  flann::Matrix<float> q(rotated.front().data(), rotated.size(), kFpfhDims);
  flann::Matrix<int> mi(ci.data(), queries.size(), kc);
  flann::Matrix<float> md(cd.data(), queries.size(), kc);
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
  params.cores = omp_threads(threads);
  // FLANN's search only reads the tree; its API is not const.
  const_cast<flann::Index<flann::L2<float>>&>(tree_->index).knnSearch(q, mi, md, kc, params);
  const flann::L2<float> l2;
  std::vector<std::pair<float, int>> ranked;
  for (size_t i = 0; i < queries.size(); ++i) {
    ranked.clear();
    for (int c = 0; c < kc; ++c) {
      const int j = ci[i * kc + c];
      if (j >= 0) ranked.emplace_back(l2(queries[i].data(), original_[j].data(), kFpfhDims), j);
    }
    std::sort(ranked.begin(), ranked.end());
    for (int c = 0; c < k && c < static_cast<int>(ranked.size()); ++c) {
      (*indices)[i * k + c] = ranked[c].second;
      (*squared_distances)[i * k + c] = ranked[c].first;
    }
  }
}

std::vector<Correspondence> match_features(const std::vector<FpfhDescriptor>& source_descriptors,
                                           const DescriptorIndex& source,
                                           const std::vector<FpfhDescriptor>& target_descriptors,
                                           const DescriptorIndex& target, const MatchOptions& options,
                                           int threads) {
  std::vector<Correspondence> out;
  if (source_descriptors.empty() || target_descriptors.empty()) return out;
  const bool use_ratio = options.ratio < 1.0 && target_descriptors.size() >= 2;
  const int k = use_ratio ? 2 : 1;
  std::vector<int> s2t;
  std::vector<float> s2t_d2;
  target.knn(source_descriptors, k, threads, &s2t, &s2t_d2);
  // The mutual check reads the nearest source of the matched target descriptors only: query just
  // those (about half of them on bunny scans), not every target descriptor.
  std::vector<int> t2s(target_descriptors.size(), -1);
  if (options.mutual_filter) {
    std::vector<char> matched(target_descriptors.size(), 0);
    for (size_t i = 0; i < source_descriptors.size(); ++i)
      if (s2t[i * k] >= 0) matched[s2t[i * k]] = 1;
    std::vector<int> which;
    std::vector<FpfhDescriptor> queries;
    for (size_t j = 0; j < target_descriptors.size(); ++j) {
      if (!matched[j]) continue;
      which.push_back(static_cast<int>(j));
      queries.push_back(target_descriptors[j]);
    }
    std::vector<int> nearest;
    std::vector<float> nearest_d2;
    source.knn(queries, 1, threads, &nearest, &nearest_d2);
    for (size_t q = 0; q < which.size(); ++q) t2s[which[q]] = nearest[q];
  }

  for (size_t i = 0; i < source_descriptors.size(); ++i) {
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

std::vector<Correspondence> match_features(const std::vector<FpfhDescriptor>& source,
                                           const std::vector<FpfhDescriptor>& target,
                                           const MatchOptions& options, int threads) {
  if (source.empty() || target.empty()) return {};
  const DescriptorIndex target_index(target);
  if (!options.mutual_filter) {
    // The source index is only searched by the mutual check.
    const DescriptorIndex none(std::vector<FpfhDescriptor>{});
    return match_features(source, none, target, target_index, options, threads);
  }
  const DescriptorIndex source_index(source);
  return match_features(source, source_index, target, target_index, options, threads);
}

}  // namespace s2m::align
