// Advancing-front reconstruction on dense, clean samples of a sphere: an interpolating, closed,
// genus-0 mesh whose vertices are the input points, oriented by the input normals.
#include "stages/surface/advancing_front.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "pipeline/core/errors.h"
#include "pipeline/core/mesh_check.h"

namespace s2m::surface {
namespace {

// Fibonacci lattice on the unit sphere: near-uniform spacing ~ sqrt(4 pi / n).
std::vector<Eigen::Vector3f> sphere_points(int n, double min_z = -2) {
  std::vector<Eigen::Vector3f> out;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n;
    const double r = std::sqrt(1.0 - z * z);
    if (z < min_z) continue;
    out.emplace_back(static_cast<float>(r * std::cos(golden * i)),
                     static_cast<float>(r * std::sin(golden * i)), static_cast<float>(z));
  }
  return out;
}

double signed_volume(const TriangleMesh& m) {
  double v = 0;
  for (const auto& f : m.faces) v += m.vertices[f[0]].dot(m.vertices[f[1]].cross(m.vertices[f[2]])) / 6.0;
  return v;
}

TEST(AdvancingFront, DenseSphereIsClosedGenusZeroThroughTheInputPoints) {
  const auto points = sphere_points(4000);
  const AdvancingFrontResult r = advancing_front_reconstruct(points, points, AdvancingFrontOptions());
  const MeshReport report = inspect_mesh(r.mesh);
  EXPECT_TRUE(report.closed);
  EXPECT_TRUE(report.manifold());
  EXPECT_EQ(report.components, 1u);
  EXPECT_EQ(r.mesh.vertex_count(), points.size());
  EXPECT_EQ(static_cast<long>(r.mesh.vertex_count()) - static_cast<long>(r.mesh.face_count()) / 2, 2);
  for (size_t i = 0; i < points.size(); ++i) {
    ASSERT_EQ(r.mesh.vertices[i], points[i].cast<double>());  // interpolating, input order kept
  }
  // Outward, and the inscribed polyhedron's volume is just under the sphere's: the chord sag of
  // triangles with edges ~ 0.056 is ~ 0.0004, so the volume is within 0.2 % of 4/3 pi.
  const double volume = signed_volume(r.mesh);
  EXPECT_LT(volume, 4.0 / 3.0 * M_PI);
  EXPECT_GT(volume, 0.998 * 4.0 / 3.0 * M_PI);
}

TEST(AdvancingFront, OrientationFollowsTheInputNormals) {
  const auto points = sphere_points(2000);
  std::vector<Eigen::Vector3f> inward;
  for (const auto& p : points) inward.push_back(-p);
  const AdvancingFrontResult r = advancing_front_reconstruct(points, inward, AdvancingFrontOptions());
  EXPECT_LT(signed_volume(r.mesh), 0);
}

TEST(AdvancingFront, OpenCapHasABoundaryAndOutwardFaces) {
  const auto points = sphere_points(4000, 0.3);  // the cap above z = 0.3
  const AdvancingFrontResult r = advancing_front_reconstruct(points, points, AdvancingFrontOptions());
  const MeshReport report = inspect_mesh(r.mesh);
  EXPECT_FALSE(report.closed);
  EXPECT_GT(report.boundary_edges, 0u);
  EXPECT_TRUE(report.manifold());
  for (const auto& f : r.mesh.faces) {
    const Eigen::Vector3d n =
        (r.mesh.vertices[f[1]] - r.mesh.vertices[f[0]]).cross(r.mesh.vertices[f[2]] - r.mesh.vertices[f[0]]);
    ASSERT_GT(n.dot(r.mesh.vertices[f[0]]), 0);
  }
}

TEST(AdvancingFront, BadOptionsAndInputsAreErrors) {
  const auto points = sphere_points(100);
  AdvancingFrontOptions o;
  o.beta = 2.0;
  try {
    advancing_front_reconstruct(points, points, o);
    FAIL() << "expected StageError";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find("beta"), std::string::npos) << e.what();
  }
  o = AdvancingFrontOptions();
  o.radius_ratio_bound = 0;
  EXPECT_THROW(advancing_front_reconstruct(points, points, o), StageError);
  EXPECT_THROW(
      advancing_front_reconstruct({points[0], points[1]}, {points[0], points[1]}, AdvancingFrontOptions()),
      StageError);
  EXPECT_THROW(advancing_front_reconstruct(points, {points[0]}, AdvancingFrontOptions()), StageError);
}

}  // namespace
}  // namespace s2m::surface
