// The global_relaxation stage adapter: builds the pose graph from pairwise_icp's accepted pairs,
// relaxes it with Ceres (relax()), optionally refines the poses by multiview ICP (multiview_icp()),
// and writes workspace/global_relaxation/poses.yaml (poses, per-edge residuals before/after,
// pruned edges, solver and refinement summaries) and poses.conf (Stanford).
#pragma once

#include <memory>

#include "pipeline/stage/stage.h"

namespace s2m {

std::unique_ptr<Stage> make_global_relaxation_stage();

}  // namespace s2m
