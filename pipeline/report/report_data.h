// What `scan2mesh report` shows, gathered from a workspace: the stages' records, the scans, every
// candidate pair from the coarse alignment to the pose graph, a registration heat map (each shown
// point's distance to the other scans), a light copy of the mesh with its quality, and the
// evaluation against a ground truth when the project has one. The page (report_html.h) only
// formats these numbers, so a test can hold them against the workspace files.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "config/project.h"
#include "pipeline/app/evaluate.h"
#include "pipeline/stage/stage.h"

namespace s2m::report {

struct ReportOptions {
  size_t max_cloud_points = 120000;  // heat-map points shown, spread evenly over the scans
  size_t max_mesh_faces = 120000;    // the mesh shown is decimated to about this many faces
  bool evaluate = true;              // measure against the project's ground truth when it has one
  int threads = 1;                   // results identical for any value
};

struct StageRow {
  std::string name;
  std::string state;   // "done", "stale", "not run", "failed", ...
  std::string reason;  // why stale / failed ("" otherwise)
  bool recorded = false;
  double wall_seconds = 0, cpu_seconds = 0, peak_rss_mb = 0;
  std::vector<std::string> summary;  // the record's key figures
};

struct ScanRow {
  std::string name;
  std::string file;
  size_t raw_points = 0;        // finite points read (preprocess record; 0 = unknown)
  size_t points = 0;            // after preprocessing
  bool registered = false;      // has a global pose
  bool fixed = false;           // the scan the relaxation held at identity
  bool determined = true;       // the relaxation's verdict (poses.yaml)
  std::string undetermined;     // why not, when not
  double translation_std = -1;  // relaxed pose's standard deviation (scan units), -1 = unknown
  double rotation_std_deg = -1;
  // From the relaxation's start (spanning tree or given poses) to the relaxed pose; -1 = unknown.
  double change_rotation_deg = -1, change_translation = -1;
  // The largest whitened residual of its pose-graph edges before and after relaxation; -1 = none.
  double residual_before = -1, residual_after = -1;
  // Where the scanner stood (world): its own position when the scan knows it, else its points'
  // centroid moved out along their mean normal. The pair graph and the 3D view's camera use it.
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  bool has_position = false;
};

// One candidate pair of the coarse alignment, with what became of it downstream.
struct PairRow {
  std::string source, target;
  // "accepted" (in the final pose graph), "pruned" (relaxation removed it), "degenerate"
  // (accepted, some motion unconstrained), "rejected" (by the coarse alignment or ICP).
  std::string status;
  std::string reason;            // why rejected or pruned
  std::string alignment_method;  // the coarse alignment's (fpfh, given, ...)
  double overlap = -1;           // estimated share of the source's points (-1 = unknown)
  double fitness = -1;           // ICP's, 0..1
  double rmse = -1;              // ICP inlier RMSE, scan units
  // RMS and robust spread of the source's point-to-plane distances to the target under the
  // global poses (shown points only, within 2 x resolution); -1 = not measured.
  double plane_rmse = -1, plane_spread = -1;
  int iterations = 0;
  std::vector<double> error_trace;                   // ICP RMSE per iteration
  double residual_before = -1, residual_after = -1;  // whitened, pose graph (-1 = not an edge)
  std::string weak;                                  // a degenerate pair's weak directions, for people
};

struct HeatMap {
  std::vector<Eigen::Vector3f> points;  // world frame
  std::vector<float> distance;          // to the nearest other scan's tangent plane; NaN = no overlap
  std::vector<uint16_t> scan;
  double range = 0;   // distance at the top of the colour scale (scan units)
  double median = 0;  // of the overlapping points' |distance|
  size_t overlapping = 0;
};

// The fit of the registered scans to the project's model (global_relaxation/model.yaml).
struct ModelDeviation {
  std::string scan;
  double median = 0, rms = 0, p95 = 0, mean_signed = 0;  // distances to the model, scan units
  std::string placed;                                    // "set", "refined" or "alone" (model_fit.h)
};
struct ModelReport {
  std::string model;  // the file
  std::string start;  // "features" or "given poses"
  double fitness = 0, rmse = 0;
  int icp_iterations = 0;
  std::vector<ModelDeviation> scans;
  std::vector<std::string> unplaced;  // scans no placement was found for
};

struct MeshView {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<int32_t, 3>> faces;
  std::vector<float> quality;                // distance_to_data per vertex, empty when the mesh has none
  size_t faces_full = 0, vertices_full = 0;  // the surface stage's mesh before decimation
  std::string file;
};

// Something worth a look, with what to change.
struct Finding {
  std::string severity;  // "warning" or "note"
  std::string what;
  std::string advice;
};

struct ReportData {
  std::string project_name, project_file, workspace, units, version, generated;
  double resolution = 0;  // the preprocess resolution, scan units (0 = unknown)
  std::vector<StageRow> stages;
  std::vector<ScanRow> scans;
  std::vector<PairRow> pairs;
  size_t pose_graph_edges = 0;
  std::string relaxation_start;                            // "spanning tree" or "given poses"
  // Centre and half diagonal of the box holding the 5th-95th percentile of the merged points per axis.
  Eigen::Vector3d scene_centre = Eigen::Vector3d::Zero();
  double scene_radius = 0;
  std::optional<HeatMap> heat;
  std::optional<MeshView> mesh;
  std::optional<ModelReport> model;
  std::optional<RegistrationEvaluation> registration_evaluation;
  std::optional<MeshEvaluation> mesh_evaluation;
  std::vector<Finding> findings;
  std::vector<std::string> notes;  // what could not be shown and why
};

// Reads what the workspace holds; parts a stage has not made yet are left out and named in
// `notes`. Throws IoError / StageError for files that exist but cannot be read.
ReportData collect_report(const Project& project, const Workspace& ws,
                          const std::vector<const Stage*>& stages, const ReportOptions& options);

}  // namespace s2m::report
