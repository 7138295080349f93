// The test scenes (scenes.h): corridor, room and street built from closed boxes and cylinders.
#include "tools/simulator/scenes.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "pipeline/core/math.h"
#include "tools/simulator/sim_random.h"
#include "tools/simulator/sim_text.h"

namespace s2m {

namespace {

using sim::number;

[[noreturn]] void fail(const std::string& what, const std::string& field, const std::string& rule,
                       double value) {
  throw std::invalid_argument(what + ": " + field + " " + rule + " (got " + number(value) + ")");
}

void add_quad(TriangleMesh* mesh, int32_t a, int32_t b, int32_t c, int32_t d) {
  mesh->faces.push_back({a, b, c});
  mesh->faces.push_back({a, c, d});
}

// Rotation about z applied to a horizontal offset.
Eigen::Vector3d turn(const Eigen::Vector3d& v, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return Eigen::Vector3d(c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z());
}

}  // namespace

void add_box(TriangleMesh* mesh, const Eigen::Vector3d& centre, const Eigen::Vector3d& half, double yaw_rad) {
  if (!(half.minCoeff() > 0)) throw std::invalid_argument("add_box: half extents must be > 0");
  const int32_t base = static_cast<int32_t>(mesh->vertices.size());
  // Corner i has x = +half when bit 0 is set, y when bit 1, z when bit 2.
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d offset((i & 1) ? half.x() : -half.x(), (i & 2) ? half.y() : -half.y(),
                                 (i & 4) ? half.z() : -half.z());
    mesh->vertices.push_back(centre + turn(offset, yaw_rad));
  }
  // Counter-clockwise seen from outside: -x, +x, -y, +y, -z, +z.
  add_quad(mesh, base + 0, base + 4, base + 6, base + 2);
  add_quad(mesh, base + 1, base + 3, base + 7, base + 5);
  add_quad(mesh, base + 0, base + 1, base + 5, base + 4);
  add_quad(mesh, base + 2, base + 6, base + 7, base + 3);
  add_quad(mesh, base + 0, base + 2, base + 3, base + 1);
  add_quad(mesh, base + 4, base + 5, base + 7, base + 6);
}

void add_box_between(TriangleMesh* mesh, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  if (!((hi - lo).minCoeff() > 0))
    throw std::invalid_argument("add_box_between: needs lo < hi in x, y and z");
  add_box(mesh, 0.5 * (lo + hi), 0.5 * (hi - lo));
}

void add_cylinder(TriangleMesh* mesh, const Eigen::Vector3d& base_centre, double radius, double height,
                  int segments) {
  if (!(radius > 0) || !(height > 0) || segments < 3) {
    throw std::invalid_argument("add_cylinder: needs radius > 0, height > 0 and segments >= 3");
  }
  const int32_t base = static_cast<int32_t>(mesh->vertices.size());
  const Eigen::Vector3d up(0, 0, height);
  mesh->vertices.push_back(base_centre);       // base + 0: bottom centre
  mesh->vertices.push_back(base_centre + up);  // base + 1: top centre
  for (int i = 0; i < segments; ++i) {
    const double a = 2.0 * kPi * i / segments;
    const Eigen::Vector3d rim = base_centre + radius * Eigen::Vector3d(std::cos(a), std::sin(a), 0);
    mesh->vertices.push_back(rim);       // base + 2 + 2i: bottom rim
    mesh->vertices.push_back(rim + up);  // base + 3 + 2i: top rim
  }
  for (int i = 0; i < segments; ++i) {
    const int j = (i + 1) % segments;
    const int32_t b0 = base + 2 + 2 * i, t0 = b0 + 1, b1 = base + 2 + 2 * j, t1 = b1 + 1;
    add_quad(mesh, b0, b1, t1, t0);
    mesh->faces.push_back({base + 0, b1, b0});
    mesh->faces.push_back({base + 1, t0, t1});
  }
}

// --- corridor -------------------------------------------------------------------------------

void CorridorParams::check() const {
  const std::string what = "corridor";
  if (!(width > 0 && std::isfinite(width))) fail(what, "width", "must be > 0", width);
  if (!(height > 0 && std::isfinite(height))) fail(what, "height", "must be > 0", height);
  if (!(wall_thickness > 0 && std::isfinite(wall_thickness)))
    fail(what, "wall_thickness", "must be > 0", wall_thickness);
  if (!(door_spacing > 0 && std::isfinite(door_spacing)))
    fail(what, "door_spacing", "must be > 0", door_spacing);
  if (!(length >= door_spacing && std::isfinite(length)))
    fail(what, "length", "must be >= door_spacing (" + number(door_spacing) + ")", length);
  if (!(door_width > 0 && door_width < door_spacing))
    fail(what, "door_width", "must lie in (0, door_spacing)", door_width);
  if (!(door_height > 0 && door_height < height))
    fail(what, "door_height", "must lie in (0, height)", door_height);
  if (!(door_recess > 0 && door_recess < wall_thickness))
    fail(what, "door_recess", "must lie in (0, wall_thickness)", door_recess);
}

int CorridorParams::doors_per_wall() const { return static_cast<int>(std::floor(length / door_spacing)); }

TriangleMesh make_corridor(const CorridorParams& p) {
  p.check();
  TriangleMesh mesh;
  const double t = p.wall_thickness, hw = 0.5 * p.width, L = p.length, H = p.height;
  // Floor, ceiling and the two end walls span the whole footprint including the side walls.
  add_box_between(&mesh, {-t, -hw - t, -t}, {L + t, hw + t, 0});
  add_box_between(&mesh, {-t, -hw - t, H}, {L + t, hw + t, H + t});
  add_box_between(&mesh, {-t, -hw - t, 0}, {0, hw + t, H});
  add_box_between(&mesh, {L, -hw - t, 0}, {L + t, hw + t, H});
  const int doors = p.doors_per_wall();
  for (int side = -1; side <= 1; side += 2) {
    // The wall slab occupies |y| in [hw, hw + t] on this side.
    const double y_in = side * hw, y_out = side * (hw + t);
    const double y_lo = std::min(y_in, y_out), y_hi = std::max(y_in, y_out);
    double x = 0;  // start of the next solid wall piece
    for (int k = 0; k < doors; ++k) {
      const double centre = (k + 0.5) * p.door_spacing;
      const double a = centre - 0.5 * p.door_width, b = centre + 0.5 * p.door_width;
      add_box_between(&mesh, {x, y_lo, 0}, {a, y_hi, H});              // wall up to the opening
      add_box_between(&mesh, {a, y_lo, p.door_height}, {b, y_hi, H});  // lintel
      // The door leaf fills the back of the opening, door_recess behind the wall face.
      const double leaf_in = side * (hw + p.door_recess);
      add_box_between(&mesh, {a, std::min(leaf_in, y_out), 0}, {b, std::max(leaf_in, y_out), p.door_height});
      x = b;
    }
    add_box_between(&mesh, {x, y_lo, 0}, {L, y_hi, H});
  }
  return mesh;
}

// --- room -----------------------------------------------------------------------------------

void RoomParams::check() const {
  const std::string what = "room";
  if (!(length >= 4 && std::isfinite(length))) fail(what, "length", "must be >= 4 (metres)", length);
  if (!(width >= 4 && std::isfinite(width))) fail(what, "width", "must be >= 4 (metres)", width);
  if (!(height >= 2.2 && std::isfinite(height))) fail(what, "height", "must be >= 2.2 (metres)", height);
  if (!(wall_thickness > 0 && std::isfinite(wall_thickness)))
    fail(what, "wall_thickness", "must be > 0", wall_thickness);
}

namespace {

// The table's placement, shared by make_room and room_focus: the first draws of the layout.
struct TablePlacement {
  Eigen::Vector2d centre;
  double yaw = 0;
  double top_height = 0.75;  // top surface
};

TablePlacement place_table(const RoomParams& p, std::mt19937_64& g) {
  TablePlacement t;
  t.centre = Eigen::Vector2d(0.5 * p.length + sim::uniform(g, -0.2, 0.2),
                             0.5 * p.width + sim::uniform(g, -0.2, 0.2));
  t.yaw = sim::uniform(g, -10, 10) * kDegToRad;
  t.top_height = sim::uniform(g, 0.72, 0.78);
  return t;
}

}  // namespace

Eigen::Vector3d room_focus(const RoomParams& params) {
  params.check();
  std::mt19937_64 g = sim::make_generator(params.seed, 0, sim::kSceneStream);
  const TablePlacement t = place_table(params, g);
  return Eigen::Vector3d(t.centre.x(), t.centre.y(), t.top_height);
}

TriangleMesh make_room(const RoomParams& p) {
  p.check();
  TriangleMesh mesh;
  const double t = p.wall_thickness, L = p.length, W = p.width, H = p.height;
  add_box_between(&mesh, {-t, -t, -t}, {L + t, W + t, 0});     // floor
  add_box_between(&mesh, {-t, -t, H}, {L + t, W + t, H + t});  // ceiling
  add_box_between(&mesh, {-t, -t, 0}, {0, W + t, H});          // wall x = 0
  add_box_between(&mesh, {L, -t, 0}, {L + t, W + t, H});       // wall x = L
  add_box_between(&mesh, {0, -t, 0}, {L, 0, H});               // wall y = 0
  add_box_between(&mesh, {0, W, 0}, {L, W + t, H});            // wall y = W

  std::mt19937_64 g = sim::make_generator(p.seed, 0, sim::kSceneStream);
  auto jitter = [&](double amount) { return sim::uniform(g, -amount, amount); };
  auto scale = [&]() { return sim::uniform(g, 0.9, 1.1); };

  // Table: a top on four cylindrical legs, with a vase and a book on it.
  const TablePlacement table = place_table(p, g);
  const Eigen::Vector3d top_half(0.8 * scale(), 0.45 * scale(), 0.02);
  const Eigen::Vector3d top_centre(table.centre.x(), table.centre.y(), table.top_height - top_half.z());
  add_box(&mesh, top_centre, top_half, table.yaw);
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d corner((i & 1 ? 1 : -1) * (top_half.x() - 0.08),
                                 (i & 2 ? 1 : -1) * (top_half.y() - 0.08), 0);
    const Eigen::Vector3d foot =
        Eigen::Vector3d(table.centre.x(), table.centre.y(), 0) + turn(corner, table.yaw);
    add_cylinder(&mesh, foot, 0.03, table.top_height - 2 * top_half.z(), 12);
  }
  const Eigen::Vector3d vase_at(0.35 * top_half.x() + jitter(0.1), jitter(0.15), 0);
  add_cylinder(
      &mesh, Eigen::Vector3d(table.centre.x(), table.centre.y(), table.top_height) + turn(vase_at, table.yaw),
      0.06 * scale(), 0.28 * scale(), 20);
  const Eigen::Vector3d book_at(-0.4 * top_half.x() + jitter(0.1), jitter(0.1), 0.02);
  add_box(&mesh,
          Eigen::Vector3d(table.centre.x(), table.centre.y(), table.top_height) + turn(book_at, table.yaw),
          Eigen::Vector3d(0.12, 0.09, 0.02), table.yaw + jitter(30 * kDegToRad));

  // Sofa against the y = 0 wall: a seat with a back resting on its rear part.
  const double sofa_x = 0.5 * L + jitter(0.4), sofa_yaw = jitter(5 * kDegToRad);
  const Eigen::Vector3d seat_half(1.0 * scale(), 0.45, 0.22);
  const Eigen::Vector3d seat_centre(sofa_x, 0.15 + seat_half.y(), seat_half.z());
  add_box(&mesh, seat_centre, seat_half, sofa_yaw);
  add_box(&mesh, seat_centre + turn(Eigen::Vector3d(0, -seat_half.y() + 0.1, seat_half.z() + 0.2), sofa_yaw),
          Eigen::Vector3d(seat_half.x(), 0.1, 0.2), sofa_yaw);

  // Cabinet near the x = L wall with a box on it.
  const Eigen::Vector3d cab_half(0.25, 0.6 * scale(), 0.5 * scale());
  const Eigen::Vector3d cab_centre(L - 0.1 - cab_half.x(), 1.2 + jitter(0.3), cab_half.z());
  const double cab_yaw = jitter(4 * kDegToRad);
  add_box(&mesh, cab_centre, cab_half, cab_yaw);
  const Eigen::Vector3d crate_half(0.15 * scale(), 0.15 * scale(), 0.12 * scale());
  add_box(&mesh, cab_centre + Eigen::Vector3d(0, jitter(0.3), cab_half.z() + crate_half.z()), crate_half,
          cab_yaw + jitter(20 * kDegToRad));

  // Bookshelf against the y = W wall.
  const Eigen::Vector3d shelf_half(0.5 * scale(), 0.18, 0.95 * scale());
  add_box(&mesh, Eigen::Vector3d(1.2 + jitter(0.3), W - 0.05 - shelf_half.y(), shelf_half.z()), shelf_half,
          jitter(3 * kDegToRad));

  // A bin on the floor and a floor lamp (pole with a shade on it).
  add_cylinder(&mesh, Eigen::Vector3d(1.0 + jitter(0.2), 1.0 + jitter(0.2), 0), 0.15 * scale(), 0.4 * scale(),
               20);
  const Eigen::Vector3d lamp(L - 0.6 + jitter(0.15), W - 0.6 + jitter(0.15), 0);
  const double pole = 1.5 * scale();
  add_cylinder(&mesh, lamp, 0.02, pole, 10);
  add_cylinder(&mesh, lamp + Eigen::Vector3d(0, 0, pole), 0.2, 0.25, 24);
  return mesh;
}

// --- street ---------------------------------------------------------------------------------

void StreetParams::check() const {
  const std::string what = "street";
  if (!(length >= 20 && std::isfinite(length))) fail(what, "length", "must be >= 20 (metres)", length);
  if (!(road_width >= 4 && std::isfinite(road_width)))
    fail(what, "road_width", "must be >= 4 (metres)", road_width);
  if (!(sidewalk_width >= 1 && std::isfinite(sidewalk_width)))
    fail(what, "sidewalk_width", "must be >= 1 (metres)", sidewalk_width);
  if (!(pole_spacing >= 2 && std::isfinite(pole_spacing)))
    fail(what, "pole_spacing", "must be >= 2 (metres)", pole_spacing);
  if (!(parking_share >= 0 && parking_share <= 1))
    fail(what, "parking_share", "must lie in [0, 1]", parking_share);
}

namespace {

// One building's facade rhythm: each building has its own, as in a real street, so that a
// facade does not repeat at the next building's pitch.
struct Facade {
  double storey = 3.0;         // storey height, metres
  double bay = 2.5;            // nominal window column pitch, metres
  double window_width = 1.2;   // metres
  double window_height = 1.5;  // metres
  double sill = 0.9;           // window bottom above the storey floor, metres
  double recess = 0.25;        // window recess behind the facade face, metres
};

Facade random_facade(std::mt19937_64& g) {
  Facade f;
  f.storey = sim::uniform(g, 2.8, 3.6);
  f.bay = sim::uniform(g, 2.0, 4.0);
  f.window_width = sim::uniform(g, 0.4, 0.7) * f.bay;
  f.window_height = sim::uniform(g, 1.2, 1.8);
  f.sill = sim::uniform(g, 0.6, 1.0);
  f.recess = sim::uniform(g, 0.15, 0.35);
  return f;
}

// One building on one side: facade face at |y| = face over x in [x0, x1]. The body sits
// f.recess behind the face; piers and spandrels in front of it leave the windows recessed.
void add_building(TriangleMesh* mesh, int side, double x0, double x1, double face, double height,
                  double depth, const Facade& f) {
  auto slab = [&](double a, double b, double z0, double z1, double near, double far) {
    const double y0 = side * near, y1 = side * far;
    add_box_between(mesh, {a, std::min(y0, y1), z0}, {b, std::max(y0, y1), z1});
  };
  slab(x0, x1, 0, height, face + f.recess, face + depth);  // body
  const int bays = std::max(1, static_cast<int>(std::floor((x1 - x0) / f.bay)));
  const double bay = (x1 - x0) / bays;
  const double pier =
      0.5 * (bay - std::min(f.window_width, 0.7 * bay));  // a narrow building: narrower windows
  for (int i = 0; i <= bays; ++i) {                       // piers: full height, between the window columns
    const double at = x0 + i * bay;
    slab(std::max(x0, at - pier), std::min(x1, at + pier), 0, height, face, face + f.recess);
  }
  // Spandrels: the ground storey is solid; above it, a strip between each window row and the next.
  double z = 0;
  for (int storey = 1;; ++storey) {
    const double sill = storey * f.storey + f.sill;
    if (sill + f.window_height > height - 0.3) break;
    slab(x0, x1, z, sill, face, face + f.recess);
    z = sill + f.window_height;
  }
  slab(x0, x1, z, height, face, face + f.recess);
}

}  // namespace

TriangleMesh make_street(const StreetParams& p) {
  p.check();
  TriangleMesh mesh;
  const double L = p.length, half_road = 0.5 * p.road_width, facade = half_road + p.sidewalk_width;
  constexpr double kMargin = 15;  // buildings and ground run past both ends of the street
  add_box_between(&mesh, {-kMargin - 20, -facade - 40, -0.3}, {L + kMargin + 20, facade + 40, 0});  // ground
  std::mt19937_64 g = sim::make_generator(p.seed, 0, sim::kSceneStream);
  for (int side = -1; side <= 1; side += 2) {
    // Sidewalk with its kerb.
    const double y0 = side * half_road, y1 = side * facade;
    add_box_between(&mesh, {-kMargin, std::min(y0, y1), 0}, {L + kMargin, std::max(y0, y1), 0.15});
    // Buildings, edge to edge, each with its own width, height and setback.
    for (double x = -kMargin; x < L + kMargin;) {
      const double w = sim::uniform(g, 8, 20);
      // The last building takes what is left rather than leave a sliver.
      const double end = x + w > L + kMargin - 8 ? L + kMargin : x + w;
      const double setback = sim::uniform(g, 0, 1.5), height = sim::uniform(g, 8, 20),
                   depth = sim::uniform(g, 8, 14);
      add_building(&mesh, side, x, end, facade + setback, height, depth, random_facade(g));
      x = end;
    }
    // Light poles on the sidewalk, 0.6 m from the kerb, each with an arm over the road.
    for (double x = 0.5 * p.pole_spacing; x < L; x += p.pole_spacing) {
      const Eigen::Vector3d foot(x + sim::uniform(g, -1, 1), side * (half_road + 0.6), 0.15);
      add_cylinder(&mesh, foot, 0.08, 6.0, 16);
      add_box(&mesh, foot + Eigen::Vector3d(0, -side * 0.8, 5.9), Eigen::Vector3d(0.05, 0.8, 0.05));
    }
    // Parked cars along the kerb: a body and a cabin on it, in 6 m slots.
    for (double x = 3; x + 3 <= L; x += 6) {
      const double occupied = sim::uniform01(g), dx = sim::uniform(g, -0.5, 0.5),
                   yaw = sim::uniform(g, -3, 3) * kDegToRad;
      const double body_length = sim::uniform(g, 4.0, 4.8);
      if (occupied >= p.parking_share) continue;
      const Eigen::Vector3d centre(x + dx, side * (half_road - 1.1), 0.6);
      add_box(&mesh, centre, Eigen::Vector3d(0.5 * body_length, 0.9, 0.45), yaw);
      add_box(&mesh, centre + turn(Eigen::Vector3d(-0.1 * body_length, 0, 0.7), yaw),
              Eigen::Vector3d(0.27 * body_length, 0.8, 0.25), yaw);
    }
  }
  return mesh;
}

const char* scene_name(Scene scene) {
  switch (scene) {
    case Scene::kCorridor:
      return "corridor";
    case Scene::kRoom:
      return "room";
    case Scene::kStreet:
      return "street";
  }
  return "?";
}

Scene parse_scene(const std::string& name) {
  for (Scene s : {Scene::kCorridor, Scene::kRoom, Scene::kStreet}) {
    if (name == scene_name(s)) return s;
  }
  throw std::invalid_argument("unknown scene '" + name + "' (expected corridor, room or street)");
}

}  // namespace s2m
