// `scan2mesh evaluate`: compares the newest poses the workspace holds (global poses, else the
// spanning tree of the newest pair results) and every pair result with the project's
// ground-truth .conf. Errors are relative to the first scan, so the arbitrary world frame drops out.
#pragma once

#include <string>
#include <vector>

#include "config/project.h"
#include "pipeline/stage/stage.h"

namespace s2m {

struct ScanPoseError {
  std::string scan;
  bool registered = false;  // the estimate places this scan at all
  double rotation_deg = 0;
  double translation = 0;   // scan units
};

struct PairPoseError {
  std::string source;
  std::string target;
  bool accepted = false;
  double rotation_deg = 0;  // of the estimated relative transform against the true one
  double translation = 0;   // scan units
  // Share of the source's preprocessed points within 2 x resolution of the target's under the
  // true poses (-1 when the preprocessed clouds are not in the workspace).
  double true_overlap = -1;
};

struct ErrorStats {
  size_t count = 0;
  double median = 0;
  double max = 0;
};

struct RegistrationEvaluation {
  std::string poses_from;  // the file the poses came from
  std::string pairs_from;  // the file the pair results came from
  double resolution = 0;   // for errors in multiples of the resolution
  std::vector<ScanPoseError> scans;
  std::vector<PairPoseError> pairs;
  ErrorStats scan_rotation, scan_translation, pair_rotation, pair_translation;  // registered / accepted only
};

// Throws StageError when the project has no ground_truth or the workspace holds no pair results.
RegistrationEvaluation evaluate_registration(const Project& project, const Workspace& ws);

// The evaluation as YAML (written to workspace/evaluation/registration.yaml by the CLI).
std::string evaluation_to_yaml(const RegistrationEvaluation& evaluation);

}  // namespace s2m
