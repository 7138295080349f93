// Decimation with known answers: a flat sheet collapses onto its border, which stays exactly; a
// sphere decimated within a bound keeps its vertices and the original ones within it.
#include "stages/surface/decimate.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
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

TEST(Decimate, AFlatSheetCollapsesOntoItsBorderWhichStaysExactly) {
  TriangleMesh m = test::grid_sheet(30);  // 1,800 faces, 961 vertices; the border has 120
  const DecimateReport r = decimate_mesh(m, DecimateOptions{1e-6, 0, 45});
  ASSERT_TRUE(r.ran) << r.why;
  EXPECT_EQ(r.faces_before, 1800u);
  EXPECT_EQ(r.boundary_vertices, 120u);
  // Every collapse on a plane is free; a few interior vertices stay where the only collapses left
  // would join two border vertices or fold a face.
  EXPECT_LE(m.vertex_count(), 126u);
  EXPECT_NEAR(test::mesh_area(m), 900.0, 1e-9);
  const MeshReport check = report_of(m);
  EXPECT_TRUE(check.manifold());
  EXPECT_EQ(check.boundary_edges, 120u);
  size_t on_border = 0;
  for (const auto& v : m.vertices) {
    EXPECT_EQ(v.z(), 0.0);
    const bool border = v.x() == 0 || v.x() == 30 || v.y() == 0 || v.y() == 30;
    if (border) {
      ++on_border;
      EXPECT_EQ(v.x(), std::round(v.x()));  // border vertices are grid points, not moved
      EXPECT_EQ(v.y(), std::round(v.y()));
    }
  }
  EXPECT_EQ(on_border, 120u);
}

TEST(Decimate, EveryOriginalVertexStaysWithinTheBoundOfTheDecimatedSphere) {
  const TriangleMesh original = test::unit_icosphere(5);  // 20,480 faces, edges ~0.03
  for (double bound : {0.002, 0.01}) {
    TriangleMesh m = original;
    const DecimateReport r = decimate_mesh(m, DecimateOptions{bound, 0, 45});
    ASSERT_TRUE(r.ran) << r.why;
    EXPECT_LT(m.face_count(), original.face_count() / 2) << "bound " << bound;
    const MeshReport check = report_of(m);
    EXPECT_TRUE(check.closed && check.manifold()) << "bound " << bound;
    // Each vertex left is within the bound of its input faces' planes, which touch the sphere.
    for (const auto& v : m.vertices) EXPECT_NEAR(v.norm(), 1.0, bound) << "bound " << bound;
    const std::vector<double> d = distances_to_mesh(m, as_float(original.vertices));
    EXPECT_LE(*std::max_element(d.begin(), d.end()), bound * 1.0001 + 1e-7) << "bound " << bound;
  }
  TriangleMesh coarse = original, fine = original;
  decimate_mesh(coarse, DecimateOptions{0.01, 0, 45});
  decimate_mesh(fine, DecimateOptions{0.002, 0, 45});
  EXPECT_LT(coarse.face_count(), fine.face_count());
}

// Colours and named values follow the vertices that stay: each vertex left carries those of one
// input vertex (its colour and value together), one near where it ended up.
TEST(Decimate, ColoursAndNamedValuesFollowTheirVertices) {
  const TriangleMesh original = test::unit_icosphere(4);  // vertices ~0.07 apart
  TriangleMesh m = original;
  for (size_t i = 0; i < m.vertex_count(); ++i) {
    const Eigen::Vector3d& p = m.vertices[i];
    m.colors.emplace_back(static_cast<uint8_t>(127.5 * (p.x() + 1)),
                          static_cast<uint8_t>(127.5 * (p.y() + 1)),
                          static_cast<uint8_t>(127.5 * (p.z() + 1)));
  }
  TriangleMesh::Scalar index{"input_index", {}};
  for (size_t i = 0; i < m.vertex_count(); ++i) index.values.push_back(static_cast<float>(i));
  m.scalars.push_back(index);
  const TriangleMesh input = m;
  ASSERT_TRUE(decimate_mesh(m, DecimateOptions{0.01, 0, 45}).ran);
  ASSERT_LT(m.vertex_count(), original.vertex_count() / 2);
  ASSERT_TRUE(m.has_colors());
  ASSERT_EQ(m.scalars.size(), 1u);
  ASSERT_EQ(m.scalars[0].values.size(), m.vertex_count());
  std::set<int> used;
  for (size_t i = 0; i < m.vertex_count(); ++i) {
    const int from = static_cast<int>(m.scalars[0].values[i]);
    ASSERT_GE(from, 0);
    ASSERT_LT(static_cast<size_t>(from), input.vertex_count());
    EXPECT_TRUE(used.insert(from).second) << "input vertex " << from << " carried twice";
    EXPECT_EQ(m.colors[i], input.colors[from]);
    EXPECT_LT((m.vertices[i] - input.vertices[from]).norm(), 0.1) << "vertex " << i;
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

TEST(Decimate, AMeshTheHalfedgeStructureCannotHoldIsLeftAsItIs) {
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
