// Open analytic scenes (box room, corridor) as rectangles, their oriented samples and the
// distance to them (see open_scenes.h).
#include "tests/stages/surface/open_scenes.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>

namespace s2m::test {

namespace {

// A hole in a rectangle, in its (s, t) parameters: [s0, s1] x [t0, t1].
using Hole = std::array<double, 4>;

// Adds the rectangle origin + s U + t V less its holes, as the cells of the grid that the holes'
// edges cut it into (holes must not overlap). `toward` picks the side the normal faces.
void add_rect(OpenScene* scene, const Eigen::Vector3d& origin, const Eigen::Vector3d& U,
              const Eigen::Vector3d& V, const Eigen::Vector3d& toward, const std::vector<Hole>& holes = {}) {
  Eigen::Vector3d normal = U.cross(V).normalized();
  if (normal.dot(toward) < 0) normal = -normal;
  std::vector<double> s = {0, 1}, t = {0, 1};
  for (const Hole& h : holes) {
    s.insert(s.end(), {h[0], h[1]});
    t.insert(t.end(), {h[2], h[3]});
  }
  for (auto* cuts : {&s, &t}) {
    std::sort(cuts->begin(), cuts->end());
    cuts->erase(std::unique(cuts->begin(), cuts->end()), cuts->end());
  }
  for (size_t i = 0; i + 1 < s.size(); ++i) {
    for (size_t j = 0; j + 1 < t.size(); ++j) {
      const double sc = 0.5 * (s[i] + s[i + 1]), tc = 0.5 * (t[j] + t[j + 1]);
      bool open = false;
      for (const Hole& h : holes) open = open || (sc > h[0] && sc < h[1] && tc > h[2] && tc < h[3]);
      if (open) continue;
      scene->rects.push_back(
          {origin + s[i] * U + t[j] * V, (s[i + 1] - s[i]) * U, (t[j + 1] - t[j]) * V, normal});
    }
  }
}

// A box standing on z = 0 over [x0, x1] x [y0, y1], height h: its top and four sides, facing out.
void add_box(OpenScene* scene, double x0, double x1, double y0, double y1, double h) {
  const Eigen::Vector3d X(x1 - x0, 0, 0), Y(0, y1 - y0, 0), Z(0, 0, h);
  add_rect(scene, Eigen::Vector3d(x0, y0, h), X, Y, Eigen::Vector3d::UnitZ());
  add_rect(scene, Eigen::Vector3d(x0, y0, 0), Y, Z, -Eigen::Vector3d::UnitX());
  add_rect(scene, Eigen::Vector3d(x1, y0, 0), Y, Z, Eigen::Vector3d::UnitX());
  add_rect(scene, Eigen::Vector3d(x0, y0, 0), X, Z, -Eigen::Vector3d::UnitY());
  add_rect(scene, Eigen::Vector3d(x0, y1, 0), X, Z, Eigen::Vector3d::UnitY());
}

double distance_to_rect(const SceneRect& r, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p - r.origin;
  const double s = std::clamp(d.dot(r.u) / r.u.squaredNorm(), 0.0, 1.0);
  const double t = std::clamp(d.dot(r.v) / r.v.squaredNorm(), 0.0, 1.0);
  return (d - s * r.u - t * r.v).norm();
}

// Calls visit(point on the rectangle, normal) for a grid of about `spacing` over each rectangle,
// the grid cells' centres moved by `jitter` (s, t offsets in cells) when given.
template <typename Visit>
void grid_points(const OpenScene& scene, double spacing, Visit visit) {
  for (const SceneRect& r : scene.rects) {
    const int ns = std::max(1, static_cast<int>(std::lround(r.u.norm() / spacing)));
    const int nt = std::max(1, static_cast<int>(std::lround(r.v.norm() / spacing)));
    for (int i = 0; i < ns; ++i) {
      for (int j = 0; j < nt; ++j) visit(r, (i + 0.5) / ns, (j + 0.5) / nt, 1.0 / ns, 1.0 / nt);
    }
  }
}

}  // namespace

double OpenScene::area() const {
  double a = 0;
  for (const SceneRect& r : rects) a += r.u.cross(r.v).norm();
  return a;
}

OpenScene box_room(const Eigen::Vector3d& size) {
  const double L = size.x(), W = size.y(), H = size.z();
  OpenScene scene;
  struct Box {
    double x0, x1, y0, y1, h;
  };
  const Box boxes[3] = {{0.15 * L, 0.30 * L, 0.55 * W, 0.75 * W, 0.25 * H},
                        {0.55 * L, 0.625 * L, 0.20 * W, 0.32 * W, 0.40 * H},
                        {0.70 * L, 0.95 * L, 0.75 * W, 0.85 * W, 0.30 * H}};
  std::vector<Hole> footprints;
  for (const Box& b : boxes) {
    footprints.push_back({b.x0 / L, b.x1 / L, b.y0 / W, b.y1 / W});
    add_box(&scene, b.x0, b.x1, b.y0, b.y1, b.h);
  }
  const Eigen::Vector3d X(L, 0, 0), Y(0, W, 0), Z(0, 0, H);
  add_rect(&scene, Eigen::Vector3d::Zero(), X, Y, Eigen::Vector3d::UnitZ(), footprints);  // floor
  add_rect(&scene, Z, X, Y, -Eigen::Vector3d::UnitZ());                                   // ceiling
  add_rect(&scene, Eigen::Vector3d::Zero(), X, Z, Eigen::Vector3d::UnitY(),
           {{0.2, 0.325, 0.0, 2.0 / 3.0}});  // door
  add_rect(&scene, Y, X, Z, -Eigen::Vector3d::UnitY());
  add_rect(&scene, Eigen::Vector3d::Zero(), Y, Z, Eigen::Vector3d::UnitX(),
           {{0.4, 0.64, 1.0 / 3.0, 2.0 / 3.0}});  // window
  add_rect(&scene, X, Y, Z, -Eigen::Vector3d::UnitX());
  return scene;
}

OpenScene corridor(double length, double width, double height, bool ceiling) {
  const double L = length, W = width, H = height;
  OpenScene scene;
  const double bx[2][5] = {{0.2 * L, 0.2 * L + 0.4 * W, 0.6 * W, 0.9 * W, 0.3 * H},
                           {0.55 * L, 0.55 * L + 0.6 * W, 0.1 * W, 0.4 * W, 0.2 * H}};
  std::vector<Hole> footprints;
  for (const auto& b : bx) {
    footprints.push_back({b[0] / L, b[1] / L, b[2] / W, b[3] / W});
    add_box(&scene, b[0], b[1], b[2], b[3], b[4]);
  }
  const double door = 0.5 * W / L;
  const Eigen::Vector3d X(L, 0, 0), Y(0, W, 0), Z(0, 0, H);
  add_rect(&scene, Eigen::Vector3d::Zero(), X, Y, Eigen::Vector3d::UnitZ(), footprints);
  if (ceiling) add_rect(&scene, Z, X, Y, -Eigen::Vector3d::UnitZ());
  add_rect(&scene, Eigen::Vector3d::Zero(), X, Z, Eigen::Vector3d::UnitY(),
           {{0.3, 0.3 + door, 0.0, 2.0 / 3.0}, {0.7, 0.7 + door, 0.0, 2.0 / 3.0}});
  add_rect(&scene, Y, X, Z, -Eigen::Vector3d::UnitY());
  return scene;
}

surface::MergedCloud sample_scene(const OpenScene& scene, double spacing, double noise_sigma, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.25, 0.25);
  std::normal_distribution<double> noise(0.0, noise_sigma > 0 ? noise_sigma : 1.0);
  surface::MergedCloud cloud;
  grid_points(scene, spacing, [&](const SceneRect& r, double s, double t, double ds, double dt) {
    const double js = jitter(rng), jt = jitter(rng), jn = noise(rng);
    const Eigen::Vector3d p = r.origin + std::clamp(s + js * ds, 0.0, 1.0) * r.u +
                              std::clamp(t + jt * dt, 0.0, 1.0) * r.v +
                              (noise_sigma > 0 ? jn : 0.0) * r.normal;
    cloud.points.push_back(p.cast<float>());
    cloud.normals.push_back(r.normal.cast<float>());
    cloud.scan.push_back(0);
  });
  return cloud;
}

std::vector<Eigen::Vector3f> scene_reference(const OpenScene& scene, double spacing) {
  std::vector<Eigen::Vector3f> out;
  grid_points(scene, spacing, [&](const SceneRect& r, double s, double t, double, double) {
    out.push_back((r.origin + s * r.u + t * r.v).cast<float>());
  });
  return out;
}

double distance_to_scene(const OpenScene& scene, const Eigen::Vector3d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const SceneRect& r : scene.rects) best = std::min(best, distance_to_rect(r, p));
  return best;
}

}  // namespace s2m::test
