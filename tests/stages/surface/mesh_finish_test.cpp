// Bow-tie vertex splitting and vertex normals on hand-built meshes.
#include "stages/surface/mesh_finish.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "pipeline/core/mesh_check.h"

namespace s2m::surface {
namespace {

TEST(SplitNonmanifoldVertices, BowTieGetsOneVertexPerFan) {
  // Two triangles touching only at vertex 0, plus a second triangle on the first fan.
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}, {0, 1, 0}};
  m.faces = {{0, 1, 2}, {0, 3, 4}, {0, 2, 5}};
  ASSERT_EQ(inspect_mesh(m).non_manifold_vertices, 1u);
  EXPECT_EQ(split_nonmanifold_vertices(m), 1u);
  ASSERT_EQ(m.vertex_count(), 7u);
  EXPECT_EQ(m.vertices[6], m.vertices[0]);
  // The fan of the lowest face (faces 0 and 2) keeps vertex 0; face 1 moves to the copy.
  EXPECT_EQ(m.faces[0], (std::array<int32_t, 3>{0, 1, 2}));
  EXPECT_EQ(m.faces[1], (std::array<int32_t, 3>{6, 3, 4}));
  EXPECT_EQ(m.faces[2], (std::array<int32_t, 3>{0, 2, 5}));
  EXPECT_EQ(inspect_mesh(m).non_manifold_vertices, 0u);
  EXPECT_EQ(split_nonmanifold_vertices(m), 0u);  // nothing left to split
}

TEST(SplitNonmanifoldVertices, ClosedMeshIsLeftAlone) {
  // A tetrahedron: every vertex has one closed fan.
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  const TriangleMesh before = m;
  EXPECT_EQ(split_nonmanifold_vertices(m), 0u);
  EXPECT_EQ(m.faces, before.faces);
  EXPECT_EQ(m.vertices, before.vertices);
}

TEST(VertexNormals, FlatAndCornerCases) {
  // A square of two counter-clockwise triangles seen from +z: every normal is +z.
  TriangleMesh square;
  square.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {5, 5, 5}};
  square.faces = {{0, 1, 2}, {0, 2, 3}};
  compute_vertex_normals(square);
  ASSERT_EQ(square.normals.size(), 5u);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR((square.normals[i] - Eigen::Vector3d(0, 0, 1)).norm(), 0, 1e-12);
  EXPECT_EQ(square.normals[4], Eigen::Vector3d::Zero());  // unused vertex
  // Corner of a cube: three right triangles with their right angle at the origin, facing -z,
  // -y and -x. Equal angle weights give the normal (-1, -1, -1) / sqrt(3) there.
  TriangleMesh corner;
  corner.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  corner.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}};
  compute_vertex_normals(corner);
  EXPECT_NEAR((corner.normals[0] - Eigen::Vector3d(-1, -1, -1).normalized()).norm(), 0, 1e-12);
}

}  // namespace
}  // namespace s2m::surface
