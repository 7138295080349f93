// `scan2mesh evaluate`: compares the newest poses the workspace holds (global poses, else the
// spanning tree of the newest pair results) and every pair result with the project's
// ground-truth .conf. Errors are relative to the first scan, so the arbitrary world frame drops out.
// When the workspace holds a surface mesh, it is measured too: accuracy and completeness against
// the raw scans under the ground-truth poses, under the workspace's own global poses (how well the
// mesh fits the data as registered, free of the ground truth's own error), and against the
// project's reference mesh.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "config/project.h"
#include "pipeline/core/mesh.h"
#include "pipeline/core/mesh_metrics.h"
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
  // The scans' own verdict, no ground truth needed: the robust spread of point-to-plane distances
  // where the pair overlaps (overlap_spread, within 2 x resolution), under the estimated poses
  // and under the ground truth's. -1 when not measured (true overlap below
  // kSpreadMinOverlap, a scan without an estimated pose, or no preprocessed clouds).
  double spread_estimate = -1;
  double spread_truth = -1;
};

// Pairs overlapping less than this (true_overlap) get no spread: too few points to judge.
constexpr double kSpreadMinOverlap = 0.2;

// Over the pairs with both spreads: their sums, and in how many the estimate's is the smaller.
struct SpreadSummary {
  size_t pairs = 0;
  double estimate_sum = 0;
  double truth_sum = 0;
  size_t estimate_lower = 0;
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
  SpreadSummary spread;
};

// Throws StageError when the project has no ground_truth or the workspace holds no pair results.
RegistrationEvaluation evaluate_registration(const Project& project, const Workspace& ws);

// The evaluation as YAML (written to workspace/evaluation/registration.yaml by the CLI).
std::string evaluation_to_yaml(const RegistrationEvaluation& evaluation);

// ---- mesh evaluation ----

struct MeshEvaluationOptions {
  // Distance (scan units) within which a point counts as reached, for the *_within shares;
  // unset: default_mesh_tolerance().
  std::optional<double> tolerance;
  size_t samples = 200000;  // points sampled uniformly by area on a mesh
  uint64_t seed = 1;        // sampling seed
  int threads = 1;          // result identical for any value
};

// One comparison: accuracy = our mesh's samples -> the reference, completeness = the reference
// -> our mesh; each with the share within the tolerance.
struct MeshComparison {
  std::string against;          // what the reference is, for people
  size_t reference_points = 0;  // scan points, or samples of the reference mesh
  MeshMetrics metrics;
};

struct MeshEvaluation {
  std::string mesh_file;
  size_t vertices = 0;
  size_t faces = 0;
  double tolerance = 0;
  std::string tolerance_rule;                    // how the tolerance was chosen, e.g. "1 mm (units: m)"
  MeshComparison scans;                          // against the raw scans under the ground-truth poses
  MeshComparison registered_scans;               // against the raw scans under the global poses
  std::optional<MeshComparison> reference_mesh;  // when the project names a reference_mesh
};

// Every finite point of every scan file (as read, before any preprocessing), mapped into the
// world frame by the project's ground-truth poses. Throws StageError when the project has no
// ground_truth or it lacks a scan.
std::vector<Eigen::Vector3f> ground_truth_points(const Project& project);

// The same under the workspace's global poses (global_relaxation/poses.conf), in the mesh's frame;
// scans without a global pose are left out (`scans_used` counts those in). Throws StageError when
// there are no global poses.
std::vector<Eigen::Vector3f> registered_points(const Project& project, const Workspace& ws,
                                               size_t* scans_used = nullptr);

// The default completeness/accuracy tolerance: 1 mm when `units` is a metric length unit (m, dm,
// cm, mm, um), else 2 x the preprocess resolution recorded in the workspace. Throws StageError when
// neither is known. `rule` (optional) receives how it was chosen.
double default_mesh_tolerance(const Project& project, const Workspace& ws, std::string* rule);

// Measures `mesh` against the ground-truth-aligned scans and, when project.reference_mesh_file is
// set, against that mesh (both meshes sampled by area with the same count and seed).
MeshEvaluation evaluate_mesh(const Project& project, const Workspace& ws, const TriangleMesh& mesh,
                             const std::string& mesh_file, const MeshEvaluationOptions& options);

// As YAML (written to workspace/evaluation/mesh.yaml by the CLI); distances in scan units.
std::string mesh_evaluation_to_yaml(const MeshEvaluation& evaluation);

}  // namespace s2m
