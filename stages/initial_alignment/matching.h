// Putative point correspondences between two scans from their descriptors: nearest neighbours in
// descriptor space (exact FLANN KD-tree), filtered by mutual agreement and/or Lowe's ratio test.
#pragma once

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

// For each source descriptor, its nearest target descriptor, then the filters. Exact search, so
// the result (ordered by source index) does not depend on `threads` (0 = all).
std::vector<Correspondence> match_features(const std::vector<FpfhDescriptor>& source,
                                           const std::vector<FpfhDescriptor>& target,
                                           const MatchOptions& options, int threads);

}  // namespace s2m::align
