// Tests of mesh hygiene on hand-built meshes: a cube with a flipped, duplicate or degenerate face,
// an inside-out cube, a bow-tie vertex, an edge shared by three triangles, open strips.
#include "pipeline/core/mesh_check.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "pipeline/core/errors.h"

namespace s2m {
namespace {

// Unit cube, outward counter-clockwise faces.
TriangleMesh cube() {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  m.faces = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
             {3, 7, 6}, {3, 6, 2}, {0, 4, 7}, {0, 7, 3}, {1, 2, 6}, {1, 6, 5}};
  return m;
}

double signed_volume(const TriangleMesh& m) {
  double v = 0;
  for (const auto& f : m.faces) v += m.vertices[f[0]].dot(m.vertices[f[1]].cross(m.vertices[f[2]]));
  return v / 6;
}

std::array<int32_t, 3> reversed(const std::array<int32_t, 3>& f) { return {f[0], f[2], f[1]}; }

TEST(MeshCheck, CleanCubeIsClosedManifoldAndUntouched) {
  TriangleMesh m = cube();
  const MeshReport r = check_and_clean_mesh(m);
  EXPECT_EQ(m.faces, cube().faces);
  EXPECT_EQ(r.vertices, 8u);
  EXPECT_EQ(r.faces, 12u);
  EXPECT_EQ(r.faces_flipped, 0u);
  EXPECT_EQ(r.degenerate_faces_removed + r.duplicate_faces_removed + r.unreferenced_vertices_removed, 0u);
  EXPECT_EQ(r.boundary_edges, 0u);
  EXPECT_EQ(r.components, 1u);
  EXPECT_TRUE(r.closed);
  EXPECT_TRUE(r.manifold());
  EXPECT_NEAR(signed_volume(m), 1.0, 1e-12);
}

TEST(MeshCheck, OneFlippedFaceIsTurnedBack) {
  for (size_t which : {0u, 5u, 11u}) {
    TriangleMesh m = cube();
    m.faces[which] = reversed(m.faces[which]);
    const MeshReport r = check_and_clean_mesh(m);
    EXPECT_EQ(r.faces_flipped, 1u) << which;
    EXPECT_EQ(m.faces, cube().faces) << which;
    EXPECT_TRUE(r.closed);
  }
}

TEST(MeshCheck, InsideOutClosedMeshIsFlippedToPositiveVolume) {
  TriangleMesh m = cube();
  for (auto& f : m.faces) f = reversed(f);
  ASSERT_NEAR(signed_volume(m), -1.0, 1e-12);
  // Inward vertex normals come out outward with the faces.
  for (const auto& v : m.vertices) m.normals.push_back(-(v - Eigen::Vector3d(0.5, 0.5, 0.5)).normalized());
  const MeshReport r = check_and_clean_mesh(m);
  EXPECT_EQ(r.faces_flipped, 12u);
  EXPECT_NEAR(signed_volume(m), 1.0, 1e-12);
  EXPECT_EQ(m.faces, cube().faces);
  for (size_t v = 0; v < m.vertices.size(); ++v) {
    EXPECT_GT(m.normals[v].dot(m.vertices[v] - Eigen::Vector3d(0.5, 0.5, 0.5)), 0) << v;
  }

  // Far from the origin too (the volume is taken relative to a vertex of the piece).
  TriangleMesh far = cube();
  for (auto& v : far.vertices) v += Eigen::Vector3d(1e6, -2e6, 3e5);
  for (auto& f : far.faces) f = reversed(f);
  EXPECT_EQ(check_and_clean_mesh(far).faces_flipped, 12u);
  EXPECT_EQ(far.faces, cube().faces);
}

TEST(MeshCheck, DuplicateFacesEitherOrientation) {
  TriangleMesh m = cube();
  m.faces.push_back(m.faces[3]);                                     // same orientation
  m.faces.push_back(reversed(m.faces[7]));                           // opposite orientation
  m.faces.push_back({m.faces[2][1], m.faces[2][2], m.faces[2][0]});  // same face, rotated indices
  const MeshReport before = inspect_mesh(m);
  EXPECT_EQ(m.faces.size(), 15u);  // inspect leaves the mesh alone
  const MeshReport r = check_and_clean_mesh(m);
  EXPECT_EQ(r.duplicate_faces_removed, 3u);
  EXPECT_EQ(before.duplicate_faces_removed, 3u);
  EXPECT_EQ(m.faces, cube().faces);  // the first occurrences stay
  EXPECT_TRUE(r.closed);
  EXPECT_EQ(r.faces_flipped, 0u);
}

TEST(MeshCheck, DegenerateFacesAndTheirVerticesGo) {
  TriangleMesh m = cube();
  // Vertex 8 is the midpoint of edge 0-1: the face (0, 8, 1) has zero area. Vertex 9 is used
  // only by a face with a repeated index. Vertex 10 is used by nothing.
  m.vertices.push_back({0.5, 0, 0});
  m.vertices.push_back({5, 5, 5});
  m.vertices.push_back({7, 7, 7});
  m.vertices.push_back({2, 2, 2});  // 11: kept, used by a real (separate) triangle
  m.vertices.push_back({3, 2, 2});  // 12
  m.vertices.push_back({2, 3, 2});  // 13
  for (size_t v = 0; v < m.vertices.size(); ++v) m.normals.push_back(Eigen::Vector3d(0, 0, v % 2 ? 1 : -1));
  m.faces.push_back({0, 8, 1});
  m.faces.push_back({9, 9, 2});
  m.faces.push_back({11, 12, 13});
  const MeshReport r = check_and_clean_mesh(m);
  EXPECT_EQ(r.degenerate_faces_removed, 2u);
  EXPECT_EQ(r.unreferenced_vertices_removed, 3u);
  ASSERT_EQ(m.vertices.size(), 11u);
  // Survivors keep their order: the cube's 8, then 11, 12, 13 as 8, 9, 10.
  for (int v = 0; v < 8; ++v) EXPECT_EQ(m.vertices[v], cube().vertices[v]);
  EXPECT_EQ(m.vertices[8], Eigen::Vector3d(2, 2, 2));
  EXPECT_EQ(m.vertices[10], Eigen::Vector3d(2, 3, 2));
  EXPECT_EQ(m.faces.back(), (std::array<int32_t, 3>{8, 9, 10}));
  ASSERT_EQ(m.normals.size(), 11u);
  EXPECT_EQ(m.normals[9].z(), 1.0);  // vertex 12 had -z, against its face: negated
  EXPECT_EQ(r.components, 2u);
  EXPECT_EQ(r.boundary_edges, 3u);
  EXPECT_FALSE(r.closed);
}

TEST(MeshCheck, BowTieVertexIsNonManifold) {
  // Two triangles touching only at vertex 0.
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}};
  m.faces = {{0, 1, 2}, {0, 3, 4}};
  const MeshReport r = inspect_mesh(m);
  EXPECT_EQ(r.non_manifold_vertices, 1u);
  EXPECT_EQ(r.non_manifold_edges, 0u);
  EXPECT_EQ(r.boundary_edges, 6u);
  EXPECT_EQ(r.components, 2u);
  EXPECT_FALSE(r.manifold());
  EXPECT_FALSE(r.closed);

  // Two cubes sharing one corner: closed pieces, but the shared corner has two fans.
  TriangleMesh two = cube();
  for (int v = 1; v < 8; ++v) two.vertices.push_back(cube().vertices[v] + Eigen::Vector3d(1, 1, 1));
  // The second cube's vertex 0 is the first cube's vertex 6 = (1,1,1).
  auto index = [](int32_t v) { return v == 0 ? 6 : v + 7; };
  for (const auto& f : cube().faces) two.faces.push_back({index(f[0]), index(f[1]), index(f[2])});
  const MeshReport r2 = inspect_mesh(two);
  EXPECT_EQ(r2.non_manifold_vertices, 1u);
  EXPECT_EQ(r2.components, 2u);
  EXPECT_TRUE(r2.closed);
  EXPECT_FALSE(r2.manifold());
}

TEST(MeshCheck, EdgeSharedByThreeTrianglesIsNonManifold) {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0}, {0.5, 0, 1}};
  m.faces = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const MeshReport r = inspect_mesh(m);
  EXPECT_EQ(r.non_manifold_edges, 1u);
  EXPECT_EQ(r.boundary_edges, 6u);
  EXPECT_EQ(r.components, 1u);
  EXPECT_EQ(r.non_manifold_vertices, 0u);  // each end's faces are one fan through the shared edge
  EXPECT_FALSE(r.manifold());
  EXPECT_FALSE(r.closed);
}

TEST(MeshCheck, OpenStripKeepsTheMajorityOrientation) {
  // A strip of four triangles along x, all facing +z but the second.
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {0, 1, 0}, {1, 1, 0}, {2, 1, 0}};
  m.faces = {{0, 1, 4}, {0, 4, 3}, {1, 2, 5}, {1, 5, 4}};
  const TriangleMesh good = m;
  m.faces[1] = reversed(m.faces[1]);
  MeshReport r = check_and_clean_mesh(m);
  EXPECT_EQ(r.faces_flipped, 1u);
  EXPECT_EQ(m.faces, good.faces);
  EXPECT_EQ(r.boundary_edges, 6u);
  EXPECT_TRUE(r.manifold());

  // Three of four facing -z: the strip ends facing -z (one flip), not +z (three flips).
  m = good;
  for (int f : {0, 2, 3}) m.faces[f] = reversed(m.faces[f]);
  r = check_and_clean_mesh(m);
  EXPECT_EQ(r.faces_flipped, 1u);
  for (const auto& f : m.faces) {
    const Eigen::Vector3d n =
        (m.vertices[f[1]] - m.vertices[f[0]]).cross(m.vertices[f[2]] - m.vertices[f[0]]);
    EXPECT_LT(n.z(), 0);
  }
}

TEST(MeshCheck, MoebiusStripIsReportedNonOrientable) {
  // Six quads (12 triangles) around a ring, the last one joined with a half twist.
  TriangleMesh m;
  const int n = 6;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n, t = a / 2;
    const Eigen::Vector3d c(3 * std::cos(a), 3 * std::sin(a), 0);
    const Eigen::Vector3d w =
        std::cos(t) * Eigen::Vector3d(std::cos(a), std::sin(a), 0) + std::sin(t) * Eigen::Vector3d(0, 0, 1);
    m.vertices.push_back(c - w);
    m.vertices.push_back(c + w);
  }
  for (int i = 0; i < n; ++i) {
    int a = 2 * i, b = 2 * i + 1, c = 2 * ((i + 1) % n), d = c + 1;
    if (i == n - 1) std::swap(c, d);  // the twist
    m.faces.push_back({a, c, d});
    m.faces.push_back({a, d, b});
  }
  const MeshReport r = inspect_mesh(m);
  EXPECT_EQ(r.non_orientable_components, 1u);
  EXPECT_EQ(r.components, 1u);
  EXPECT_EQ(r.non_manifold_edges, 0u);
  EXPECT_EQ(r.boundary_edges, 12u);  // one boundary loop of 2 n edges
}

TEST(MeshCheck, InspectMatchesCleanAndLeavesTheMesh) {
  TriangleMesh m = cube();
  m.faces[4] = reversed(m.faces[4]);
  m.faces.push_back(m.faces[0]);
  m.vertices.push_back({9, 9, 9});
  const TriangleMesh before = m;
  const MeshReport a = inspect_mesh(m);
  EXPECT_EQ(m.faces, before.faces);
  EXPECT_EQ(m.vertices, before.vertices);
  const MeshReport b = check_and_clean_mesh(m);
  EXPECT_EQ(a.faces_flipped, 1u);
  EXPECT_EQ(a.duplicate_faces_removed, 1u);
  EXPECT_EQ(a.unreferenced_vertices_removed, 1u);
  EXPECT_EQ(a.faces_flipped, b.faces_flipped);
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.faces, b.faces);
  EXPECT_EQ(a.closed, b.closed);
  EXPECT_TRUE(b.closed);
}

TEST(MeshCheck, TwoCubesOneInsideOut) {
  TriangleMesh m = cube();
  const int32_t o = 8;
  for (const auto& v : cube().vertices) m.vertices.push_back(v + Eigen::Vector3d(3, 0, 0));
  for (const auto& f : cube().faces) m.faces.push_back({f[0] + o, f[2] + o, f[1] + o});
  const MeshReport r = check_and_clean_mesh(m);
  EXPECT_EQ(r.components, 2u);
  EXPECT_EQ(r.faces_flipped, 12u);
  EXPECT_TRUE(r.closed);
  EXPECT_NEAR(signed_volume(m), 2.0, 1e-9);
}

TEST(MeshCheck, EmptyMeshAndBadIndex) {
  TriangleMesh empty;
  const MeshReport r = check_and_clean_mesh(empty);
  EXPECT_EQ(r.faces, 0u);
  EXPECT_EQ(r.components, 0u);
  EXPECT_FALSE(r.closed);
  TriangleMesh bad = cube();
  bad.faces.push_back({0, 1, 8});
  EXPECT_THROW(check_and_clean_mesh(bad), Error);
}

}  // namespace
}  // namespace s2m
