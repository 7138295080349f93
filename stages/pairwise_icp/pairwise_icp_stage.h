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

struct PairSetRefinement {
  std::vector<PairResult> pairs;  // one per input pair; rejected inputs stay rejected
  size_t iterations = 0;          // ICP iterations over all pairs
  double seconds = 0;             // ICP wall time over all pairs
};

// Refines every accepted pair of `initial` by ICP (one KD-tree per target scan, built once) and
// re-checks its overlap; `clouds` are indexed like `names`. Identical for any `threads`.
PairSetRefinement refine_pairs(const std::vector<PointCloud>& clouds, const std::vector<std::string>& names,
                               const std::vector<PairResult>& initial, const icp::IcpOptions& options,
                               double resolution, int threads, const CancelToken* cancel = nullptr,
                               const ProgressSink* progress = nullptr);

}  // namespace s2m::icp
