// Tests of surface trimming: a closed sphere with data only on its upper half (distance rule and
// its documented guarantee), a detached piece (component share), thin data (density rule).
#include "stages/surface/trim.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "pipeline/core/errors.h"
#include "tests/mesh_support.h"

namespace s2m::surface {
namespace {

TriangleMesh unit_icosphere(int levels) { return test::unit_icosphere(levels, true); }

// Fibonacci lattice on the unit sphere, keeping only the points with z >= 0.
std::vector<Eigen::Vector3f> upper_hemisphere_points(size_t n_full) {
  std::vector<Eigen::Vector3f> p;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (size_t i = 0; i < n_full; ++i) {
    const double z = 1.0 - (2.0 * static_cast<double>(i) + 1.0) / static_cast<double>(n_full);
    if (z < 0) break;
    const double r = std::sqrt(1.0 - z * z);
    const double a = golden * static_cast<double>(i);
    p.emplace_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)),
                   static_cast<float>(z));
  }
  return p;
}

double longest_edge(const TriangleMesh& m, size_t f) {
  const auto& t = m.faces[f];
  double l = 0;
  for (int k = 0; k < 3; ++k) l = std::max(l, (m.vertices[t[k]] - m.vertices[t[(k + 1) % 3]]).norm());
  return l;
}

// Latitude (radians) of the lowest corner of a face.
double lowest_latitude(const TriangleMesh& m, const std::array<int32_t, 3>& f) {
  double z = 1;
  for (const int32_t v : f) z = std::min(z, m.vertices[v].z() / m.vertices[v].norm());
  return std::asin(z);
}

TEST(RemoveFarFaces, IsTheDistanceRuleAloneAndDecidesAsTheUnboundedScore) {
  const TriangleMesh sphere = unit_icosphere(4);
  const std::vector<Eigen::Vector3f> data = upper_hemisphere_points(100000);
  const double d = 0.1;
  TriangleMesh trimmed = sphere;
  TrimOptions o;
  o.max_distance = d;
  const TrimReport r = trim_mesh(trimmed, data, o, 2);
  ASSERT_GT(r.faces_removed_distance, 0u);
  TriangleMesh removed = sphere;
  const KdTree tree(data);
  EXPECT_EQ(remove_far_faces(removed, tree, d, 2), r.faces_removed_distance);
  EXPECT_EQ(removed.faces, trimmed.faces);
  EXPECT_EQ(removed.vertices, trimmed.vertices);
  // The bounded search behind both keeps exactly the faces whose full (unbounded) score is <= d.
  size_t within = 0;
  for (size_t f = 0; f < sphere.faces.size(); ++f)
    within += face_distance_to_points(sphere, f, tree) <= d ? 1 : 0;
  EXPECT_EQ(within, removed.faces.size());
  EXPECT_THROW(remove_far_faces(removed, tree, 0, 1), StageError);
}

TEST(TrimMesh, SphereWithDataOnTheUpperHalf) {
  const TriangleMesh sphere = unit_icosphere(5);  // 20480 faces, edges ~0.03
  const std::vector<Eigen::Vector3f> data = upper_hemisphere_points(400000);
  const double d = 0.1;
  double max_edge = 0;
  for (size_t f = 0; f < sphere.faces.size(); ++f) max_edge = std::max(max_edge, longest_edge(sphere, f));

  TriangleMesh mesh = sphere;
  TrimOptions o;
  o.max_distance = d;
  const TrimReport r = trim_mesh(mesh, data, o, 2);

  // A point of the sphere at latitude -phi is 2 sin(phi / 2) from the equator, the nearest data:
  // the cut lies at latitude -phi_d, phi_d = 2 asin(d / 2). Faces well above it stay, faces
  // reaching well below it go (margin: data spacing ~0.006 and the faces' sag).
  const double phi_d = 2 * std::asin(d / 2);
  const double margin = 0.01;
  EXPECT_EQ(r.faces_before, sphere.faces.size());
  EXPECT_EQ(r.faces_after, mesh.faces.size());
  EXPECT_EQ(r.faces_removed_distance, r.faces_before - r.faces_after);
  EXPECT_EQ(r.faces_removed_density + r.faces_removed_components + r.components_removed, 0u);
  size_t must_keep = 0, must_go = 0;
  for (const auto& f : sphere.faces) {
    const double lat = lowest_latitude(sphere, f);
    if (lat > -(phi_d - margin)) ++must_keep;
    if (lat < -(phi_d + margin)) ++must_go;
  }
  // Kept faces are exactly those in the band, up to the margin.
  size_t kept_high = 0;
  for (const auto& f : mesh.faces) {
    ASSERT_GE(lowest_latitude(mesh, f), -(phi_d + margin));
    if (lowest_latitude(mesh, f) > -(phi_d - margin)) ++kept_high;
  }
  EXPECT_EQ(kept_high, must_keep);
  EXPECT_GE(r.faces_removed_distance, must_go);

  // Area: the cap below latitude -phi_d has area 2 pi (1 - sin phi_d); the faces crossing the
  // cut (a band about one edge wide around the equator-length circle) decide either way.
  EXPECT_NEAR(r.area_before, 4 * M_PI, 4 * M_PI * 2e-3);
  EXPECT_NEAR(r.area_removed, 2 * M_PI * (1 - std::sin(phi_d)), 2 * M_PI * (max_edge + margin));
  EXPECT_NEAR(r.area_before - r.area_removed, test::mesh_area(mesh), 1e-9);

  // The exact guarantee: every kept face scores <= d ...
  const KdTree tree(data);
  double worst = 0;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const double s = face_distance_to_points(mesh, f, tree);
    ASSERT_LE(s, d);
    worst = std::max(worst, s);
  }
  EXPECT_GT(worst, d - 0.02);  // faces at the cut were close to the threshold
  // ... and every point of a kept face is within d + L / (2 sqrt 3) of the data.
  std::vector<Eigen::Vector3f> dense;
  std::vector<double> bound;
  const int n = 8;
  for (size_t f = 0; f < mesh.faces.size(); f += 7) {
    const auto& t = mesh.faces[f];
    for (int i = 0; i <= n; ++i) {
      for (int j = 0; i + j <= n; ++j) {
        const double u = double(i) / n, v = double(j) / n;
        dense.push_back(
            ((1 - u - v) * mesh.vertices[t[0]] + u * mesh.vertices[t[1]] + v * mesh.vertices[t[2]])
                .cast<float>());
        bound.push_back(d + longest_edge(mesh, f) / (2 * std::sqrt(3.0)));
      }
    }
  }
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn(dense.data(), dense.size(), 1, &idx, &d2, 2);
  for (size_t i = 0; i < dense.size(); ++i) ASSERT_LE(std::sqrt(d2[i]), bound[i] + 1e-6);

  // The vertices left are the used ones, in their original order, normals alongside.
  EXPECT_EQ(r.vertices_removed + mesh.vertices.size(), sphere.vertices.size());
  ASSERT_EQ(mesh.normals.size(), mesh.vertices.size());
  std::vector<bool> used(mesh.vertices.size(), false);
  for (const auto& f : mesh.faces) {
    for (const int32_t v : f) used[v] = true;
  }
  EXPECT_TRUE(std::all_of(used.begin(), used.end(), [](bool b) { return b; }));
  size_t cursor = 0;
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    while (cursor < sphere.vertices.size() && sphere.vertices[cursor] != mesh.vertices[v]) ++cursor;
    ASSERT_LT(cursor, sphere.vertices.size()) << "vertex " << v << " out of order";
    EXPECT_EQ(mesh.normals[v], sphere.normals[cursor]);
  }

  // Same result with one thread.
  TriangleMesh again = sphere;
  const TrimReport r1 = trim_mesh(again, data, o, 1);
  EXPECT_EQ(again.faces, mesh.faces);
  EXPECT_EQ(again.vertices, mesh.vertices);
  EXPECT_EQ(r1.area_removed, r.area_removed);
}

TEST(TrimMesh, SmallDetachedPieceGoesByComponentShare) {
  // A tiny square (area 0.01, 0.08 % of the total) and a unit square (7 %) beside a sphere. The
  // tiny square's vertices come first, so removing them shifts every other index.
  const TriangleMesh sphere = unit_icosphere(3);
  TriangleMesh mesh;
  mesh.vertices = {{3, 0, 0}, {3.1, 0, 0}, {3.1, 0.1, 0}, {3, 0.1, 0}};
  mesh.faces = {{0, 1, 2}, {0, 2, 3}};
  const int32_t offset = 4;
  for (const auto& v : sphere.vertices) mesh.vertices.push_back(v);
  for (const auto& f : sphere.faces) mesh.faces.push_back({f[0] + offset, f[1] + offset, f[2] + offset});
  const int32_t big = static_cast<int32_t>(mesh.vertices.size());
  for (const Eigen::Vector3d& v : {Eigen::Vector3d(-3, 0, 0), Eigen::Vector3d(-2, 0, 0),
                                   Eigen::Vector3d(-2, 1, 0), Eigen::Vector3d(-3, 1, 0)}) {
    mesh.vertices.push_back(v);
  }
  mesh.faces.push_back({big, big + 1, big + 2});
  mesh.faces.push_back({big, big + 2, big + 3});

  TrimOptions o;
  o.min_component_share = 0.01;
  const TrimReport r = trim_mesh(mesh, {}, o);
  EXPECT_EQ(r.components_removed, 1u);
  EXPECT_EQ(r.faces_removed_components, 2u);
  EXPECT_EQ(r.faces_removed_distance + r.faces_removed_density, 0u);
  EXPECT_NEAR(r.area_removed, 0.01, 1e-12);
  EXPECT_EQ(r.vertices_removed, 4u);
  ASSERT_EQ(mesh.faces.size(), sphere.faces.size() + 2);
  for (size_t f = 0; f < sphere.faces.size(); ++f) EXPECT_EQ(mesh.faces[f], sphere.faces[f]);
  for (size_t v = 0; v < sphere.vertices.size(); ++v) EXPECT_EQ(mesh.vertices[v], sphere.vertices[v]);
  EXPECT_EQ(mesh.vertices.back(), Eigen::Vector3d(-3, 1, 0));

  // With a share above the unit square's it goes too; the sphere always stays.
  TriangleMesh again = mesh;
  o.min_component_share = 0.1;
  const TrimReport r2 = trim_mesh(again, {}, o);
  EXPECT_EQ(r2.components_removed, 1u);
  EXPECT_EQ(again.faces, sphere.faces);
}

TEST(TrimMesh, LowDensityHalfGoes) {
  // A flat strip [0,2] x [0,1] in cells of 0.05; data 0.02 apart for x < 1 (2500 per unit area)
  // and 0.1 apart for x >= 1 (100 per unit area), reaching past the strip so that borders are not
  // thinned. Faces whose centroid is more than one density radius inside either part are decided.
  TriangleMesh mesh;
  const int nx = 40, ny = 20;
  const double cell = 0.05;
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) mesh.vertices.emplace_back(i * cell, j * cell, 0);
  }
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int v = j * (nx + 1) + i;
      mesh.faces.push_back({v, v + 1, v + nx + 2});
      mesh.faces.push_back({v, v + nx + 2, v + nx + 1});
    }
  }
  std::vector<Eigen::Vector3f> data;
  for (int i = -10; i < 50; ++i) {
    for (int j = -10; j < 60; ++j) data.emplace_back(0.02f * i, 0.02f * j, 0.0f);
  }
  for (int i = 10; i <= 22; ++i) {
    for (int j = -2; j <= 12; ++j) data.emplace_back(0.1f * i + 0.005f, 0.1f * j + 0.005f, 0.0f);
  }
  const TriangleMesh original = mesh;
  TrimOptions o;
  o.min_density = 1000;
  o.density_radius = 0.1;
  const TrimReport r = trim_mesh(mesh, data, o, 2);

  size_t must_go = 0, must_keep = 0;
  for (const auto& f : original.faces) {
    const double cx =
        (original.vertices[f[0]].x() + original.vertices[f[1]].x() + original.vertices[f[2]].x()) / 3;
    if (cx > 1.1) ++must_go;
    if (cx < 0.9) ++must_keep;
  }
  EXPECT_EQ(r.faces_removed_density, r.faces_before - r.faces_after);
  EXPECT_GE(r.faces_removed_density, must_go);
  EXPECT_LE(r.faces_removed_density, original.faces.size() - must_keep);
  for (const auto& f : mesh.faces) {
    const double cx = (mesh.vertices[f[0]].x() + mesh.vertices[f[1]].x() + mesh.vertices[f[2]].x()) / 3;
    EXPECT_LE(cx, 1.1);
  }
  // The dense half survives whole: its area is the 0.9 x 1 strip at least.
  double kept = 0;
  for (const auto& f : mesh.faces) {
    kept +=
        0.5 *
        (mesh.vertices[f[1]] - mesh.vertices[f[0]]).cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]).norm();
  }
  EXPECT_GE(kept, 0.9 - 1e-9);
  EXPECT_NEAR(r.area_before, 2.0, 1e-9);
  EXPECT_NEAR(r.area_removed, 2.0 - kept, 1e-9);
}

TEST(TrimMesh, DensityCountsThePointsWithinTheRadius) {
  // One triangle with its centroid at (0.3, -0.2, 0.1); radius 0.25. Five points inside the ball
  // (in several grid cells, on both sides of zero), three just outside: density 5 / (pi r^2).
  TriangleMesh mesh;
  const Eigen::Vector3d c(0.3, -0.2, 0.1);
  mesh.vertices = {c + Eigen::Vector3d(-0.1, -0.1, 0), c + Eigen::Vector3d(0.2, -0.1, 0),
                   c + Eigen::Vector3d(-0.1, 0.2, 0)};
  mesh.faces = {{0, 1, 2}};
  const double r = 0.25;
  std::vector<Eigen::Vector3f> data;
  for (const Eigen::Vector3d& d :
       {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.24, 0, 0), Eigen::Vector3d(0, -0.24, 0),
        Eigen::Vector3d(0, 0, 0.24), Eigen::Vector3d(-0.14, 0.14, -0.14), Eigen::Vector3d(0.26, 0, 0),
        Eigen::Vector3d(0, 0.2, 0.2), Eigen::Vector3d(-0.3, 0, 0)}) {
    data.push_back((c + d).cast<float>());
  }
  const double density = 5 / (M_PI * r * r);
  TrimOptions o;
  o.density_radius = r;
  o.min_density = density * 0.999;
  TriangleMesh keep = mesh;
  EXPECT_EQ(trim_mesh(keep, data, o).faces_removed_density, 0u);
  o.min_density = density * 1.001;
  TriangleMesh drop = mesh;
  EXPECT_EQ(trim_mesh(drop, data, o).faces_removed_density, 1u);
  EXPECT_TRUE(drop.vertices.empty());
}

TEST(TrimMesh, RulesApplyInOrderAndReportEach) {
  // Sphere with data on the upper half again, plus a small far piece: distance takes the lower
  // cap and the piece (no data near it), so the component rule finds nothing left to remove.
  TriangleMesh mesh = unit_icosphere(3);
  const size_t n = mesh.faces.size();
  const int32_t base = static_cast<int32_t>(mesh.vertices.size());
  mesh.vertices.push_back({5, 0, 0});
  mesh.vertices.push_back({5.1, 0, 0});
  mesh.vertices.push_back({5, 0.1, 0});
  mesh.faces.push_back({base, base + 1, base + 2});
  TrimOptions o;
  o.max_distance = 0.2;
  o.min_component_share = 0.01;
  const TrimReport r = trim_mesh(mesh, upper_hemisphere_points(100000), o);
  EXPECT_GT(r.faces_removed_distance, n / 3);
  EXPECT_EQ(r.faces_removed_components, 0u);
  EXPECT_EQ(r.faces_after + r.faces_removed_distance, n + 1);
  for (const auto& v : mesh.vertices) EXPECT_LT(v.x(), 2.0);
}

TEST(TrimMesh, OptionsAreChecked) {
  TriangleMesh mesh = unit_icosphere(1);
  TrimOptions o;
  o.min_density = 10;  // without a radius
  EXPECT_THROW(trim_mesh(mesh, {}, o), Error);
  try {
    o.check();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("density_radius"), std::string::npos);
  }
  o = TrimOptions{};
  o.max_distance = -1;
  EXPECT_THROW(o.check(), Error);
  o = TrimOptions{};
  o.min_component_share = 1.5;
  EXPECT_THROW(o.check(), Error);
  // All off: nothing changes.
  const TriangleMesh before = mesh;
  const TrimReport r = trim_mesh(mesh, {}, TrimOptions{});
  EXPECT_EQ(mesh.faces, before.faces);
  EXPECT_EQ(mesh.vertices, before.vertices);
  EXPECT_EQ(r.area_removed, 0.0);
  // Without data every face is infinitely far.
  const TrimReport gone = trim_mesh(mesh, {}, TrimOptions{0.5, 0, 0, 0});
  EXPECT_EQ(gone.faces_after, 0u);
  EXPECT_TRUE(mesh.vertices.empty());
}

}  // namespace
}  // namespace s2m::surface
