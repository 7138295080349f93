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
  flann::KDTreeSingleIndex<flann::L2<float>> index;
  explicit Tree(const std::vector<FpfhDescriptor>& data)
      // FLANN's matrix wants mutable pointers; neither build nor search writes through them.
      : index(flann::Matrix<float>(const_cast<float*>(data.front().data()), data.size(), kFpfhDims),
              flann::KDTreeSingleIndexParams(10)) {
    index.buildIndex();
  }
};

DescriptorIndex::DescriptorIndex(std::vector<FpfhDescriptor> descriptors)
    : original_(std::move(descriptors)) {
  const std::vector<FpfhDescriptor>& all = original_;
  if (all.empty()) return;
  // Principal axes from the covariance in double: a fixed order of sums, so the same basis for
  // any thread count.
  Eigen::Matrix<double, kFpfhDims, 1> mean = Eigen::Matrix<double, kFpfhDims, 1>::Zero();
  for (const FpfhDescriptor& d : all) mean += Eigen::Map<const Vector>(d.data()).cast<double>();
  mean /= static_cast<double>(all.size());
  Eigen::Matrix<double, kFpfhDims, kFpfhDims> cov = Eigen::Matrix<double, kFpfhDims, kFpfhDims>::Zero();
  for (const FpfhDescriptor& d : all) {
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
  const std::vector<FpfhDescriptor> rotated = rotate(all);
  tree_ = std::make_unique<Tree>(rotated);
}

DescriptorIndex::~DescriptorIndex() = default;

std::vector<FpfhDescriptor> DescriptorIndex::rotate(const std::vector<FpfhDescriptor>& in) const {
  std::vector<FpfhDescriptor> out(in.size());
  for (size_t i = 0; i < in.size(); ++i)
    Eigen::Map<Vector>(out[i].data()).noalias() = basis_ * (Eigen::Map<const Vector>(in[i].data()) - mean_);
  return out;
}

template <class MakeSet>
void DescriptorIndex::search(const std::vector<FpfhDescriptor>& queries, int k, int threads, MakeSet make_set,
                             std::vector<int>* indices, std::vector<float>* squared_distances) const {
  indices->assign(queries.size() * k, -1);
  squared_distances->assign(queries.size() * k, INFINITY);
  if (!tree_ || queries.empty()) return;
  const std::vector<FpfhDescriptor> rotated = rotate(queries);
  // Candidates in the rotated space, then the k nearest of them by the distance in the
  // descriptors' own coordinates (ties to the lower index): rounding in the rotation can reorder
  // near-equal neighbours, and the matches should not depend on how the search is accelerated.
  const int kc = std::min<int>(k + kExtraCandidates, static_cast<int>(original_.size()));
  const flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
  const flann::L2<float> l2;
  const long n = static_cast<long>(queries.size());
#pragma omp parallel num_threads(omp_threads(threads))
  {
    std::vector<size_t> ci(static_cast<size_t>(kc));
    std::vector<float> cd(static_cast<size_t>(kc));
    std::vector<std::pair<float, int>> ranked;
#pragma omp for schedule(dynamic, 64)
    for (long i = 0; i < n; ++i) {
      auto set = make_set(static_cast<size_t>(i), kc);
      tree_->index.findNeighbors(set, rotated[i].data(), params);
      const size_t found = std::min(set.size(), static_cast<size_t>(kc));
      if (found > 0) set.copy(ci.data(), cd.data(), found, true);
      ranked.clear();
      for (size_t c = 0; c < found; ++c) {
        const int j = static_cast<int>(ci[c]);
        ranked.emplace_back(l2(queries[i].data(), original_[j].data(), kFpfhDims), j);
      }
      std::sort(ranked.begin(), ranked.end());
      for (int c = 0; c < k && c < static_cast<int>(ranked.size()); ++c) {
        (*indices)[i * k + c] = ranked[c].second;
        (*squared_distances)[i * k + c] = ranked[c].first;
      }
    }
  }
}

void DescriptorIndex::knn(const std::vector<FpfhDescriptor>& queries, int k, int threads,
                          std::vector<int>* indices, std::vector<float>* squared_distances) const {
  search(
      queries, k, threads,
      [](size_t, int kc) { return flann::KNNSimpleResultSet<float>(static_cast<size_t>(kc)); }, indices,
      squared_distances);
}

void DescriptorIndex::nearest_within(const std::vector<FpfhDescriptor>& queries,
                                     const std::vector<float>& squared_bounds, int threads,
                                     std::vector<int>* indices) const {
  std::vector<float> d2;
  // The bound widened a little for the rounding of the rotated coordinates (which moves squared
  // distances by ~1e-5 relative at most); the re-ranking then measures in the own coordinates.
  search(
      queries, 1, threads,
      [&](size_t i, int kc) {
        return flann::KNNRadiusResultSet<float>(squared_bounds[i] * 1.001f + 1e-3f, static_cast<size_t>(kc));
      },
      indices, &d2);
  for (size_t i = 0; i < queries.size(); ++i)
    if ((*indices)[i] >= 0 && !(d2[i] <= squared_bounds[i])) (*indices)[i] = -1;
}

std::vector<Correspondence> match_features(const DescriptorIndex& source, const DescriptorIndex& target,
                                           const MatchOptions& options, int threads) {
  const std::vector<FpfhDescriptor>& source_descriptors = source.descriptors();
  const std::vector<FpfhDescriptor>& target_descriptors = target.descriptors();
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
    // Only the source nearest to a target descriptor j among those matched to it can be j's
    // nearest source, and then no source lies closer to j: the search back is bounded by that
    // distance, which prunes most of the tree.
    std::vector<float> closest(target_descriptors.size(), INFINITY);
    for (size_t i = 0; i < source_descriptors.size(); ++i) {
      const int j = s2t[i * k];
      if (j >= 0) closest[j] = std::min(closest[j], s2t_d2[i * k]);
    }
    std::vector<int> which;
    std::vector<FpfhDescriptor> queries;
    std::vector<float> bounds;
    for (size_t j = 0; j < target_descriptors.size(); ++j) {
      if (!std::isfinite(closest[j])) continue;
      which.push_back(static_cast<int>(j));
      queries.push_back(target_descriptors[j]);
      bounds.push_back(closest[j]);
    }
    std::vector<int> nearest;
    source.nearest_within(queries, bounds, threads, &nearest);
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
  return match_features(DescriptorIndex(source), DescriptorIndex(target), options, threads);
}

}  // namespace s2m::align
