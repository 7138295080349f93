// Sensor trajectories through the test scenes (ground-truth poses) and odometry: the same poses
// with seeded noise on every frame-to-frame increment, a random walk like a real odometer's.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "tools/simulator/scenes.h"

namespace s2m {

// Every trajectory is a list of body -> world poses. The body frame is the LiDAR's scan frame:
// x forward, y left, z up, the sensor at its origin. camera_poses() turns them into the depth
// camera's frame (looking along -z, x right, y up) looking along the body's x.

// Straight down the corridor's centre line at `height` above the floor, facing +x, `spacing`
// apart, starting 2 m from the x = 0 end. Throws std::invalid_argument when frames < 1, spacing
// or height are out of range, or the last frame would come within 0.5 m of the far end.
std::vector<Eigen::Isometry3d> corridor_trajectory(const CorridorParams& corridor, int frames,
                                                   double spacing = 1.5, double height = 1.0);

// Along the street in the middle of the right-hand lane (street_lane_y), at `height` above the
// road (a roof-mounted LiDAR), facing +x, `spacing` apart, starting 5 m into the street. Throws like
// corridor_trajectory (the last frame must stay 5 m from the end).
std::vector<Eigen::Isometry3d> street_trajectory(const StreetParams& street, int frames, double spacing = 2.0,
                                                 double height = 1.8);
double street_lane_y(const StreetParams& street);  // -road_width / 4: the middle of the right lane

// A handheld sweep in the room: the sensor at `height` moves `spacing` per frame along a
// circular arc of radius 2 m (clamped to fit the room) about room_focus(), facing it, with seeded
// wobble of the aim (+-1.5 cm) and roll (+-1 deg) on every frame: small rotations between frames.
std::vector<Eigen::Isometry3d> room_trajectory(const RoomParams& room, int frames, double spacing = 0.05,
                                               double height = 1.4, uint64_t seed = 1);

// The scene's trajectory with its default spacing and height when those are 0.
std::vector<Eigen::Isometry3d> scene_trajectory(Scene scene, const CorridorParams& corridor,
                                                const RoomParams& room, const StreetParams& street,
                                                int frames, double spacing = 0, double height = 0,
                                                uint64_t seed = 1);

// The same sensor positions as camera poses: p_world = body * R * p_camera, where R maps the
// camera's -z onto body x, camera x onto body -y and camera y onto body z.
std::vector<Eigen::Isometry3d> camera_poses(const std::vector<Eigen::Isometry3d>& body_poses);

// Noise of one odometry increment, in the frame of the earlier pose.
struct OdometryNoise {
  double translation_sigma = 0.02;  // std of each translation component per frame, metres
  double rotation_sigma_deg = 1.0;  // std of each rotation-vector component per frame, degrees
  uint64_t seed = 1;

  void check() const;  // std::invalid_argument naming the field
};

// Poses an odometer would report: odometry[0] = truth[0], then
// odometry[i] = odometry[i-1] * (truth[i-1]^-1 truth[i]) * E_i, where E_i has a translation of
// three independent N(0, translation_sigma) components and the rotation exp([w]) with the
// components of w independent N(0, rotation_sigma). The errors accumulate: a random walk.
// Increment i draws from its own stream (seed, i), so a longer trajectory keeps the earlier poses.
std::vector<Eigen::Isometry3d> odometry_poses(const std::vector<Eigen::Isometry3d>& truth,
                                              const OdometryNoise& noise);

}  // namespace s2m
