// Fitting the registered scans, as one rigid set, to a model mesh (a CAD model, an earlier
// reconstruction): a coarse placement (the given poses' frame, else FPFH features of the merged
// scans against samples of the model), then ICP against the closest points on the model's
// triangles (icp::align_to_mesh), and each scan's deviation from the model at the pose reached.
// The scans keep their relative poses (a scan that deviates shows the object, not a bad fit), unless
// each is asked to be refined alone; scans the registration could not pose are placed alone.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/core/mesh.h"
#include "pipeline/core/point_cloud.h"
#include "pipeline/core/progress.h"

namespace s2m::relax {

// How far a registered scan lies from the model (unsigned distances to the closest point on the
// model, scan units), over all its preprocessed points.
struct ScanDeviation {
  std::string scan;
  // "set" (moved with the registered scans), "refined" (then fitted alone: model_fit per_scan) or
  // "alone" (the pose graph left it unposed: placed by its own features, then fitted).
  std::string placed;
  double fitness = 0;  // share of its points within the final ICP distance of the model
  size_t points = 0;
  double mean_signed = 0;  // along the model's face normal: > 0 outside the model
  double median = 0, rms = 0, p95 = 0, max = 0;
};

struct ModelFit {
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();  // registered frame -> model frame
  std::string start;                                            // "given poses" or "features"
  double coarse_overlap = 0;  // features: share of the merged scans' keypoints on the model
  int icp_iterations = 0;
  double fitness = 0;                // share of the fitted points within the final distance of the model
  double rmse = 0;                   // their RMS distance, scan units
  std::vector<ScanDeviation> scans;  // placed scans, in project order
  // Per scan, scan -> model frame (nothing: not placed).
  std::vector<std::optional<Eigen::Isometry3d>> poses;
  std::vector<std::pair<std::string, std::string>> unplaced;  // scan, why its features found no placement
  std::string brief() const;         // one line for the manifest
};

// Fits the scans (clouds[i] under poses[i], scan -> registered frame) to `model` (in the scans'
// local frame). `given` is the registered frame's placement in the model's frame when the project
// gave poses in it; without it the placement comes from FPFH features. With `per_scan` each posed
// scan is then refined alone from the set's pose. An unposed scan is placed alone by its own
// features against the model and fitted, or listed in `unplaced`. Throws
// StageError("global_relaxation", ...) when the features find no placement for the set.
ModelFit fit_to_model(const std::vector<PointCloud>& clouds, const std::vector<std::string>& names,
                      const std::vector<std::optional<Eigen::Isometry3d>>& poses, const TriangleMesh& model,
                      const std::optional<Eigen::Isometry3d>& given, double resolution, uint64_t seed,
                      int threads, bool per_scan = false, const CancelToken* cancel = nullptr);

}  // namespace s2m::relax
