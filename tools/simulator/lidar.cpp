// The virtual spinning LiDAR (lidar.h): one ray per beam and azimuth step through the RayCaster.
#include "tools/simulator/lidar.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "pipeline/core/math.h"
#include "tools/simulator/ray_caster.h"
#include "tools/simulator/sim_random.h"
#include "tools/simulator/sim_text.h"

namespace s2m {

namespace {

using sim::number;

SimulatedScan simulate_frame(const RayCaster& caster, const LidarModel& m, const Eigen::Isometry3d& pose,
                             int frame, const std::string& name) {
  SimulatedScan scan;
  scan.name = name;
  scan.pose = pose;
  PointCloud& cloud = scan.cloud;
  cloud.sensor.origin = Eigen::Vector3d::Zero();
  const int rows = m.beams, cols = m.azimuth_steps;
  RangeGrid grid;
  if (m.keep_grid) {
    grid.rows = rows;
    grid.cols = cols;
    grid.index.assign(static_cast<size_t>(rows) * cols, -1);
  }
  cloud.points.reserve(m.no_return == NoReturn::kZeroPoint ? static_cast<size_t>(rows) * cols : 0);

  // Unit ray directions in the scan frame, azimuth-major tables.
  std::vector<double> cos_az(cols), sin_az(cols);
  for (int a = 0; a < cols; ++a) {
    const double az = 2.0 * kPi * a / cols;
    cos_az[a] = std::cos(az);
    sin_az[a] = std::sin(az);
  }
  const double min_cos = std::cos(m.max_incidence_deg * kDegToRad);
  const Eigen::Matrix3d rotation = pose.linear();
  const Eigen::Vector3d origin = pose.translation();
  std::mt19937_64 gen = sim::make_generator(m.seed, static_cast<uint64_t>(frame), sim::kLidarStream);

  for (int r = 0; r < rows; ++r) {
    const double elevation = m.elevation_deg(rows - 1 - r) * kDegToRad;
    const double ce = std::cos(elevation), se = std::sin(elevation);
    for (int a = 0; a < cols; ++a) {
      // Fixed draws per cell: a cell's noise depends only on (seed, frame, cell).
      const double drop_draw = sim::uniform01(gen);
      const double noise_draw = sim::standard_normal(gen);
      const Eigen::Vector3d dir_scan(ce * cos_az[a], ce * sin_az[a], se);
      const std::optional<RayHit> hit = caster.cast(origin, rotation * dir_scan);
      const bool valid = hit && hit->range >= m.min_range && hit->range <= m.max_range &&
                         hit->cos_incidence >= min_cos && !(drop_draw < m.dropout);
      if (valid) {
        const double measured = hit->range + m.range_sigma(hit->range) * noise_draw;
        if (m.keep_grid)
          grid.index[static_cast<size_t>(r) * cols + a] = static_cast<int32_t>(cloud.points.size());
        cloud.points.push_back((measured * dir_scan).cast<float>());
      } else if (m.no_return == NoReturn::kZeroPoint) {
        cloud.points.push_back(Eigen::Vector3f::Zero());
      }
    }
  }
  if (m.keep_grid) cloud.grid = std::move(grid);
  return scan;
}

}  // namespace

void LidarModel::check() const {
  auto fail = [](const std::string& field, const std::string& rule, double value) {
    throw std::invalid_argument("lidar model: " + field + " " + rule + " (got " + number(value) + ")");
  };
  if (beams < 1 || beams > 1024) fail("beams", "must lie in [1, 1024]", beams);
  if (!(lowest_elevation_deg >= -89 && lowest_elevation_deg <= 89))
    fail("lowest_elevation_deg", "must lie in [-89, 89]", lowest_elevation_deg);
  if (!(highest_elevation_deg >= -89 && highest_elevation_deg <= 89))
    fail("highest_elevation_deg", "must lie in [-89, 89]", highest_elevation_deg);
  if (beams > 1 && !(highest_elevation_deg > lowest_elevation_deg)) {
    fail("highest_elevation_deg", "must exceed lowest_elevation_deg (" + number(lowest_elevation_deg) + ")",
         highest_elevation_deg);
  }
  if (azimuth_steps < 1 || azimuth_steps > 100000)
    fail("azimuth_steps", "must lie in [1, 100000]", azimuth_steps);
  if (!(min_range >= 0 && std::isfinite(min_range))) fail("min_range", "must be >= 0", min_range);
  if (!(max_range > min_range && std::isfinite(max_range)))
    fail("max_range", "must exceed min_range (" + number(min_range) + ")", max_range);
  if (!(noise_sigma >= 0 && std::isfinite(noise_sigma))) fail("noise_sigma", "must be >= 0", noise_sigma);
  if (!(noise_per_metre >= 0 && std::isfinite(noise_per_metre)))
    fail("noise_per_metre", "must be >= 0", noise_per_metre);
  if (!(dropout >= 0 && dropout < 1)) fail("dropout", "must lie in [0, 1)", dropout);
  if (!(max_incidence_deg > 0 && max_incidence_deg <= 90))
    fail("max_incidence_deg", "must lie in (0, 90]", max_incidence_deg);
}

double LidarModel::elevation_deg(int beam) const {
  if (beams == 1) return lowest_elevation_deg;
  return lowest_elevation_deg + beam * (highest_elevation_deg - lowest_elevation_deg) / (beams - 1);
}

std::vector<std::string> frame_names(int count) {
  int digits = 3;
  for (int n = 1000; n < count; n *= 10) ++digits;
  std::vector<std::string> names;
  for (int i = 0; i < count; ++i) {
    std::string number = std::to_string(i);
    if (static_cast<int>(number.size()) < digits) number.insert(0, digits - number.size(), '0');
    names.push_back("frame_" + number);
  }
  return names;
}

std::vector<SimulatedScan> simulate_lidar(const TriangleMesh& mesh, const LidarModel& model,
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
