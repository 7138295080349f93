// Simulated scans for the surface tests, written as a project by the simulator library.
#include "tests/stages/surface/sim_scans.h"

#include <algorithm>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "pipeline/core/conf.h"
#include "pipeline/core/scan_io.h"
#include "stages/preprocess/preprocess.h"
#include "stages/preprocess/preprocess_stage.h"
#include "tests/test_support.h"
#include "tools/simulator/shapes.h"
#include "tools/simulator/simulator.h"

namespace s2m::test {

void write_shape_project(const std::string& dir, const std::string& shape, const SimulatedRig& rig) {
  const Shape kind = parse_shape(shape);
  ShapeParams params = shape_params_for_size(kind, 1.0);  // size 1: the sphere's radius, the torus's R + r
  params.max_relative_sag = 1e-4;
  check_shape_params(kind, params);
  ScannerRig scanner;
  scanner.ring_views = rig.ring_views;
  scanner.elevation_deg = rig.elevation_deg;
  scanner.top_view = rig.top_view;
  scanner.bottom_view = rig.bottom_view;
  scanner.rows = rig.rows;
  scanner.cols = rig.cols;
  scanner.noise_sigma = rig.noise_sigma;
  scanner.texture_period = rig.texture_period;
  scanner.gain_spread = rig.gain_spread;
  scanner.seed = rig.seed;
  scanner.check();
  write_simulated_project(dir, shape, simulate_scans(make_shape(kind, params), scanner));
}

SimulatedSet simulate_shape(const std::string& shape, const SimulatedRig& rig) {
  std::ostringstream name;
  name << "surface_sim_" << shape << "_" << rig.ring_views << "_" << rig.elevation_deg << "_" << rig.top_view
       << rig.bottom_view << "_" << rig.rows << "x" << rig.cols << "_" << rig.noise_sigma << "_"
       << rig.texture_period << "_" << rig.gain_spread << "_" << rig.seed;
  const std::string dir = scratch_dir(name.str());
  write_shape_project(dir, shape, rig);
  const ConfFile conf = read_conf(dir + "/ground_truth.conf");
  std::vector<std::string> paths;
  for (const auto& entry : std::filesystem::directory_iterator(dir + "/scans"))
    paths.push_back(entry.path().string());
  std::sort(paths.begin(), paths.end());
  std::vector<std::string> names;
  for (const auto& p : paths) names.push_back(std::filesystem::path(p).stem().string());
  const auto poses = match_conf_poses(conf, paths, names);
  SimulatedSet out;
  for (size_t i = 0; i < paths.size(); ++i) {
    if (!poses[i]) throw std::runtime_error("no ground-truth pose for " + paths[i]);
    out.clouds.push_back(read_point_cloud(paths[i]));
    out.poses.push_back(*poses[i]);
  }
  return out;
}

MergedScans merged_shape_scans(const std::string& shape, const SimulatedRig& rig) {
  const SimulatedSet set = simulate_shape(shape, rig);
  MergedScans d;
  std::vector<double> res;
  for (const auto& c : set.clouds) res.push_back(preprocess::scan_resolution(c, 2));
  std::sort(res.begin(), res.end());
  d.resolution = res[res.size() / 2];
  std::vector<PointCloud> clouds;
  std::vector<std::optional<Eigen::Isometry3d>> poses;
  for (size_t i = 0; i < set.clouds.size(); ++i) {
    clouds.push_back(
        preprocess::preprocess_scan(set.clouds[i], preprocess::PreprocessOptions(), d.resolution, 2).cloud);
    poses.push_back(set.poses[i]);
  }
  d.merged = surface::merge_clouds(clouds, poses);
  return d;
}

void preprocess_under_truth(const StageContext& ctx, const std::string& dir) {
  StageContext copy = ctx;
  preprocess::make_preprocess_stage()->run(copy);
  const Workspace& ws = *ctx.workspace;
  std::filesystem::create_directories(ws.stage_dir("global_relaxation"));
  write_conf(ws.file("global_relaxation", "poses.conf"), read_conf(dir + "/ground_truth.conf"));
}

const MergedScans& noisy_sphere_scans() {
  static const MergedScans data = [] {
    SimulatedRig rig;
    rig.noise_sigma = 0.002;
    rig.rows = 90;
    rig.cols = 120;
    return merged_shape_scans("sphere", rig);
  }();
  return data;
}

}  // namespace s2m::test
