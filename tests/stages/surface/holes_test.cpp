// Bounded hole filling with known answers: on a sphere a hole shorter than the bound is closed by
// surface that follows the sphere and a larger one stays open; a hole in a flat sheet is closed
// flat; the original vertices and faces are kept as they were.
#include "stages/surface/holes.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <set>
#include <stdexcept>

#include "pipeline/core/mesh_check.h"
#include "tests/mesh_support.h"

namespace s2m::surface {
namespace {

MeshReport report_of(const TriangleMesh& m) { return inspect_mesh(m); }

// Removes every face with a corner whose position satisfies `cut`, then the unused vertices.
template <class Cut>
TriangleMesh without_faces(const TriangleMesh& m, Cut cut) {
  TriangleMesh out = m;
  out.faces.clear();
  for (const auto& f : m.faces)
    if (!cut(m.vertices[f[0]]) && !cut(m.vertices[f[1]]) && !cut(m.vertices[f[2]])) out.faces.push_back(f);
  remove_unreferenced_vertices(out);
  return out;
}

TEST(FillSmallHoles, ClosesTheSmallHoleOfASphereAlongTheSphereAndLeavesTheLargeOneOpen) {
  // Edges ~0.03: a hole round the north pole of radius ~0.08 (border ~0.5) and a cap below
  // z = -0.6 (border ~2 pi 0.8 = 5).
  const TriangleMesh sphere = test::unit_icosphere(5);
  const TriangleMesh holed =
      without_faces(sphere, [](const Eigen::Vector3d& p) { return p.z() > 0.997 || p.z() < -0.6; });
  ASSERT_EQ(report_of(holed).components, 1u);
  TriangleMesh m = holed;
  const HoleReport r = fill_small_holes(m, 1.0);
  ASSERT_TRUE(r.ran) << r.why;
  EXPECT_EQ(r.holes, 2u);
  EXPECT_EQ(r.filled, 1u);
  EXPECT_EQ(r.not_faired, 0u);
  EXPECT_GT(r.longest_filled, 0.3);
  EXPECT_LT(r.longest_filled, 1.0);
  EXPECT_GT(r.shortest_open, 4.0);
  EXPECT_GT(r.vertices_added, 0u);  // refined, not only triangulated
  EXPECT_EQ(m.vertex_count(), holed.vertex_count() + r.vertices_added);
  EXPECT_EQ(m.face_count(), holed.face_count() + r.faces_added);
  // The originals keep their order and place; the patch follows.
  for (size_t i = 0; i < holed.vertex_count(); ++i) ASSERT_EQ(m.vertices[i], holed.vertices[i]);
  for (size_t f = 0; f < holed.face_count(); ++f) ASSERT_EQ(m.faces[f], holed.faces[f]);
  // Faired surface follows the sphere's curvature: far closer than the flat cap (sagitta ~0.003).
  for (size_t i = holed.vertex_count(); i < m.vertex_count(); ++i) {
    EXPECT_NEAR(m.vertices[i].norm(), 1.0, 1e-3) << m.vertices[i].transpose();
    EXPECT_GT(m.vertices[i].z(), 0.99);
  }
  const MeshReport after = report_of(m);
  EXPECT_TRUE(after.manifold());
  EXPECT_EQ(after.faces_flipped, 0u);  // the patch agrees with the mesh's orientation
  EXPECT_LT(after.boundary_edges, report_of(holed).boundary_edges);
  EXPECT_GT(after.boundary_edges, 0u);  // the cap's border
}

TEST(FillSmallHoles, AHoleInAFlatSheetIsClosedFlatAndDeterministically) {
  TriangleMesh sheet;
  const int n = 20;
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x) sheet.vertices.emplace_back(x, y, 0.0);
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      if (x >= 8 && x < 12 && y >= 8 && y < 12) continue;  // a 4 x 4 hole, border 16
      const int32_t a = y * (n + 1) + x, b = a + 1, c = a + n + 2, d = a + n + 1;
      sheet.faces.push_back({a, b, c});
      sheet.faces.push_back({a, c, d});
    }
  }
  TriangleMesh m = sheet, again = sheet;
  const HoleReport r = fill_small_holes(m, 17.0);
  fill_small_holes(again, 17.0);
  ASSERT_TRUE(r.ran);
  EXPECT_EQ(r.holes, 2u);  // the sheet's own border (80) stays open
  EXPECT_EQ(r.filled, 1u);
  EXPECT_NEAR(r.longest_filled, 16.0, 1e-12);
  EXPECT_NEAR(r.shortest_open, 80.0, 1e-12);
  EXPECT_NEAR(test::mesh_area(m), 400.0, 1e-6);
  for (const auto& v : m.vertices) EXPECT_NEAR(v.z(), 0.0, 1e-9);
  EXPECT_EQ(report_of(m).boundary_edges, 80u);
  EXPECT_EQ(m.vertices, again.vertices);
  EXPECT_EQ(m.faces, again.faces);
  TriangleMesh unchanged = sheet;
  EXPECT_EQ(fill_small_holes(unchanged, 15.0).filled, 0u);  // the bound is inclusive of nothing longer
  EXPECT_EQ(unchanged.faces, sheet.faces);
}

TEST(FillSmallHoles, AMeshCgalCannotHoldIsLeftAsItIs) {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
  m.faces = {{0, 1, 2}, {0, 1, 3}, {0, 1, 4}};  // three faces on the edge (0, 1)
  const TriangleMesh before = m;
  const HoleReport r = fill_small_holes(m, 10.0);
  EXPECT_FALSE(r.ran);
  EXPECT_NE(r.why.find("cannot connect"), std::string::npos) << r.why;
  EXPECT_EQ(m.faces, before.faces);
  EXPECT_THROW(fill_small_holes(m, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace s2m::surface
