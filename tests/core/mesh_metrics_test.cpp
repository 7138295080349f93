// Tests of mesh accuracy / completeness against hand-computed distances (unit square, corner
// tetrahedron), a tessellated sphere against points on a bigger sphere, and thread independence.
#include "pipeline/core/mesh_metrics.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <utility>

#include "pipeline/core/errors.h"
#include "tests/mesh_support.h"

namespace s2m {
namespace {

TriangleMesh unit_square() {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.faces = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

// The corner tetrahedron (0,0,0), (1,0,0), (0,1,0), (0,0,1), outward faces.
TriangleMesh corner_tetrahedron() {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return m;
}

// Evenly spread points on a sphere (Fibonacci lattice).
std::vector<Eigen::Vector3f> fibonacci_sphere(size_t n, double radius) {
  std::vector<Eigen::Vector3f> p(n);
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (size_t i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * static_cast<double>(i) + 1.0) / static_cast<double>(n);
    const double r = std::sqrt(1.0 - z * z);
    const double a = golden * static_cast<double>(i);
    p[i] = (radius * Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z)).cast<float>();
  }
  return p;
}

// Smallest distance from the origin to a face plane: every point of the mesh is at least this far
// from the origin (a triangle is no nearer than its plane).
double min_plane_distance(const TriangleMesh& m) {
  double best = 1e300;
  for (const auto& f : m.faces) {
    const Eigen::Vector3d& a = m.vertices[f[0]];
    const Eigen::Vector3d n = (m.vertices[f[1]] - a).cross(m.vertices[f[2]] - a).normalized();
    best = std::min(best, std::abs(n.dot(a)));
  }
  return best;
}

TEST(DistanceStats, HandComputed) {
  const DistanceStats s = distance_stats({3, 1, 2, 4});
  EXPECT_EQ(s.count, 4u);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.p95, 4);  // ceil(0.95 * 4) = 4th smallest
  EXPECT_DOUBLE_EQ(s.max, 4);

  std::vector<double> twenty;
  for (int i = 20; i >= 1; --i) twenty.push_back(i);
  const DistanceStats t = distance_stats(twenty);
  EXPECT_DOUBLE_EQ(t.mean, 10.5);
  EXPECT_DOUBLE_EQ(t.median, 10.5);
  EXPECT_DOUBLE_EQ(t.p95, 19);  // ceil(0.95 * 20) = 19th smallest
  EXPECT_DOUBLE_EQ(t.max, 20);

  const DistanceStats one = distance_stats({0.5});
  EXPECT_DOUBLE_EQ(one.median, 0.5);
  EXPECT_DOUBLE_EQ(one.p95, 0.5);
  EXPECT_EQ(distance_stats({}).count, 0u);
  EXPECT_EQ(distance_stats({}).max, 0);
}

TEST(DistancesToMesh, UnitSquareHeightsAndOutside) {
  const TriangleMesh m = unit_square();
  const std::vector<Eigen::Vector3f> q = {
      {0.5f, 0.5f, 0.25f},    // above the interior: the height
      {0.25f, 0.75f, -0.5f},  // below, other triangle
      {0.5f, 0.5f, 0.0f},     // on the surface
      {2.0f, 0.5f, 0.0f},     // beside the edge x = 1: lateral gap
      {2.0f, 2.0f, 1.0f},     // beyond the corner (1,1,0)
      {0.5f, -1.0f, 1.0f},    // beyond the edge y = 0 and above: sqrt(1 + 1)
  };
  const std::vector<double> d = distances_to_mesh(m, q);
  ASSERT_EQ(d.size(), q.size());
  EXPECT_NEAR(d[0], 0.25, 1e-7);
  EXPECT_NEAR(d[1], 0.5, 1e-7);
  EXPECT_NEAR(d[2], 0.0, 1e-7);
  EXPECT_NEAR(d[3], 1.0, 1e-7);
  EXPECT_NEAR(d[4], std::sqrt(3.0), 1e-6);
  EXPECT_NEAR(d[5], std::sqrt(2.0), 1e-6);
}

TEST(DistancesToMesh, CornerTetrahedron) {
  const TriangleMesh m = corner_tetrahedron();
  const std::vector<Eigen::Vector3f> q = {
      {1, 1, 1},            // above the slanted face x + y + z = 1, foot (1/3,1/3,1/3) inside it
      {-1, 0.25f, 0.25f},   // in front of the face x = 0
      {-1, -1, -1},         // nearest to the corner at the origin
      {0.1f, 0.1f, 0.1f},   // inside: 0.1 to the three coordinate faces
      {2, -1, 0},           // nearest to the corner (1,0,0)
      {0.5f, 0.5f, -0.5f},  // below the face z = 0, foot (0.5,0.5,0) is on its hypotenuse edge
  };
  const std::vector<double> d = distances_to_mesh(m, q, 2);
  EXPECT_NEAR(d[0], 2.0 / std::sqrt(3.0), 1e-6);
  EXPECT_NEAR(d[1], 1.0, 1e-7);
  EXPECT_NEAR(d[2], std::sqrt(3.0), 1e-6);
  EXPECT_NEAR(d[3], 0.1, 1e-7);
  EXPECT_NEAR(d[4], std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(d[5], 0.5, 1e-7);
}

TEST(DistancesToMesh, EmptyMeshAndBadIndex) {
  TriangleMesh empty;
  const std::vector<double> d = distances_to_mesh(empty, {{0, 0, 0}, {1, 1, 1}});
  ASSERT_EQ(d.size(), 2u);
  EXPECT_TRUE(std::isinf(d[0]) && std::isinf(d[1]));

  TriangleMesh bad = unit_square();
  bad.faces.push_back({0, 2, 7});
  EXPECT_THROW(distances_to_mesh(bad, {{0, 0, 0}}), Error);
}

TEST(SampleMeshSurface, AreaUniformOnTetrahedron) {
  const TriangleMesh m = corner_tetrahedron();
  const size_t n = 100000;
  const std::vector<Eigen::Vector3d> s = sample_mesh_surface(m, n, 7);
  ASSERT_EQ(s.size(), n);
  // Every sample lies on the surface; the share on the slanted face is its share of the area,
  // (sqrt(3)/2) / (3/2 + sqrt(3)/2). Stratified sampling makes the count nearly exact.
  size_t slanted = 0;
  for (const auto& p : s) {
    const double on_plane =
        std::min({std::abs(p.x()), std::abs(p.y()), std::abs(p.z()), std::abs(p.sum() - 1.0)});
    ASSERT_LT(on_plane, 1e-12);
    EXPECT_TRUE(p.minCoeff() >= -1e-12 && p.sum() <= 1 + 1e-12);
    if (std::abs(p.sum() - 1.0) < 1e-12 && p.minCoeff() > 1e-9) ++slanted;
  }
  const double expected = (std::sqrt(3.0) / 2) / (1.5 + std::sqrt(3.0) / 2);
  EXPECT_NEAR(static_cast<double>(slanted) / n, expected, 2.0 / n);

  // Uniform within a face: the mean of samples on the face z = 0 is its centroid (1/3, 1/3, 0).
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  size_t bottom = 0;
  for (const auto& p : s) {
    if (std::abs(p.z()) < 1e-15 && std::abs(p.sum() - 1.0) > 1e-9) {
      sum += p;
      ++bottom;
    }
  }
  ASSERT_GT(bottom, 10000u);
  EXPECT_NEAR(sum.x() / bottom, 1.0 / 3, 0.01);
  EXPECT_NEAR(sum.y() / bottom, 1.0 / 3, 0.01);

  EXPECT_EQ(sample_mesh_surface(m, n, 7), s);
  EXPECT_NE(sample_mesh_surface(m, n, 8), s);
  EXPECT_TRUE(sample_mesh_surface(TriangleMesh{}, n, 7).empty());
}

// Area of the disc of radius r about the square's centre that lies inside the unit square.
double disc_in_square(double r) {
  if (r <= 0.5) return M_PI * r * r;
  const double segment = r * r * std::acos(0.5 / r) - 0.5 * std::sqrt(r * r - 0.25);
  return M_PI * r * r - 4 * segment;
}

TEST(MeshMetrics, UnitSquareAgainstItsCentreAbove) {
  // One reference point above the centre of the unit square at height h: a sample at lateral
  // offset u lies sqrt(u^2 + h^2) from it. With h = 0 the distribution of u is known in closed
  // form: mean (sqrt(2) + asinh(1)) / 6, median sqrt(0.5 / pi), max sqrt(2) / 2.
  const TriangleMesh m = unit_square();
  MeshMetricsOptions o;
  o.samples = 200000;
  o.tolerance = std::sqrt(0.5 / M_PI);
  const MeshMetrics r = mesh_metrics(m, {{0.5f, 0.5f, 0.0f}}, o);
  EXPECT_EQ(r.accuracy.count, o.samples);
  EXPECT_NEAR(r.accuracy.mean, (std::sqrt(2.0) + std::asinh(1.0)) / 6, 5e-4);
  EXPECT_NEAR(r.accuracy.median, std::sqrt(0.5 / M_PI), 1e-3);
  EXPECT_NEAR(r.accuracy_within, 0.5, 2e-3);
  EXPECT_LE(r.accuracy.max, std::sqrt(0.5) + 1e-7);
  EXPECT_GT(r.accuracy.max, std::sqrt(0.5) - 0.01);
  // p95: the radius whose disc covers 95 % of the square (bisection on the closed form).
  double lo = 0.5, hi = std::sqrt(0.5);
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (disc_in_square(mid) < 0.95 ? lo : hi) = mid;
  }
  EXPECT_NEAR(r.accuracy.p95, lo, 2e-3);
  // Completeness of the one point: it lies on the square.
  EXPECT_EQ(r.completeness.count, 1u);
  EXPECT_NEAR(r.completeness.max, 0, 1e-7);
  EXPECT_DOUBLE_EQ(r.completeness_within, 1.0);
}

TEST(MeshMetrics, CompletenessShareWithinTolerance) {
  const TriangleMesh m = unit_square();
  MeshMetricsOptions o;
  o.samples = 1000;
  o.tolerance = 0.5;
  const MeshMetrics r = mesh_metrics(m, {{0.5f, 0.5f, 0.25f}, {0.2f, 0.7f, -0.5f}, {0.5f, 0.5f, 1.0f}}, o);
  EXPECT_NEAR(r.completeness.mean, (0.25 + 0.5 + 1.0) / 3, 1e-7);
  EXPECT_NEAR(r.completeness.median, 0.5, 1e-7);
  EXPECT_NEAR(r.completeness.max, 1.0, 1e-7);
  EXPECT_DOUBLE_EQ(r.completeness_within, 2.0 / 3);
}

TEST(MeshMetrics, SphereAgainstBiggerSphere) {
  // Unit icosphere (vertices on the sphere, faces inside it) against points on the sphere of
  // radius 1.2: every mesh point has rho <= |x| <= 1 (rho: nearest face plane), so each distance
  // lies in [0.2, 1.2 - rho] both ways (for accuracy, up to the reference spacing).
  const TriangleMesh m = test::unit_icosphere(4);
  const double rho = min_plane_distance(m);
  ASSERT_GT(rho, 0.99);
  const std::vector<Eigen::Vector3f> ref = fibonacci_sphere(60000, 1.2);
  MeshMetricsOptions o;
  o.samples = 50000;
  o.tolerance = 0.2 + 0.5 * (1 - rho);
  const MeshMetrics r = mesh_metrics(m, ref, o, 2);
  const double fl = 1e-6;  // float rounding of the reference points
  EXPECT_GE(r.completeness.mean - 0.2, -fl);
  EXPECT_LE(r.completeness.max, 1.2 - rho + fl);
  EXPECT_GE(r.completeness.median, 0.2 - fl);
  // The lattice is much finer than the triangles, so the answer sits inside the sag band.
  EXPECT_GT(r.completeness_within, 0.0);
  EXPECT_LT(r.completeness_within, 1.0);
  // Nearest lattice point to a sample: at most half a spacing (~0.017 at 60 k points) sideways.
  const double spacing = 1.2 * std::sqrt(4 * M_PI / 60000.0);
  EXPECT_GE(r.accuracy.mean, 0.2 - fl);
  EXPECT_LE(r.accuracy.max, std::hypot(1.2 - rho, spacing));
  EXPECT_NEAR(r.accuracy.mean, r.completeness.mean, 0.01);

  // Points inside, on the sphere of radius 0.5: distance in [rho - 0.5, 0.5].
  const std::vector<double> inner = distances_to_mesh(m, fibonacci_sphere(5000, 0.5), 2);
  for (const double d : inner) {
    ASSERT_GE(d, rho - 0.5 - fl);
    ASSERT_LE(d, 0.5 + fl);
  }
}

TEST(MeshMetrics, IdenticalForAnyThreadCount) {
  const TriangleMesh m = test::unit_icosphere(3);
  std::vector<Eigen::Vector3f> ref = fibonacci_sphere(20000, 1.05);
  for (size_t i = 0; i < ref.size(); i += 3) ref[i] *= 0.9f;
  MeshMetricsOptions o;
  o.samples = 30000;
  o.seed = 11;
  o.tolerance = 0.06;
  const MeshMetrics a = mesh_metrics(m, ref, o, 1);
  const MeshMetrics b = mesh_metrics(m, ref, o, 2);
  const MeshMetrics c = mesh_metrics(m, ref, o, 0);
  for (const MeshMetrics* x : {&b, &c}) {
    EXPECT_EQ(a.accuracy.mean, x->accuracy.mean);
    EXPECT_EQ(a.accuracy.median, x->accuracy.median);
    EXPECT_EQ(a.accuracy.p95, x->accuracy.p95);
    EXPECT_EQ(a.accuracy.max, x->accuracy.max);
    EXPECT_EQ(a.completeness.mean, x->completeness.mean);
    EXPECT_EQ(a.completeness.p95, x->completeness.p95);
    EXPECT_EQ(a.completeness_within, x->completeness_within);
    EXPECT_EQ(a.accuracy_within, x->accuracy_within);
  }
  EXPECT_EQ(distances_to_mesh(m, ref, 1), distances_to_mesh(m, ref, 2));
  // A different seed samples other points: accuracy changes a little, completeness not at all.
  o.seed = 12;
  const MeshMetrics d = mesh_metrics(m, ref, o, 2);
  EXPECT_NE(a.accuracy.mean, d.accuracy.mean);
  EXPECT_EQ(a.completeness.mean, d.completeness.mean);
}

TEST(MeshMetrics, EmptyInputs) {
  MeshMetricsOptions o;
  o.samples = 100;
  const MeshMetrics none = mesh_metrics(TriangleMesh{}, {{0, 0, 0}}, o);
  EXPECT_EQ(none.accuracy.count, 0u);
  EXPECT_TRUE(std::isinf(none.completeness.mean));
  EXPECT_EQ(none.completeness_within, 0.0);
  const MeshMetrics noref = mesh_metrics(unit_square(), {}, o);
  EXPECT_EQ(noref.accuracy.count, 100u);
  EXPECT_TRUE(std::isinf(noref.accuracy.mean));
  EXPECT_EQ(noref.completeness.count, 0u);
}

}  // namespace
}  // namespace s2m
