// The virtual depth camera (depth_camera.h): one ray per pixel through the RayCaster.
#include "tools/simulator/depth_camera.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include "pipeline/core/math.h"
#include "tools/simulator/lidar.h"
#include "tools/simulator/ray_caster.h"
#include "tools/simulator/sim_random.h"
#include "tools/simulator/sim_text.h"

namespace s2m {

namespace {

using sim::number;

SimulatedScan simulate_frame(const RayCaster& caster, const DepthCameraModel& m,
                             const Eigen::Isometry3d& pose, int frame, const std::string& name) {
  SimulatedScan scan;
  scan.name = name;
  scan.pose = pose;
  PointCloud& cloud = scan.cloud;
  cloud.sensor.origin = Eigen::Vector3d::Zero();
  cloud.sensor.view_direction = Eigen::Vector3d::UnitZ();
  RangeGrid grid;
  grid.rows = m.rows;
  grid.cols = m.cols;
  grid.index.assign(static_cast<size_t>(m.rows) * m.cols, -1);

  const double fx = m.focal_x(), fy = m.focal_y();
  const double min_cos = std::cos(m.max_incidence_deg * kDegToRad);
  const Eigen::Matrix3d rotation = pose.linear();
  const Eigen::Vector3d origin = pose.translation();
  std::mt19937_64 gen = sim::make_generator(m.seed, static_cast<uint64_t>(frame), sim::kDepthStream);

  for (int r = 0; r < m.rows; ++r) {
    for (int c = 0; c < m.cols; ++c) {
      const double drop_draw = sim::uniform01(gen);  // fixed draws per pixel
      const double noise_draw = sim::standard_normal(gen);
      const Eigen::Vector3d pixel_ray((c + 0.5 - 0.5 * m.cols) / fx, (0.5 * m.rows - r - 0.5) / fy, -1.0);
      const double ray_norm = pixel_ray.norm();  // range per unit depth
      const std::optional<RayHit> hit = caster.cast(origin, rotation * (pixel_ray / ray_norm));
      if (!hit) continue;
      const double depth = hit->range / ray_norm;
      if (depth < m.min_depth || depth > m.max_depth) continue;
      if (hit->cos_incidence < min_cos || drop_draw < m.dropout) continue;
      const double measured = depth + m.depth_sigma(depth) * noise_draw;
      grid.index[static_cast<size_t>(r) * m.cols + c] = static_cast<int32_t>(cloud.points.size());
      cloud.points.push_back((measured * pixel_ray).cast<float>());
    }
  }
  cloud.grid = std::move(grid);
  return scan;
}

}  // namespace

void DepthCameraModel::check() const {
  auto fail = [](const std::string& field, const std::string& rule, double value) {
    throw std::invalid_argument("depth camera model: " + field + " " + rule + " (got " + number(value) + ")");
  };
  if (rows < 1 || rows > 100000) fail("rows", "must lie in [1, 100000]", rows);
  if (cols < 1 || cols > 100000) fail("cols", "must lie in [1, 100000]", cols);
  if (!(horizontal_fov_deg > 0 && horizontal_fov_deg < 170))
    fail("horizontal_fov_deg", "must lie in (0, 170)", horizontal_fov_deg);
  if (!(vertical_fov_deg > 0 && vertical_fov_deg < 170))
    fail("vertical_fov_deg", "must lie in (0, 170)", vertical_fov_deg);
  if (!(min_depth >= 0 && std::isfinite(min_depth))) fail("min_depth", "must be >= 0", min_depth);
  if (!(max_depth > min_depth && std::isfinite(max_depth)))
    fail("max_depth", "must exceed min_depth (" + number(min_depth) + ")", max_depth);
  if (!(noise_sigma >= 0 && std::isfinite(noise_sigma))) fail("noise_sigma", "must be >= 0", noise_sigma);
  if (!(noise_quadratic >= 0 && std::isfinite(noise_quadratic)))
    fail("noise_quadratic", "must be >= 0", noise_quadratic);
  if (!(noise_offset >= 0 && std::isfinite(noise_offset))) fail("noise_offset", "must be >= 0", noise_offset);
  if (!(dropout >= 0 && dropout < 1)) fail("dropout", "must lie in [0, 1)", dropout);
  if (!(max_incidence_deg > 0 && max_incidence_deg <= 90))
    fail("max_incidence_deg", "must lie in (0, 90]", max_incidence_deg);
}

double DepthCameraModel::focal_x() const {
  return 0.5 * cols / std::tan(0.5 * horizontal_fov_deg * kDegToRad);
}
double DepthCameraModel::focal_y() const { return 0.5 * rows / std::tan(0.5 * vertical_fov_deg * kDegToRad); }

std::vector<SimulatedScan> simulate_depth_camera(const TriangleMesh& mesh, const DepthCameraModel& model,
                                                 const std::vector<Eigen::Isometry3d>& poses) {
  model.check();
  if (mesh.vertices.empty() || mesh.faces.empty()) throw std::invalid_argument("mesh is empty");
  const RayCaster caster(mesh);
  const std::vector<std::string> names = frame_names(static_cast<int>(poses.size()));
  std::vector<SimulatedScan> scans(poses.size());
  const int count = static_cast<int>(poses.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < count; ++i) scans[i] = simulate_frame(caster, model, poses[i], i, names[i]);
  return scans;
}

}  // namespace s2m
