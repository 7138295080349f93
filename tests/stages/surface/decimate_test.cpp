// Decimation with known answers: a flat sheet collapses to a few faces with its border kept
// exactly; a sphere keeps every original vertex within the bound of the decimated surface.
#include "stages/surface/decimate.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <set>
#include <stdexcept>

#include "pipeline/core/mesh_check.h"
#include "pipeline/core/mesh_metrics.h"
#include "tests/mesh_support.h"

namespace s2m::surface {
namespace {

MeshReport report_of(const TriangleMesh& m) { return inspect_mesh(m); }

std::vector<Eigen::Vector3f> as_float(const std::vector<Eigen::Vector3d>& v) {
  std::vector<Eigen::Vector3f> out;
  for (const auto& p : v) out.push_back(p.cast<float>());
  return out;
}

TEST(Decimate, AFlatSheetCollapsesToItsBorderWhichStaysExactly) {
  TriangleMesh m = test::grid_sheet(30);  // 1,800 faces; the border has 120 vertices
  const DecimateReport r = decimate_mesh(m, DecimateOptions{1e-6, 0, 45});
  ASSERT_TRUE(r.ran) << r.why;
  EXPECT_EQ(r.faces_before, 1800u);
  EXPECT_EQ(r.boundary_vertices, 120u);
  // No interior vertex is needed: a triangulation of the 120 border vertices has 118 faces.
  EXPECT_EQ(m.vertex_count(), 120u);
  EXPECT_EQ(m.face_count(), 118u);
  EXPECT_NEAR(test::mesh_area(m), 900.0, 1e-9);
  const MeshReport check = report_of(m);
  EXPECT_TRUE(check.manifold());
  EXPECT_EQ(check.boundary_edges, 120u);
  for (const auto& v : m.vertices) {
    EXPECT_EQ(v.z(), 0.0);
    EXPECT_TRUE(v.x() == 0 || v.x() == 30 || v.y() == 0 || v.y() == 30) << v.transpose();
  }
}

TEST(Decimate, EveryOriginalVertexStaysWithinTheBoundOfTheDecimatedSphere) {
  const TriangleMesh original = test::unit_icosphere(5);  // 20,480 faces, edges ~0.03
  for (double bound : {0.002, 0.01}) {
    TriangleMesh m = original;
    const DecimateReport r = decimate_mesh(m, DecimateOptions{bound, 0, 45});
    ASSERT_TRUE(r.ran) << r.why;
    EXPECT_LT(m.face_count(), original.face_count() / 3) << "bound " << bound;
    const MeshReport check = report_of(m);
    EXPECT_TRUE(check.closed && check.manifold()) << "bound " << bound;
    // Halfedge collapses keep a subset of the vertices: each lies on the unit sphere.
    for (const auto& v : m.vertices) EXPECT_NEAR(v.norm(), 1.0, 1e-12);
    const std::vector<double> d = distances_to_mesh(m, as_float(original.vertices));
    EXPECT_LE(*std::max_element(d.begin(), d.end()), bound * 1.0001 + 1e-7) << "bound " << bound;
  }
  TriangleMesh coarse = original, fine = original;
  decimate_mesh(coarse, DecimateOptions{0.01, 0, 45});
  decimate_mesh(fine, DecimateOptions{0.002, 0, 45});
  EXPECT_LT(coarse.face_count(), fine.face_count());
}

// Colours and named values follow the vertices that stay: each survivor is an input vertex.
TEST(Decimate, ColoursAndNamedValuesFollowTheirVertices) {
  TriangleMesh m = test::unit_icosphere(4);
  for (size_t i = 0; i < m.vertex_count(); ++i) {
    const Eigen::Vector3d& p = m.vertices[i];
    m.colors.emplace_back(static_cast<uint8_t>(127.5 * (p.x() + 1)),
                          static_cast<uint8_t>(127.5 * (p.y() + 1)),
                          static_cast<uint8_t>(127.5 * (p.z() + 1)));
  }
  TriangleMesh::Scalar z{"height", {}};
  for (const auto& p : m.vertices) z.values.push_back(static_cast<float>(p.z()));
  m.scalars.push_back(z);
  ASSERT_TRUE(decimate_mesh(m, DecimateOptions{0.01, 0, 45}).ran);
  ASSERT_TRUE(m.has_colors());
  ASSERT_EQ(m.scalars.size(), 1u);
  ASSERT_EQ(m.scalars[0].values.size(), m.vertex_count());
  for (size_t i = 0; i < m.vertex_count(); ++i) {
    const Eigen::Vector3d& p = m.vertices[i];
    EXPECT_EQ(m.colors[i][0], static_cast<uint8_t>(127.5 * (p.x() + 1)));
    EXPECT_EQ(m.colors[i][2], static_cast<uint8_t>(127.5 * (p.z() + 1)));
    EXPECT_EQ(m.scalars[0].values[i], static_cast<float>(p.z()));
  }
}

TEST(Decimate, StopsAtTheFaceCountAndIsDeterministic) {
  TriangleMesh a = test::unit_icosphere(4), b = test::unit_icosphere(4);  // 5,120 faces
  const DecimateReport ra = decimate_mesh(a, DecimateOptions{0.05, 2000, 45});
  decimate_mesh(b, DecimateOptions{0.05, 2000, 45});
  ASSERT_TRUE(ra.ran);
  EXPECT_LE(a.face_count(), 2000u);
  EXPECT_GE(a.face_count(), 1990u);  // each collapse removes two faces of a closed mesh
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.faces, b.faces);
}

TEST(Decimate, AMeshOpenMeshCannotHoldIsLeftAsItIs) {
  TriangleMesh m = test::grid_sheet(2);
  m.vertices.emplace_back(0.5, 0.5, 1.0);  // a third face on the edge (0, 4): non-manifold
  m.faces.push_back({0, 4, static_cast<int32_t>(m.vertex_count() - 1)});
  const TriangleMesh before = m;
  const DecimateReport r = decimate_mesh(m, DecimateOptions{0.1, 0, 45});
  EXPECT_FALSE(r.ran);
  EXPECT_NE(r.why.find("non-manifold"), std::string::npos) << r.why;
  EXPECT_EQ(m.faces, before.faces);
  EXPECT_EQ(m.vertices, before.vertices);
  EXPECT_THROW(decimate_mesh(m, DecimateOptions{0, 0, 45}), std::invalid_argument);
}

}  // namespace
}  // namespace s2m::surface
