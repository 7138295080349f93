// The preprocess section: its schema (decoding, ranges, docs, digest) and the cross-field checks.
#include <string>

#include "config/schema.h"
#include "pipeline/core/errors.h"
#include "stages/preprocess/preprocess.h"

namespace s2m::preprocess {

namespace {

constexpr const char* kStage = "preprocess";

}  // namespace

const Schema<PreprocessOptions>& preprocess_schema() {
  static const Schema<PreprocessOptions> schema = [] {
    Schema<PreprocessOptions> s("preprocess",
                                "Per scan: drop invalid points and outliers, downsample on a voxel grid, "
                                "estimate oriented normals.");
    using O = PreprocessOptions;
    s.option("min_range", &O::min_range, Range::AtLeast(0),
             "drop points nearer than this to the sensor (its origin when the file gives one, else the scan "
             "origin); an absolute length; 0 = no limit");
    s.option("max_range", &O::max_range, Range::AtLeast(0),
             "drop points farther than this from the sensor; an absolute length; 0 = no limit");
    s.option("crop_box", &O::crop_box, "scan units",
             "keep only points inside this axis-aligned box of the scan's own (file) frame, "
             "{min: [x, y, z], max: [x, y, z]}, bounds inclusive; none = no crop");
    s.option(
        "remove_outliers", &O::remove_outliers,
        "statistical outlier removal: drop points whose mean neighbour distance is far above the scan's");
    s.option("outlier_neighbors", &O::outlier_neighbors, "", Range::Closed(1, 1000),
             "k: neighbours whose mean distance is compared (the point itself not counted)");
    s.option("outlier_std_ratio", &O::outlier_std_ratio, "standard deviations", Range::Positive(),
             "drop a point when its mean distance > mean + ratio * std over the scan");
    s.option(
        "outlier_min_ratio", &O::outlier_min_ratio, "", Range::AtLeast(0),
        "a point is an outlier only if its mean distance also exceeds this multiple of the scan's median "
        "(keeps the sparse borders of clean scans); 0 = PCL's rule alone");
    s.option("voxel_size", &O::voxel_size, Range::AtLeast(0),
             "edge of the downsampling voxels (points of a voxel -> their centroid); 0 keeps every point");
    s.option("normal_neighbors", &O::normal_neighbors, "", Range::Closed(3, 1000),
             "k nearest points (the point included) fitted by PCA for each normal");
    s.option("normal_radius", &O::normal_radius, Range::AtLeast(0),
             "neighbours farther than this are left out of the normal fit; 0 = no limit");
    s.option("min_neighbors_for_normal", &O::min_neighbors_for_normal, "", Range::Closed(3, 1000),
             "fewer neighbours inside normal_radius: keep the grid normal, or drop the point");
    s.choice("orientation", &O::orientation,
             {{"auto", NormalOrientation::kAuto},
              {"grid", NormalOrientation::kGrid},
              {"sensor", NormalOrientation::kSensor},
              {"view_direction", NormalOrientation::kViewDirection}},
             "normal signs: auto = grid if the scan has one, else a mesh scan's winding, else the sensor "
             "origin or view direction the file gives, else toward the scan origin (the scanner's place in "
             "LiDAR, terrestrial and depth-camera files)");
    s.option("view_direction", &O::view_direction, "unit vector",
             "direction from the surface toward the scanner (scan frame), for scans that do not give one");
    s.option("max_edge", &O::max_edge, Range::Positive(),
             "grid triangles with a longer edge span a depth discontinuity and are not used for normals");
    s.option("resolution", &O::resolution, Range::Positive(),
             "the project's resolution, the unit of every auto length: auto*K = K x the measured one (the "
             "scans' median spacing, or 3 x their noise when coarser); a length fixes it, so a scan's "
             "preprocessing depends on that scan alone");
    s.option("min_points", &O::min_points, "points", Range::Closed(1, 1000000000),
             "a scan with fewer valid points in range cannot be used: preprocess stops and names it (before "
             "the scan could change the resolution every other scan is processed at)");
    s.choice("small_scans", &O::skip_small_scans, {{"fail", false}, {"skip", true}},
             "a scan below min_points: fail (name it) or skip it with a warning (written empty, left out "
             "of the resolution, the registration and the mesh)");
    return s;
  }();
  return schema;
}

void check_options(const PreprocessOptions& o) {
  // Every single-option range is the schema's; what stays here relates options to each other.
  if (const std::string problem = preprocess_schema().range_problem(o); !problem.empty())
    throw StageError(kStage, problem);
  if (o.min_range.automatic || o.max_range.automatic)
    throw StageError(kStage,
                     std::string(o.min_range.automatic ? "min_range" : "max_range") +
                         ": must be an absolute length (the resolution is measured after the range limits)");
  if (o.max_range.value > 0 && o.min_range.value >= o.max_range.value)
    throw StageError(kStage, "min_range: must be below max_range (" + o.min_range.text() +
                                 " >= " + o.max_range.text() + ")");
  if (o.min_neighbors_for_normal > o.normal_neighbors)
    throw StageError(kStage, "min_neighbors_for_normal: must be in [3, normal_neighbors = " +
                                 std::to_string(o.normal_neighbors) + "], got " +
                                 std::to_string(o.min_neighbors_for_normal));
  if (!o.view_direction.allFinite() || o.view_direction.norm() < 1e-12)
    throw StageError(kStage, "view_direction: must be a non-zero vector");
}

}  // namespace s2m::preprocess
