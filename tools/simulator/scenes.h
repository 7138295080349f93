// Test scenes for the LiDAR and depth camera, as closed triangle meshes in metres: a long
// repetitive corridor, a cluttered room and an outdoor street, each the same for a given seed.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>

#include "pipeline/core/mesh.h"

namespace s2m {

// Building blocks. Every solid is closed and outward oriented, so rays hit it from outside, and a
// scene built of them has walls with two sides. Solids may overlap: a ray stops at the first face.

// A box of half extents `half` centred at `centre`, turned by `yaw_rad` about the vertical (z).
void add_box(TriangleMesh* mesh, const Eigen::Vector3d& centre, const Eigen::Vector3d& half,
             double yaw_rad = 0);
// The axis-aligned box [lo, hi] (every component lo < hi; std::invalid_argument otherwise).
void add_box_between(TriangleMesh* mesh, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);
// A vertical cylinder standing on `base_centre`, capped at both ends; `segments` >= 3 facets.
void add_cylinder(TriangleMesh* mesh, const Eigen::Vector3d& base_centre, double radius, double height,
                  int segments = 24);

// A straight corridor along +x with closed, recessed doors at equal spacing on both walls and
// nothing else: every stretch of it looks like every other, so scans along it constrain the motion
// along x only through the doors (registration's hard case). Inside: x in [0, length],
// y in [-width/2, width/2], z in [0, height]; walls, floor, ceiling and end walls are solid slabs.
struct CorridorParams {
  double length = 48;           // inner length along x, metres
  double width = 2.0;           // inner width (wall face to wall face), metres
  double height = 2.7;          // floor to ceiling, metres
  double wall_thickness = 0.2;  // thickness of walls, floor and ceiling slabs, metres
  double door_spacing = 4.0;    // door centre to door centre along each wall, metres
  double door_width = 0.9;      // opening width, metres (< door_spacing)
  double door_height = 2.1;     // opening height, metres (< height)
  double door_recess = 0.12;    // door leaf behind the wall face, metres (< wall_thickness)

  // Throws std::invalid_argument naming the first field out of range.
  void check() const;
  // Doors per wall: floor(length / door_spacing); door k is centred at x = (k + 1/2) door_spacing.
  int doors_per_wall() const;
};
TriangleMesh make_corridor(const CorridorParams& params);

// A furnished room: x in [0, length], y in [0, width], z in [0, height], with a table (box top on
// cylinder legs) and a vase and a book on it, a sofa (seat with a back on it), a cabinet with a box
// on it, a bookshelf, a bin and a floor lamp. Positions, turns and sizes vary with the seed.
struct RoomParams {
  double length = 6.0;          // inner size along x, metres (>= 4)
  double width = 5.0;           // inner size along y, metres (>= 4)
  double height = 3.0;          // floor to ceiling, metres (>= 2.2)
  double wall_thickness = 0.1;  // metres
  uint64_t seed = 1;            // furniture layout

  void check() const;  // std::invalid_argument naming the field
};
TriangleMesh make_room(const RoomParams& params);
// The point the room's furniture gathers around (the table's centre, at table height): where the
// handheld trajectory looks.
Eigen::Vector3d room_focus(const RoomParams& params);

// An outdoor street along +x: a ground slab, a road with sidewalks (kerbs 0.15 m high), rows of
// buildings on both sides whose facades step back and forth and carry recessed windows (each
// building with its own storey height, window pitch, size and recess depth), light
// poles on both sidewalks and parked cars (boxes) along both kerbs. The road is
// y in [-road_width/2, road_width/2] over x in [0, length]; the ground top is z = 0.
struct StreetParams {
  double length = 120;         // metres (>= 20)
  double road_width = 8;       // kerb to kerb, metres
  double sidewalk_width = 3;   // kerb to the nearest facade line, metres
  double pole_spacing = 15;    // nominal distance between poles along each sidewalk, metres
  double parking_share = 0.6;  // probability that a 6 m parking slot holds a car, [0, 1]
  uint64_t seed = 1;           // building widths, heights, setbacks; poles and cars

  void check() const;  // std::invalid_argument naming the field
};
TriangleMesh make_street(const StreetParams& params);

enum class Scene { kCorridor, kRoom, kStreet };
const char* scene_name(Scene scene);         // "corridor", "room", "street"
Scene parse_scene(const std::string& name);  // std::invalid_argument for another name

}  // namespace s2m
