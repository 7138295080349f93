// The virtual range scanner: a pinhole range camera ray-cast through a CGAL AABB tree, with
// seeded per-view noise so that every test gets the same scans on any machine and thread count.
#include "tools/simulator/simulator.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>
#include <stdexcept>

#include "pipeline/core/math.h"
#include "tools/simulator/ray_caster.h"
#include "tools/simulator/sim_random.h"

namespace s2m {

namespace {

using sim::kCellStream;
using sim::kGainStream;
using sim::kJitterStream;
using sim::make_generator;
using sim::standard_normal;
using sim::uniform01;

void bounding_sphere(const TriangleMesh& mesh, Eigen::Vector3d* centre, double* radius) {
  Eigen::Vector3d lo, hi;
  mesh_bounds(mesh, &lo, &hi);
  *centre = 0.5 * (lo + hi);
  double r = 0;
  for (const auto& v : mesh.vertices) r = std::max(r, (v - *centre).norm());
  *radius = r;
}

// Scan -> world pose of a scanner at `position` looking at `target`, image x along `right`.
Eigen::Isometry3d look_at(const Eigen::Vector3d& position, const Eigen::Vector3d& target,
                          const Eigen::Vector3d& up_hint) {
  const Eigen::Vector3d forward = (target - position).normalized();
  const Eigen::Vector3d z = -forward;  // the scanner looks along -z of its frame
  const Eigen::Vector3d x = forward.cross(up_hint).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear().col(0) = x;
  pose.linear().col(1) = y;
  pose.linear().col(2) = z;
  pose.translation() = position;
  return pose;
}

SimulatedScan simulate_view(const RayCaster& caster, const ScannerRig& rig, const Eigen::Isometry3d& pose,
                            int view_index, const std::string& name) {
  SimulatedScan scan;
  scan.name = name;
  scan.pose = pose;
  PointCloud& cloud = scan.cloud;
  RangeGrid grid;
  grid.rows = rig.rows;
  grid.cols = rig.cols;
  grid.index.assign(static_cast<size_t>(rig.rows) * rig.cols, -1);
  cloud.sensor.origin = Eigen::Vector3d::Zero();
  cloud.sensor.view_direction = Eigen::Vector3d::UnitZ();

  const double focal = 0.5 * rig.rows / std::tan(0.5 * rig.fov_deg * kDegToRad);  // pixels
  const double min_cos = std::cos(rig.max_incidence_deg * kDegToRad);
  const Eigen::Matrix3d rotation = pose.linear();
  const Eigen::Vector3d origin = pose.translation();
  std::mt19937_64 gen = make_generator(rig.seed, static_cast<uint64_t>(view_index), kCellStream);
  const bool textured = rig.texture_period > 0;
  const double gain = textured ? view_gain(rig, view_index) : 1.0;

  for (int r = 0; r < rig.rows; ++r) {
    for (int c = 0; c < rig.cols; ++c) {
      // Every cell consumes the same draws whether or not it hits, so a cell's noise depends
      // only on (seed, view, cell), not on what the other rays saw.
      const double drop_draw = uniform01(gen);
      const double noise_draw = standard_normal(gen);

      const Eigen::Vector3d dir_scan =
          Eigen::Vector3d((c + 0.5 - 0.5 * rig.cols) / focal, (0.5 * rig.rows - r - 0.5) / focal, -1.0)
              .normalized();
      const Eigen::Vector3d dir = rotation * dir_scan;
      const std::optional<RayHit> hit = caster.cast(origin, dir);
      if (!hit) continue;
      if (hit->cos_incidence < min_cos) continue;  // grazing: a real scanner gets no return
      if (drop_draw < rig.dropout) continue;
      const double measured = hit->range + rig.noise_sigma * noise_draw;
      grid.index[static_cast<size_t>(r) * rig.cols + c] = static_cast<int32_t>(cloud.points.size());
      cloud.points.push_back((measured * dir_scan).cast<float>());
      if (rig.store_normals) cloud.normals.push_back((rotation.transpose() * hit->normal).cast<float>());
      if (textured) {
        const Eigen::Vector3d c = (gain * texture_color(origin + hit->range * dir, rig.texture_period))
                                      .array()
                                      .round()
                                      .max(0.0)
                                      .min(255.0);
        cloud.colors.push_back(c.cast<uint8_t>());
      }
    }
  }
  cloud.grid = std::move(grid);
  return scan;
}

std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

void ScannerRig::check() const {
  auto fail = [](const std::string& field, const std::string& rule, double value) {
    throw std::invalid_argument("scanner rig: " + field + " " + rule + " (got " + number(value) + ")");
  };
  if (ring_views < 0) fail("ring_views", "must be >= 0", ring_views);
  if (view_count() < 1) fail("ring_views", "must be >= 1 when there is no top or bottom view", ring_views);
  if (!(std::abs(elevation_deg) <= 89)) fail("elevation_deg", "must lie in [-89, 89]", elevation_deg);
  if (!(distance >= 0) || !std::isfinite(distance))
    fail("distance", "must be >= 0 (0 = automatic)", distance);
  if (rows < 1 || rows > 100000) fail("rows", "must lie in [1, 100000]", rows);
  if (cols < 1 || cols > 100000) fail("cols", "must lie in [1, 100000]", cols);
  if (!(fov_deg > 0 && fov_deg < 170)) fail("fov_deg", "must lie in (0, 170)", fov_deg);
  if (!(noise_sigma >= 0) || !std::isfinite(noise_sigma)) fail("noise_sigma", "must be >= 0", noise_sigma);
  if (!(dropout >= 0 && dropout < 1)) fail("dropout", "must lie in [0, 1)", dropout);
  if (!(max_incidence_deg > 0 && max_incidence_deg <= 90)) {
    fail("max_incidence_deg", "must lie in (0, 90]", max_incidence_deg);
  }
  if (!(yaw_jitter_deg >= 0 && yaw_jitter_deg <= 180))
    fail("yaw_jitter_deg", "must lie in [0, 180]", yaw_jitter_deg);
  if (!(texture_period >= 0) || !std::isfinite(texture_period))
    fail("texture_period", "must be >= 0 (0 = no colour)", texture_period);
  if (!(gain_spread >= 0 && gain_spread < 1)) fail("gain_spread", "must lie in [0, 1)", gain_spread);
}

Eigen::Vector3d texture_color(const Eigen::Vector3d& world, double period) {
  const double k = 2.0 * kPi / period;
  return Eigen::Vector3d(127.5 + 100.0 * std::sin(k * world.x()),
                         127.5 + 100.0 * std::sin(k * world.y() + 1.0),
                         127.5 + 100.0 * std::sin(k * world.z() + 2.0));
}

double view_gain(const ScannerRig& rig, int view_index) {
  std::mt19937_64 gen = make_generator(rig.seed, static_cast<uint64_t>(view_index), kGainStream);
  return 1.0 + rig.gain_spread * sim::uniform(gen, -1.0, 1.0);
}

std::vector<Eigen::Isometry3d> rig_view_poses(const TriangleMesh& mesh, const ScannerRig& rig) {
  rig.check();
  Eigen::Vector3d centre;
  double radius = 0;
  bounding_sphere(mesh, &centre, &radius);
  const double distance = rig.distance > 0 ? rig.distance : 3.0 * radius;
  if (!(distance > radius)) {
    throw std::invalid_argument("scanner rig: distance (" + number(distance) +
                                ") must exceed the object's bounding radius (" + number(radius) + ")");
  }
  std::vector<Eigen::Isometry3d> poses;
  const double elevation = rig.elevation_deg * kDegToRad;
  for (int k = 0; k < rig.ring_views; ++k) {
    const double azimuth = 2.0 * kPi * k / rig.ring_views;
    const Eigen::Vector3d position =
        centre + distance * Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                                            std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
    poses.push_back(look_at(position, centre, Eigen::Vector3d::UnitZ()));
  }
  if (rig.top_view)
    poses.push_back(look_at(centre + distance * Eigen::Vector3d::UnitZ(), centre, Eigen::Vector3d::UnitY()));
  if (rig.bottom_view) {
    poses.push_back(look_at(centre - distance * Eigen::Vector3d::UnitZ(), centre, Eigen::Vector3d::UnitY()));
  }
  if (rig.yaw_jitter_deg > 0) {
    // A turntable that stops a little off: rotate the whole view about the vertical axis
    // through the centre. Own stream per view, so jitter leaves the range noise unchanged.
    for (size_t i = 0; i < poses.size(); ++i) {
      std::mt19937_64 gen = make_generator(rig.seed, i, kJitterStream);
      const double yaw = (2.0 * uniform01(gen) - 1.0) * rig.yaw_jitter_deg * kDegToRad;
      Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
      turn.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      turn.translation() = centre - turn.linear() * centre;
      poses[i] = turn * poses[i];
    }
  }
  return poses;
}

std::vector<std::string> view_names(int count) {
  int digits = 2;
  for (int n = 100; n < count; n *= 10) ++digits;
  std::vector<std::string> names;
  for (int i = 0; i < count; ++i) {
    std::string number = std::to_string(i);
    if (static_cast<int>(number.size()) < digits) number.insert(0, digits - number.size(), '0');
    names.push_back("view_" + number);
  }
  return names;
}

std::vector<SimulatedScan> simulate_scans_from_poses(const TriangleMesh& mesh, const ScannerRig& rig,
                                                     const std::vector<Eigen::Isometry3d>& poses) {
  rig.check();
  if (mesh.vertices.empty() || mesh.faces.empty()) throw std::invalid_argument("mesh is empty");
  const RayCaster caster(mesh);
  const std::vector<std::string> names = view_names(static_cast<int>(poses.size()));
  std::vector<SimulatedScan> scans(poses.size());
  const int count = static_cast<int>(poses.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < count; ++i) scans[i] = simulate_view(caster, rig, poses[i], i, names[i]);
  return scans;
}

std::vector<SimulatedScan> simulate_scans(const TriangleMesh& mesh, const ScannerRig& rig) {
  return simulate_scans_from_poses(mesh, rig, rig_view_poses(mesh, rig));
}

}  // namespace s2m
