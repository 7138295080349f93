// The pairwise_icp stage adapter: refines every pair that initial_alignment accepted by ICP,
// re-checks its overlap, and writes workspace/pairwise_icp/pairs.yaml with fitness, RMSE,
// termination, the 6x6 information matrix and the error trace of each pair.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "pipeline/core/pairs.h"
#include "pipeline/stage/stage.h"
#include "stages/pairwise_icp/icp.h"

namespace s2m::icp {

std::unique_ptr<Stage> make_pairwise_icp_stage();

// What the stage writes: the refined pairs (information matrices, degeneracy, error traces).
// read_refined_pairs throws IoError for a missing or malformed file.
std::string refined_pairs_path(const Workspace& ws);
PairsFile read_refined_pairs(const Workspace& ws);
// Per refined pair the digest of what it was computed from, so a later run reuses the pairs
// whose inputs did not change.
std::string pair_keys_path(const Workspace& ws);
// Each scan's own noise (scan_noise) for the scans of accepted pairs, measured once for all pairs.
std::string scan_noise_path(const Workspace& ws);

struct PairSetRefinement {
  std::vector<PairResult> pairs;  // one per input pair; rejected inputs stay rejected
  size_t iterations = 0;          // ICP iterations over all pairs
  double seconds = 0;             // ICP wall time over all pairs
};

// Refines every accepted pair of `initial` by ICP (one KD-tree per target scan, built once) and
// re-checks its overlap; `clouds` are indexed like `names`. Identical for any `threads`.
// With `noise` (each scan's scan_noise, indexed like `names`), the scans' own noise is not measured
// again, and a scan that is only ever a source needs no cloud beyond its points.
PairSetRefinement refine_pairs(const std::vector<PointCloud>& clouds, const std::vector<std::string>& names,
                               const std::vector<PairResult>& initial, const icp::IcpOptions& options,
                               double resolution, int threads, const CancelToken* cancel = nullptr,
                               const ProgressSink* progress = nullptr,
                               const std::vector<double>* noise = nullptr);

// A scan's own plane noise (self_plane_noise over all its points), which the noise check compares
// a pair's plane RMSE with; 0 when max_noise_ratio is 0 (the check off). The same for any threads.
double scan_noise(const PointCloud& cloud, const icp::IcpOptions& options, int threads);

}  // namespace s2m::icp
