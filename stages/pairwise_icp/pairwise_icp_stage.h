// The pairwise_icp stage adapter: refines every pair that initial_alignment accepted by ICP,
// re-checks its overlap, and writes workspace/pairwise_icp/pairs.yaml with fitness, RMSE,
// termination, the 6x6 information matrix and the error trace of each pair.
#pragma once

#include <memory>

#include "pipeline/stage/stage.h"

namespace s2m {

std::unique_ptr<Stage> make_pairwise_icp_stage();

}  // namespace s2m
