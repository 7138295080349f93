// The global_relaxation stage adapter: builds the pose graph from pairwise_icp's accepted pairs,
// relaxes it with Ceres (relax()), optionally refines the poses by multiview ICP (multiview_icp()),
// and writes workspace/global_relaxation/poses.yaml (poses, per-edge residuals before/after,
// pruned edges, solver and refinement summaries) and poses.conf (Stanford).
#pragma once

#include <memory>
#include <string>

#include "pipeline/core/conf.h"
#include "pipeline/stage/stage.h"

namespace s2m::relax {

std::unique_ptr<Stage> make_global_relaxation_stage();

// What the stage writes: every scan's global pose as a Stanford .conf (poses.conf), and the
// report with residuals, pruned edges and pose covariances (poses.yaml). read_global_poses throws
// IoError for a missing or malformed file.
std::string global_poses_path(const Workspace& ws);
// With a project `model`: the fit of the registered scans to it (model_fit.h), its transform and
// each scan's deviation. poses.conf then holds the poses in the model's frame, poses.yaml keeps
// them in the fixed scan's.
std::string model_fit_path(const Workspace& ws);
std::string global_poses_report_path(const Workspace& ws);
ConfFile read_global_poses(const Workspace& ws);

}  // namespace s2m::relax
