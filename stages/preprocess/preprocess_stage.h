// The preprocess stage adapter: reads every scan of the project, runs preprocess_scan on each with
// one project-wide resolution, writes workspace/preprocess/<scan>.ply and summary.yaml.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "pipeline/core/point_cloud.h"
#include "pipeline/stage/stage.h"

namespace s2m::preprocess {

std::unique_ptr<Stage> make_preprocess_stage();

// What later stages read of preprocess's outputs.
std::string preprocessed_cloud_path(const Workspace& ws, const std::string& scan);
std::string preprocess_summary_path(const Workspace& ws);
// One scan's record (preprocess/scans/<scan>.yaml): the project's resolution its cloud was made
// at, and whether preprocess skipped the scan. What a later stage's job for one scan reads instead
// of summary.yaml, which the stage rewrites whenever any scan changes. Throws IoError.
struct ScanOutcome {
  double resolution = 0;
  bool skipped = false;
};
std::string scan_record_path(const Workspace& ws, const std::string& scan);
ScanOutcome read_scan_outcome(const Workspace& ws, const std::string& scan);
// Every preprocessed cloud of the project and the summary: the inputs of a stage that reads them all.
std::vector<std::string> preprocess_outputs(const Project& project, const Workspace& ws);
// Every preprocessed cloud of the project, in scan order. Throws IoError for a missing file.
std::vector<PointCloud> read_preprocessed_clouds(const Project& project, const Workspace& ws);
// The project without the scans preprocess skipped (small_scans: skip), read from summary.yaml:
// what the registration stages work on. Throws IoError for an unreadable summary.
Project without_skipped_scans(const Project& project, const Workspace& ws);
// The project resolution recorded in summary.yaml; throws IoError when it is missing or not > 0.
double read_preprocess_resolution(const Workspace& ws);
// The scans' median sampling spacing recorded in summary.yaml (the resolution when the noise is
// finer than it); throws IoError when it is missing or not > 0.
double read_preprocess_spacing(const Workspace& ws);
// The coordinate offset the readers subtracted (summary.yaml `coordinate_offset`; zero when the
// project sets none). Every later reader of the raw scans and every export uses this one, so an
// `auto` offset is decided once. Zero when there is no summary (nothing was read with an offset);
// throws IoError when it is unreadable.
Eigen::Vector3d read_preprocess_offset(const Workspace& ws);
// The offset the project asks for: its fixed value, or for `auto` the one picked from the first
// scan (auto_coordinate_offset). Reads that scan only for `auto`.
Eigen::Vector3d resolve_coordinate_offset(const Project& project);

}  // namespace s2m::preprocess
