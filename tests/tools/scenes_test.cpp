// Tests of the test scenes, measured on the meshes by casting rays: the corridor's length, width,
// height, door count and spacing and its lack of clutter; the room's size and furniture; the
// street's length, facades, poles and cars; closed building blocks; determinism.
#include "tools/simulator/scenes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>

#include "tools/simulator/ray_caster.h"
#include "tools/simulator/shapes.h"  // mesh_bounds

namespace s2m {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Signed volume by the divergence theorem: the solid's volume when closed and outward oriented.
double signed_volume(const TriangleMesh& m) {
  double v = 0;
  for (const auto& f : m.faces) v += m.vertices[f[0]].dot(m.vertices[f[1]].cross(m.vertices[f[2]])) / 6;
  return v;
}

// Every edge is used exactly twice, once in each direction: closed and consistently oriented.
bool closed_and_oriented(const TriangleMesh& m) {
  std::multiset<std::pair<int, int>> edges;
  for (const auto& f : m.faces)
    for (int k = 0; k < 3; ++k) edges.insert({f[k], f[(k + 1) % 3]});
  for (const auto& [a, b] : edges)
    if (edges.count({a, b}) != 1 || edges.count({b, a}) != 1) return false;
  return true;
}

double range_along(const RayCaster& caster, const Eigen::Vector3d& from, const Eigen::Vector3d& dir) {
  const auto hit = caster.cast(from, dir.normalized());
  return hit ? hit->range : -1;
}

TEST(ScenesTest, BuildingBlocksAreClosedWithTheRightVolume) {
  TriangleMesh box;
  add_box(&box, Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(0.5, 1, 1.5), 0.7);
  EXPECT_EQ(box.faces.size(), 12u);
  EXPECT_TRUE(closed_and_oriented(box));
  EXPECT_NEAR(signed_volume(box), 1 * 2 * 3, 1e-12);
  TriangleMesh between;
  add_box_between(&between, Eigen::Vector3d(-1, 0, 2), Eigen::Vector3d(3, 0.5, 2.25));
  EXPECT_NEAR(signed_volume(between), 4 * 0.5 * 0.25, 1e-12);
  EXPECT_THROW(add_box_between(&between, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 1)),
               std::invalid_argument);
  TriangleMesh cylinder;
  add_cylinder(&cylinder, Eigen::Vector3d(0, 0, 1), 0.5, 2, 16);
  EXPECT_TRUE(closed_and_oriented(cylinder));
  // A prism on the inscribed 16-gon: (n/2) sin(2 pi / n) r^2 h.
  EXPECT_NEAR(signed_volume(cylinder), 8 * std::sin(2 * kPi / 16) * 0.25 * 2, 1e-12);
}

TEST(ScenesTest, CorridorHasTheSpecifiedSizeAndDoors) {
  const CorridorParams p;  // 48 x 2 x 2.7 m, doors every 4 m
  ASSERT_GE(p.length, 40);
  const TriangleMesh mesh = make_corridor(p);
  const RayCaster caster(mesh);
  const Eigen::Vector3d x(1, 0, 0), y(0, 1, 0), z(0, 0, 1);
  // Length and height from inside.
  const Eigen::Vector3d inside(7.3, 0.2, 1.1);
  EXPECT_NEAR(range_along(caster, inside, x) + range_along(caster, inside, -x), p.length, 1e-9);
  EXPECT_NEAR(range_along(caster, inside, z) + range_along(caster, inside, -z), p.height, 1e-9);
  // Every 1 cm along the corridor at 1 m height (between edges: a ray in a face's plane gets no
  // return): across it is either wall (width / 2 from the centre line) or a door (width / 2 +
  // recess); nothing else, so no clutter anywhere.
  for (int side = -1; side <= 1; side += 2) {
    std::vector<double> door_starts, door_ends;
    bool in_door = false;
    for (int i = 0; i < static_cast<int>(p.length * 100); ++i) {
      const double at = i * 0.01 + 0.005;
      const double r = range_along(caster, Eigen::Vector3d(at, 0, 1.0), side * y);
      const bool wall = std::abs(r - 0.5 * p.width) < 1e-9;
      const bool door = std::abs(r - 0.5 * p.width - p.door_recess) < 1e-9;
      ASSERT_TRUE(wall || door) << "x = " << at << " side " << side << ": range " << r;
      if (door && !in_door) door_starts.push_back(at);
      if (!door && in_door) door_ends.push_back(at);
      in_door = door;
    }
    ASSERT_EQ(door_starts.size(), 12u) << side;  // floor(48 / 4)
    ASSERT_EQ(door_ends.size(), 12u) << side;
    for (size_t k = 0; k < door_starts.size(); ++k) {
      EXPECT_NEAR(door_ends[k] - door_starts[k], p.door_width, 0.011) << k;
      const double centre = 0.5 * (door_starts[k] + door_ends[k]);
      EXPECT_NEAR(centre, (k + 0.5) * p.door_spacing, 0.011) << k;
      if (k > 0) {
        EXPECT_NEAR(centre - 0.5 * (door_starts[k - 1] + door_ends[k - 1]), p.door_spacing, 0.011);
      }
    }
    // Door height: above the opening there is wall again.
    EXPECT_NEAR(range_along(caster, Eigen::Vector3d(2.0, 0, p.door_height - 0.05), side * y),
                0.5 * p.width + p.door_recess, 1e-9);
    EXPECT_NEAR(range_along(caster, Eigen::Vector3d(2.0, 0, p.door_height + 0.05), side * y), 0.5 * p.width,
                1e-9);
  }
  EXPECT_EQ(p.doors_per_wall(), 12);
}

TEST(ScenesTest, CorridorIsClosedFromInside) {
  const RayCaster caster(make_corridor(CorridorParams()));
  // Rays in many directions from points inside: every one hits a surface within the corridor.
  for (double at : {0.5, 13.0, 30.7, 47.5}) {
    for (int i = 0; i < 200; ++i) {
      const double a = 2 * kPi * i / 200, e = kPi * (i % 17) / 17 - 0.5 * kPi;
      const Eigen::Vector3d dir(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
      const double r = range_along(caster, Eigen::Vector3d(at, 0.1, 1.3), dir);
      ASSERT_GT(r, 0) << at << " " << i;
      ASSERT_LT(r, 49) << at << " " << i;
    }
  }
}

TEST(ScenesTest, CorridorCheckNamesTheBadField) {
  CorridorParams p;
  p.door_recess = p.wall_thickness;
  try {
    make_corridor(p);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("door_recess"), std::string::npos) << e.what();
  }
  p = CorridorParams();
  p.door_width = p.door_spacing;
  EXPECT_THROW(p.check(), std::invalid_argument);
}

TEST(ScenesTest, RoomHasItsSizeAndFurnitureOnFloorAndOnOtherFurniture) {
  const RoomParams p;  // 6 x 5 x 3 m
  const TriangleMesh mesh = make_room(p);
  const RayCaster caster(mesh);
  // Room size along a clear line near the ceiling.
  const Eigen::Vector3d high(2.5, 2.5, 2.8);
  EXPECT_NEAR(range_along(caster, high, {1, 0, 0}) + range_along(caster, high, {-1, 0, 0}), p.length, 1e-9);
  EXPECT_NEAR(range_along(caster, high, {0, 1, 0}) + range_along(caster, high, {0, -1, 0}), p.width, 1e-9);
  EXPECT_NEAR(
      range_along(caster, high, {0, 0, 1}) + range_along(caster, Eigen::Vector3d(0.3, 0.3, 2.8), {0, 0, -1}),
      p.height, 1e-9);
  // The table's centre is where room_focus says.
  const Eigen::Vector3d focus = room_focus(p);
  EXPECT_NEAR(2.9 - range_along(caster, Eigen::Vector3d(focus.x(), focus.y(), 2.9), {0, 0, -1}), focus.z(),
              1e-9);
  // Looking down on a 2 cm grid: the floor shows between the furniture, and the tops seen lie at
  // many heights: seat, table, sofa back, cabinet, things on the table and on the cabinet, ...
  std::set<long> heights;  // in mm
  int floor_cells = 0, cells = 0;
  for (double x = 0.01; x < p.length; x += 0.02) {
    for (double y = 0.01; y < p.width; y += 0.02) {
      const double top = 2.95 - range_along(caster, Eigen::Vector3d(x, y, 2.95), {0, 0, -1});
      ++cells;
      if (std::abs(top) < 1e-9) ++floor_cells;
      heights.insert(std::lround(top * 1000));
    }
  }
  EXPECT_GT(floor_cells, 0.5 * cells);  // a room, not a store
  EXPECT_LT(floor_cells, 0.95 * cells);
  EXPECT_GE(heights.size(), 9u) << "distinct top heights";
  EXPECT_GT(*heights.rbegin(), focus.z() * 1000 + 100);  // something stands above the table
}

TEST(ScenesTest, RoomLayoutDependsOnlyOnTheSeed) {
  RoomParams p;
  const TriangleMesh a = make_room(p), b = make_room(p);
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.faces, b.faces);
  p.seed = 9;
  const TriangleMesh c = make_room(p);
  EXPECT_EQ(a.faces.size(), c.faces.size());
  EXPECT_NE(a.vertices, c.vertices);
}

TEST(ScenesTest, StreetIsLongWithFacadesPolesAndCars) {
  const StreetParams p;
  ASSERT_GE(p.length, 100);
  const TriangleMesh mesh = make_street(p);
  const RayCaster caster(mesh);
  const double half_road = 0.5 * p.road_width, facade = half_road + p.sidewalk_width;
  std::set<long> facade_depths;  // in cm
  for (int side = -1; side <= 1; side += 2) {
    for (double x = 0; x <= p.length; x += 0.5) {
      // Across the street at 7 m height (above cars, poles and their arms, below the lowest
      // roof): a facade, set back by 0 to 1.5 m, or its window recesses 0.15-0.35 m deeper.
      const double r = range_along(caster, Eigen::Vector3d(x, 0, 7.0), Eigen::Vector3d(0, side, 0));
      ASSERT_GE(r, facade - 1e-9) << x << " " << side;
      ASSERT_LE(r, facade + 1.5 + 0.35 + 1e-9) << x << " " << side;
      facade_depths.insert(std::lround(100 * (r - facade)));
      // The ground: the road's top is z = 0.
      ASSERT_NEAR(range_along(caster, Eigen::Vector3d(x, side * 0.5, 5.0), {0, 0, -1}), 5.0, 1e-9);
    }
  }
  EXPECT_GE(facade_depths.size(), 10u);  // setbacks and windows: depth varies
  // Poles: looking along each sidewalk's pole line at 3 m height, the first pole is near
  // x = pole_spacing / 2 (placed within +-1 m, radius 0.08 m).
  for (int side = -1; side <= 1; side += 2) {
    const double r = range_along(caster, Eigen::Vector3d(-2, side * (half_road + 0.6), 3.0), {1, 0, 0});
    EXPECT_GT(r, 2 + 0.5 * p.pole_spacing - 1.1) << side;
    EXPECT_LT(r, 2 + 0.5 * p.pole_spacing + 1.0) << side;
  }
  // Cars: looking down on the parking lines, some of it is car roofs (above 1 m), some road.
  for (int side = -1; side <= 1; side += 2) {
    int car = 0, road = 0;
    for (double x = 0; x < p.length; x += 0.25) {
      const double top =
          5.0 - range_along(caster, Eigen::Vector3d(x, side * (half_road - 1.1), 5.0), {0, 0, -1});
      if (top > 1.0) ++car;
      if (std::abs(top) < 1e-9) ++road;
    }
    EXPECT_GT(car, 40) << side;
    EXPECT_GT(road, 40) << side;
  }
}

TEST(ScenesTest, StreetLayoutDependsOnlyOnTheSeed) {
  StreetParams p;
  const TriangleMesh a = make_street(p), b = make_street(p);
  EXPECT_EQ(a.vertices, b.vertices);
  p.seed = 3;
  EXPECT_NE(a.vertices, make_street(p).vertices);
  p.length = 10;
  EXPECT_THROW(make_street(p), std::invalid_argument);
}

TEST(ScenesTest, EverySeedGivesAValidLayout) {
  // Random sizes never produce a degenerate solid (add_box_between would throw), and the
  // sizes stay those of a street and a room.
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    StreetParams street;
    street.seed = seed;
    RoomParams room;
    room.seed = seed;
    TriangleMesh a, b;
    ASSERT_NO_THROW(a = make_street(street)) << seed;
    ASSERT_NO_THROW(b = make_room(room)) << seed;
    Eigen::Vector3d lo, hi;
    mesh_bounds(a, &lo, &hi);
    EXPECT_GE(hi.x() - lo.x(), street.length) << seed;
    EXPECT_LE(hi.z(), 20.0 + 1e-9) << seed;  // the tallest building
    mesh_bounds(b, &lo, &hi);
    EXPECT_NEAR(hi.x() - lo.x(), room.length + 2 * room.wall_thickness, 1e-9) << seed;
  }
}

TEST(ScenesTest, SceneNamesRoundTrip) {
  for (Scene s : {Scene::kCorridor, Scene::kRoom, Scene::kStreet}) EXPECT_EQ(parse_scene(scene_name(s)), s);
  EXPECT_THROW(parse_scene("forest"), std::invalid_argument);
}

}  // namespace
}  // namespace s2m
