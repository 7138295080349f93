// Open analytic scenes for the surface tests and the open-scene measurement: the inside of a box
// room with boxes on its floor, a long corridor open at both ends — sampled as oriented points
// (normals toward the free space where a sensor stands) with a known true surface to measure
// meshes against.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "stages/surface/merge.h"

namespace s2m::test {

// A flat rectangle origin + s u + t v (s, t in [0, 1]); `normal` is u x v or its opposite, the
// side the sensor sees.
struct SceneRect {
  Eigen::Vector3d origin, u, v, normal;
};

// A scene: the union of its rectangles, which meet only along their edges.
struct OpenScene {
  std::vector<SceneRect> rects;
  double area() const;
};

// Inside of a room size.x() x size.y() x size.z() (corner at the origin) with a door and a window
// left open in its walls and three boxes on the floor, all in proportion to the room (for
// 8 x 5 x 3: a 1 x 2 door, a 1.2 x 1 window, boxes up to 1.2 high).
OpenScene box_room(const Eigen::Vector3d& size);
// Floor, ceiling and side walls of a corridor along x (corner at the origin), open at both ends,
// with two doors left open in one side wall and two boxes on the floor. Without the ceiling: a
// street between two facades, as a vehicle's scanner sees it.
OpenScene corridor(double length, double width, double height, bool ceiling = true);

// Points on a grid of `spacing` on every rectangle, each moved by up to a quarter spacing along
// the surface and by Gaussian noise of `noise_sigma` along its normal. Normals exact (toward the
// free side). Deterministic for a seed.
surface::MergedCloud sample_scene(const OpenScene& scene, double spacing, double noise_sigma, uint64_t seed);

// Noise-free points on the surface at `spacing`: the reference for completeness.
std::vector<Eigen::Vector3f> scene_reference(const OpenScene& scene, double spacing);

// Distance from p to the true surface (the nearest rectangle).
double distance_to_scene(const OpenScene& scene, const Eigen::Vector3d& p);

}  // namespace s2m::test
