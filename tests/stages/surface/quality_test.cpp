// Per-vertex quality with known answers: a sheet 0.1 above a grid of points from two scans that
// overlap in a band; distance, density (points per unit area) and scan count are known.
#include "stages/surface/quality.h"

#include <gtest/gtest.h>

#include <stdexcept>

#include "tests/mesh_support.h"

namespace s2m::surface {
namespace {

const TriangleMesh::Scalar& field(const TriangleMesh& m, const char* name) {
  for (const auto& s : m.scalars)
    if (s.name == name) return s;
  throw std::logic_error(std::string("no field ") + name);
}

TEST(VertexQuality, DistanceDensityAndScanCountOnASheetOverTwoOverlappingScans) {
  MergedCloud c;  // points every 0.25 (16 per unit area per scan): scan 0 on x <= 6, scan 1 on x >= 4
  for (uint16_t scan = 0; scan < 2; ++scan) {
    for (int iy = 0; iy <= 40; ++iy) {
      for (int ix = scan == 0 ? 0 : 16; ix <= (scan == 0 ? 24 : 40); ++ix) {
        c.points.emplace_back(0.25f * ix, 0.25f * iy, 0.0f);
        c.normals.emplace_back(0.0f, 0.0f, 1.0f);
        c.scan.push_back(scan);
      }
    }
  }
  TriangleMesh m = test::grid_sheet(10, 0.1);
  add_vertex_quality(m, c, 1.0, 2);
  ASSERT_EQ(m.scalars.size(), 3u);
  const auto& distance = field(m, kDistanceToData);
  const auto& density = field(m, kPointDensity);
  const auto& scans = field(m, kScanCount);
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const double x = m.vertices[v].x(), y = m.vertices[v].y();
    EXPECT_NEAR(distance.values[v], 0.1, 1e-6);  // a grid point lies right below every vertex
    if (y < 1 || y > 9 || x < 1 || x > 9) continue;
    if (x <= 3 || x >= 7) {
      EXPECT_EQ(scans.values[v], 1.0f) << x;
      EXPECT_NEAR(density.values[v], 16.0, 16.0 * 0.3) << x;
    }
    if (x == 5) {
      EXPECT_EQ(scans.values[v], 2.0f);
      EXPECT_NEAR(density.values[v], 32.0, 32.0 * 0.3);
    }
  }
  // Again: the fields are replaced, not appended.
  add_vertex_quality(m, c, 1.0, 1);
  EXPECT_EQ(m.scalars.size(), 3u);
  // Far from the data: the distance still holds, nothing counts.
  TriangleMesh far;
  far.vertices = {{0, 0, 5}};
  add_vertex_quality(far, c, 1.0, 1);
  EXPECT_NEAR(field(far, kDistanceToData).values[0], 5.0, 1e-6);
  EXPECT_EQ(field(far, kPointDensity).values[0], 0.0f);
  EXPECT_EQ(field(far, kScanCount).values[0], 0.0f);
  EXPECT_THROW(add_vertex_quality(far, c, 0.0, 1), std::invalid_argument);
}

}  // namespace
}  // namespace s2m::surface
