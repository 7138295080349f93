// Trajectories through the scenes and seeded odometry (trajectory.h).
#include "tools/simulator/trajectory.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include "pipeline/core/math.h"
#include "tools/simulator/sim_random.h"
#include "tools/simulator/sim_text.h"

namespace s2m {

namespace {

using sim::number;

void check_common(const char* what, int frames, double spacing, double height) {
  if (frames < 1)
    throw std::invalid_argument(std::string(what) + ": frames must be >= 1 (got " + number(frames) + ")");
  if (!(spacing > 0 && std::isfinite(spacing)))
    throw std::invalid_argument(std::string(what) + ": spacing must be > 0 (got " + number(spacing) + ")");
  if (!(height > 0 && std::isfinite(height)))
    throw std::invalid_argument(std::string(what) + ": height must be > 0 (got " + number(height) + ")");
}

// Body pose at `position` facing `target`, z as close to world up as facing allows.
Eigen::Isometry3d facing(const Eigen::Vector3d& position, const Eigen::Vector3d& target) {
  const Eigen::Vector3d x = (target - position).normalized();
  const Eigen::Vector3d y = Eigen::Vector3d::UnitZ().cross(x).normalized();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear().col(0) = x;
  pose.linear().col(1) = y;
  pose.linear().col(2) = x.cross(y);
  pose.translation() = position;
  return pose;
}

std::vector<Eigen::Isometry3d> straight_line(const Eigen::Vector3d& start, int frames, double spacing) {
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < frames; ++i) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translation() = start + Eigen::Vector3d(i * spacing, 0, 0);
    poses.push_back(pose);
  }
  return poses;
}

}  // namespace

std::vector<Eigen::Isometry3d> corridor_trajectory(const CorridorParams& corridor, int frames, double spacing,
                                                   double height) {
  corridor.check();
  check_common("corridor trajectory", frames, spacing, height);
  if (height >= corridor.height) {
    throw std::invalid_argument("corridor trajectory: height must be below the ceiling (" +
                                number(corridor.height) + ", got " + number(height) + ")");
  }
  constexpr double kStart = 2.0;
  const double last = kStart + (frames - 1) * spacing;
  if (last > corridor.length - 0.5) {
    throw std::invalid_argument("corridor trajectory: " + number(frames) + " frames " + number(spacing) +
                                " m apart end at x = " + number(last) + ", past the corridor (length " +
                                number(corridor.length) + " m, last frame at most 0.5 m from the end)");
  }
  return straight_line(Eigen::Vector3d(kStart, 0, height), frames, spacing);
}

double street_lane_y(const StreetParams& street) { return -0.25 * street.road_width; }

std::vector<Eigen::Isometry3d> street_trajectory(const StreetParams& street, int frames, double spacing,
                                                 double height) {
  street.check();
  check_common("street trajectory", frames, spacing, height);
  constexpr double kStart = 5.0;
  const double last = kStart + (frames - 1) * spacing;
  if (last > street.length - 5.0) {
    throw std::invalid_argument("street trajectory: " + number(frames) + " frames " + number(spacing) +
                                " m apart end at x = " + number(last) + ", past the street (length " +
                                number(street.length) + " m, last frame at most 5 m from the end)");
  }
  return straight_line(Eigen::Vector3d(kStart, street_lane_y(street), height), frames, spacing);
}

std::vector<Eigen::Isometry3d> room_trajectory(const RoomParams& room, int frames, double spacing,
                                               double height, uint64_t seed) {
  room.check();
  check_common("room trajectory", frames, spacing, height);
  if (height >= room.height - 0.2) {
    throw std::invalid_argument("room trajectory: height must be at least 0.2 m below the ceiling (" +
                                number(room.height) + ", got " + number(height) + ")");
  }
  const Eigen::Vector3d focus = room_focus(room);
  // The arc stays 0.3 m inside the walls on the y = 0 side, the sensor looking toward +y.
  const double radius = std::min({2.0, focus.y() - 0.3, 0.5 * room.length - 0.3});
  const double span = (frames - 1) * spacing / radius;  // radians
  if (span > kPi) {
    throw std::invalid_argument("room trajectory: " + number(frames) + " frames " + number(spacing) +
                                " m apart do not fit on a half circle of radius " + number(radius) + " m");
  }
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < frames; ++i) {
    const double angle = -0.5 * kPi - 0.5 * span + i * spacing / radius;
    const Eigen::Vector3d position(focus.x() + radius * std::cos(angle), focus.y() + radius * std::sin(angle),
                                   height);
    std::mt19937_64 g = sim::make_generator(seed, static_cast<uint64_t>(i), sim::kPathStream);
    const Eigen::Vector3d aim_jitter(sim::uniform(g, -0.015, 0.015), sim::uniform(g, -0.015, 0.015),
                                     sim::uniform(g, -0.015, 0.015));
    const double roll = sim::uniform(g, -1, 1) * kDegToRad;
    Eigen::Isometry3d pose = facing(position, focus + aim_jitter);
    pose.linear() = pose.linear() * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()).toRotationMatrix();
    poses.push_back(pose);
  }
  return poses;
}

std::vector<Eigen::Isometry3d> scene_trajectory(Scene scene, const CorridorParams& corridor,
                                                const RoomParams& room, const StreetParams& street,
                                                int frames, double spacing, double height, uint64_t seed) {
  switch (scene) {
    case Scene::kCorridor:
      return corridor_trajectory(corridor, frames, spacing > 0 ? spacing : 1.5, height > 0 ? height : 1.0);
    case Scene::kRoom:
      return room_trajectory(room, frames, spacing > 0 ? spacing : 0.05, height > 0 ? height : 1.4, seed);
    case Scene::kStreet:
      return street_trajectory(street, frames, spacing > 0 ? spacing : 2.0, height > 0 ? height : 1.8);
  }
  throw std::invalid_argument("unknown scene");
}

std::vector<Eigen::Isometry3d> camera_poses(const std::vector<Eigen::Isometry3d>& body_poses) {
  Eigen::Matrix3d r;
  r.col(0) = -Eigen::Vector3d::UnitY();  // camera x (right) = body -y
  r.col(1) = Eigen::Vector3d::UnitZ();   // camera y (up) = body z
  r.col(2) = -Eigen::Vector3d::UnitX();  // camera z = body -x: the camera looks along body x
  Eigen::Isometry3d body_from_camera = Eigen::Isometry3d::Identity();
  body_from_camera.linear() = r;
  std::vector<Eigen::Isometry3d> out;
  out.reserve(body_poses.size());
  for (const auto& pose : body_poses) out.push_back(pose * body_from_camera);
  return out;
}

void OdometryNoise::check() const {
  if (!(translation_sigma >= 0 && std::isfinite(translation_sigma))) {
    throw std::invalid_argument("odometry noise: translation_sigma must be >= 0 (got " +
                                number(translation_sigma) + ")");
  }
  if (!(rotation_sigma_deg >= 0 && rotation_sigma_deg <= 30)) {
    throw std::invalid_argument("odometry noise: rotation_sigma_deg must lie in [0, 30] (got " +
                                number(rotation_sigma_deg) + ")");
  }
}

std::vector<Eigen::Isometry3d> odometry_poses(const std::vector<Eigen::Isometry3d>& truth,
                                              const OdometryNoise& noise) {
  noise.check();
  std::vector<Eigen::Isometry3d> out;
  out.reserve(truth.size());
  for (size_t i = 0; i < truth.size(); ++i) {
    if (i == 0) {
      out.push_back(truth[0]);
      continue;
    }
    std::mt19937_64 g = sim::make_generator(noise.seed, i, sim::kOdometryStream);
    Eigen::Vector3d t, w;
    for (int k = 0; k < 3; ++k) t[k] = noise.translation_sigma * sim::standard_normal(g);
    for (int k = 0; k < 3; ++k) w[k] = noise.rotation_sigma_deg * kDegToRad * sim::standard_normal(g);
    Eigen::Isometry3d error = Eigen::Isometry3d::Identity();
    if (w.norm() > 0) error.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    error.translation() = t;
    const Eigen::Isometry3d increment = truth[i - 1].inverse() * truth[i];
    out.push_back(out.back() * increment * error);
  }
  return out;
}

}  // namespace s2m
