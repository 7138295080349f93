// Putative point correspondences between two scans from their descriptors: nearest neighbours in
// descriptor space (exact FLANN KD-tree), filtered by mutual agreement and/or Lowe's ratio test.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "stages/initial_alignment/fpfh.h"

namespace s2m::align {

struct Correspondence {
  int source = -1;     // index into the source descriptors (and their keypoints)
  int target = -1;     // index into the target descriptors
  float distance = 0;  // descriptor distance (Euclidean)
};

struct MatchOptions {
  // Keep a match only when the source point is also the target point's nearest neighbour.
  bool mutual_filter = true;
  // Lowe's test: keep a match when nearest / second-nearest descriptor distance < ratio; 1 = off.
  double ratio = 1.0;
};

// One scan's descriptors with an exact nearest-neighbour index over them, built once and searched
// for every pair the scan is part of. The index holds the descriptors turned to their principal
// axes (centred, then rotated: distances are unchanged), where the tree's axis-aligned splits cut
// the 33-D cloud far better than in histogram bins. A few more neighbours than asked are found
// there and re-ranked by their distance in the descriptors' own coordinates, so that rounding in
// the rotation does not reorder near-equal neighbours: the result is the plain exact search's
// (docs/stages/initial_alignment.md). Searches are const and thread-safe.
class DescriptorIndex {
 public:
  explicit DescriptorIndex(std::vector<FpfhDescriptor> descriptors);
  ~DescriptorIndex();
  DescriptorIndex(const DescriptorIndex&) = delete;
  DescriptorIndex& operator=(const DescriptorIndex&) = delete;

  size_t size() const { return original_.size(); }
  const std::vector<FpfhDescriptor>& descriptors() const { return original_; }  // as given
  // For each query descriptor (unrotated), the k nearest indexed descriptors: indices (-1 when
  // fewer exist) and squared distances, row-major, k per query. Exact; `threads` 0 = all.
  void knn(const std::vector<FpfhDescriptor>& queries, int k, int threads, std::vector<int>* indices,
           std::vector<float>* squared_distances) const;
  // For each query, its nearest indexed descriptor if that lies within the query's squared bound
  // (inclusive), else -1. A tight bound makes the search far cheaper than knn.
  void nearest_within(const std::vector<FpfhDescriptor>& queries, const std::vector<float>& squared_bounds,
                      int threads, std::vector<int>* indices) const;

 private:
  using Basis = Eigen::Matrix<float, kFpfhDims, kFpfhDims>;
  using Vector = Eigen::Matrix<float, kFpfhDims, 1>;
  std::vector<FpfhDescriptor> rotate(const std::vector<FpfhDescriptor>& in) const;
  // The search both use: candidates from make_set(query index, candidate count), re-ranked.
  template <class MakeSet>
  void search(const std::vector<FpfhDescriptor>& queries, int k, int threads, MakeSet make_set,
              std::vector<int>* indices, std::vector<float>* squared_distances) const;

  std::vector<FpfhDescriptor> original_;  // as given: what the re-ranking measures
  Vector mean_ = Vector::Zero();
  Basis basis_ = Basis::Identity();  // rows: principal axes, largest spread first
  struct Tree;
  std::unique_ptr<Tree> tree_;
};

// For each source descriptor, its nearest target descriptor, then the filters. Exact search, so
// the result (ordered by source index) does not depend on `threads` (0 = all).
std::vector<Correspondence> match_features(const DescriptorIndex& source, const DescriptorIndex& target,
                                           const MatchOptions& options, int threads);

// The same, building both indices for this one call.
std::vector<Correspondence> match_features(const std::vector<FpfhDescriptor>& source,
                                           const std::vector<FpfhDescriptor>& target,
                                           const MatchOptions& options, int threads);

}  // namespace s2m::align
