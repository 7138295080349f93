// Simulated scans of analytic shapes for the surface tests, written as a project (scans,
// ground_truth.conf, project.yaml) by the simulator library and read back like a user's scans.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/core/point_cloud.h"
#include "pipeline/stage/stage.h"
#include "stages/surface/merge.h"

namespace s2m::test {

struct SimulatedSet {
  std::vector<PointCloud> clouds;        // scan frame, with range grid
  std::vector<Eigen::Isometry3d> poses;  // ground truth, scan -> world
};

struct SimulatedRig {
  int ring_views = 8;
  double elevation_deg = 20;
  bool top_view = true;
  bool bottom_view = true;
  int rows = 120;
  int cols = 160;
  double noise_sigma = 0;  // along the ray, shape units
  double texture_period = 0;  // > 0: coloured by the simulator's texture_color()
  double gain_spread = 0;     // each view's colour gain in 1 +- this
  uint64_t seed = 1;
};

// Writes a ready-to-run project of the shape's scans into `dir` (scans/, ground_truth.conf,
// project.yaml). shape: "sphere" (radius 1) or "torus" (R = 0.7, r = 0.3; size 1), centred at the
// origin. Throws std::invalid_argument on a bad rig.
void write_shape_project(const std::string& dir, const std::string& shape, const SimulatedRig& rig);

// The scans and their true poses (simulated into a scratch folder).
SimulatedSet simulate_shape(const std::string& shape, const SimulatedRig& rig);

// The shape's scans preprocessed with the default options at their median resolution and merged
// under the true poses, as the surface stage does.
struct MergedScans {
  surface::MergedCloud merged;
  double resolution = 0;
};
MergedScans merged_shape_scans(const std::string& shape, const SimulatedRig& rig);

// Runs the preprocess stage on ctx's project (a simulated one in `dir`) and writes its
// ground_truth.conf as the global poses, so the surface stage can run under the true poses.
void preprocess_under_truth(const StageContext& ctx, const std::string& dir);

// The unit sphere's scans with noise 0.002 (90 x 120 images), merged once per test program.
const MergedScans& noisy_sphere_scans();

}  // namespace s2m::test
