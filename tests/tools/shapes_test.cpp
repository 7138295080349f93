// Tests of the analytic shapes: distance and normal functions at hand-computed points, the
// tessellation's sag bound, watertightness and volume, the blob's lack of symmetry, and reading
// the meshes the simulator scans (core read_mesh).
#include "tools/simulator/shapes.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <random>

#include "pipeline/core/errors.h"
#include "pipeline/core/mesh_io.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

constexpr double kPi = 3.14159265358979323846;
const std::vector<Shape> kAllShapes = {Shape::kSphere, Shape::kTorus, Shape::kRoundedBox, Shape::kBlob};

void expect_vec_near(const Eigen::Vector3d& actual, const Eigen::Vector3d& expected, double tol) {
  EXPECT_NEAR((actual - expected).norm(), 0.0, tol)
      << "actual " << actual.transpose() << " expected " << expected.transpose();
}

TEST(ShapesTest, SphereDistanceAndNormal) {
  ShapeParams p;
  p.radius = 2.0;
  EXPECT_DOUBLE_EQ(shape_signed_distance(Shape::kSphere, p, {3, 0, 0}), 1.0);
  EXPECT_DOUBLE_EQ(shape_signed_distance(Shape::kSphere, p, {0, 0.5, 0}), -1.5);
  EXPECT_NEAR(shape_distance(Shape::kSphere, p, {1, 1, 1}), 2.0 - std::sqrt(3.0), 1e-15);
  expect_vec_near(shape_true_normal(Shape::kSphere, p, {0, -0.5, 0}), {0, -1, 0}, 1e-15);
  expect_vec_near(shape_true_normal(Shape::kSphere, p, {3, 4, 0}), {0.6, 0.8, 0}, 1e-15);
  EXPECT_DOUBLE_EQ(shape_size(Shape::kSphere, p), 2.0);
}

TEST(ShapesTest, TorusDistanceAndNormal) {
  ShapeParams p;                                                                  // R = 0.7, r = 0.3 around z
  EXPECT_NEAR(shape_signed_distance(Shape::kTorus, p, {1.0, 0, 0}), 0.0, 1e-15);  // outer equator
  EXPECT_NEAR(shape_signed_distance(Shape::kTorus, p, {-0.4, 0, 0}), 0.0, 1e-15);  // inner equator
  EXPECT_NEAR(shape_signed_distance(Shape::kTorus, p, {0, 0, 0}), 0.4, 1e-15);     // centre of the hole
  EXPECT_NEAR(shape_signed_distance(Shape::kTorus, p, {0, 0.7, 0.5}), 0.2, 1e-15);
  EXPECT_NEAR(shape_signed_distance(Shape::kTorus, p, {0, 0.7, 0.1}), -0.2, 1e-15);  // inside the tube
  const double s = 0.6 / std::sqrt(2.0);
  EXPECT_NEAR(shape_signed_distance(Shape::kTorus, p, {0.7 + s, 0, s}), 0.3, 1e-15);
  expect_vec_near(shape_true_normal(Shape::kTorus, p, {1.0, 0, 0}), {1, 0, 0}, 1e-15);
  expect_vec_near(shape_true_normal(Shape::kTorus, p, {-0.4, 0, 0}), {1, 0, 0}, 1e-15);  // faces the hole
  expect_vec_near(shape_true_normal(Shape::kTorus, p, {0, 0.4, 0}), {0, -1, 0}, 1e-15);
  expect_vec_near(shape_true_normal(Shape::kTorus, p, {0, 0.7, 0.5}), {0, 0, 1}, 1e-15);
  expect_vec_near(shape_true_normal(Shape::kTorus, p, {0.7 + s, 0, s}), {std::sqrt(0.5), 0, std::sqrt(0.5)},
                  1e-15);
}

TEST(ShapesTest, RoundedBoxDistanceAndNormal) {
  ShapeParams p;  // inner box (0.8, 0.55, 0.35), rounding 0.2
  EXPECT_NEAR(shape_signed_distance(Shape::kRoundedBox, p, {1.0, 0, 0}), 0.0, 1e-15);
  EXPECT_NEAR(shape_signed_distance(Shape::kRoundedBox, p, {0, 0, 1}), 0.45, 1e-15);
  const Eigen::Vector3d corner_dir = Eigen::Vector3d(1, 1, 1).normalized();
  const Eigen::Vector3d corner = p.half_extents + 0.2 * corner_dir;
  EXPECT_NEAR(shape_signed_distance(Shape::kRoundedBox, p, corner), 0.0, 1e-15);
  expect_vec_near(shape_true_normal(Shape::kRoundedBox, p, corner), corner_dir, 1e-15);
  const double s = 0.3 / std::sqrt(2.0);  // 0.3 from the x-y edge of the inner box
  EXPECT_NEAR(shape_signed_distance(Shape::kRoundedBox, p, {0.8 + s, 0.55 + s, 0.1}), 0.1, 1e-15);
  expect_vec_near(shape_true_normal(Shape::kRoundedBox, p, {0.8 + s, -0.55 - s, 0.1}),
                  {std::sqrt(0.5), -std::sqrt(0.5), 0}, 1e-15);
  // Inside the inner box: the nearest face is the one the point is closest to.
  EXPECT_NEAR(shape_signed_distance(Shape::kRoundedBox, p, {0, 0, 0}), -0.55, 1e-15);
  expect_vec_near(shape_true_normal(Shape::kRoundedBox, p, {0, 0, -0.01}), {0, 0, -1}, 1e-15);
  EXPECT_NEAR(shape_signed_distance(Shape::kRoundedBox, p, {0.1, -0.5, 0}), -0.25, 1e-15);
  expect_vec_near(shape_true_normal(Shape::kRoundedBox, p, {0.1, -0.5, 0}), {0, -1, 0}, 1e-15);
  EXPECT_DOUBLE_EQ(shape_size(Shape::kRoundedBox, p), 1.0);
}

// An axisymmetric blob r(theta) = 1 + 0.1 (3 cos^2 theta - 1), whose normal follows from the
// polar curve: n ~ r e_r - (dr/dtheta) e_theta.
TEST(ShapesTest, BlobRadiusAndNormalMatchPolarCurve) {
  ShapeParams p;
  p.blob_coefficients.fill(0.0);
  p.blob_coefficients[7] = 0.1;                                                  // 3z^2 - 1
  EXPECT_NEAR(shape_signed_distance(Shape::kBlob, p, {0, 0, 1.2}), 0.0, 1e-15);  // pole: r = 1.2
  EXPECT_NEAR(shape_signed_distance(Shape::kBlob, p, {0.9, 0, 0}), 0.0, 1e-15);  // equator: r = 0.9
  expect_vec_near(shape_true_normal(Shape::kBlob, p, {0, 0, 3}), {0, 0, 1}, 1e-15);
  expect_vec_near(shape_true_normal(Shape::kBlob, p, {0, 0.5, 0}), {0, 1, 0}, 1e-15);
  for (double theta_deg : {20.0, 45.0, 70.0, 130.0}) {
    const double th = theta_deg * kPi / 180;
    const double r = 1 + 0.1 * (3 * std::cos(th) * std::cos(th) - 1);
    const double dr = -0.6 * std::cos(th) * std::sin(th);
    const Eigen::Vector3d e_r(std::sin(th), 0, std::cos(th)), e_th(std::cos(th), 0, -std::sin(th));
    const Eigen::Vector3d expected = (r * e_r - dr * e_th).normalized();
    expect_vec_near(shape_true_normal(Shape::kBlob, p, 0.7 * e_r), expected, 1e-12);
    EXPECT_NEAR(shape_signed_distance(Shape::kBlob, p, r * e_r), 0.0, 1e-15);
    // Off the surface along the normal the first-order distance is good to O(delta^2).
    for (double delta : {1e-3, -1e-3}) {
      EXPECT_NEAR(shape_signed_distance(Shape::kBlob, p, r * e_r + delta * expected), delta, 2e-6);
    }
  }
}

TEST(ShapesTest, DefaultBlobDistanceIsFirstOrderAccurate) {
  const ShapeParams p;
  std::mt19937_64 gen(3);
  std::normal_distribution<double> normal;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d d = Eigen::Vector3d(normal(gen), normal(gen), normal(gen)).normalized();
    // Find the surface point along d by bisection of the sign of the distance, then step off it.
    double lo = 0.1, hi = 2.0;
    for (int k = 0; k < 80; ++k) {
      const double mid = 0.5 * (lo + hi);
      (shape_signed_distance(Shape::kBlob, p, mid * d) < 0 ? lo : hi) = mid;
    }
    const Eigen::Vector3d q = lo * d;
    const Eigen::Vector3d n = shape_true_normal(Shape::kBlob, p, q);
    EXPECT_GT(n.dot(d), 0.0);  // star-shaped: the normal points away from the centre
    EXPECT_NEAR(shape_signed_distance(Shape::kBlob, p, q + 1e-3 * n), 1e-3, 3e-5);
    EXPECT_NEAR(shape_signed_distance(Shape::kBlob, p, q - 1e-3 * n), -1e-3, 3e-5);
  }
}

TEST(ShapesTest, NamesRoundTripAndUnknownNameThrows) {
  for (Shape s : kAllShapes) EXPECT_EQ(parse_shape(shape_name(s)), s);
  EXPECT_THROW(parse_shape("cube"), std::invalid_argument);
}

TEST(ShapesTest, ParamsForSizeScaleEveryShape) {
  for (Shape s : kAllShapes) {
    const ShapeParams p = shape_params_for_size(s, 2.5);
    EXPECT_NEAR(shape_size(s, p), 2.5, 1e-12) << shape_name(s);
  }
  EXPECT_THROW(shape_params_for_size(Shape::kSphere, 0.0), std::invalid_argument);
}

TEST(ShapesTest, InvalidParamsAreRejectedNamingTheField) {
  ShapeParams p;
  p.minor_radius = 0.8;  // > major radius: self-intersecting torus
  try {
    check_shape_params(Shape::kTorus, p);
    FAIL() << "expected invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("minor_radius"), std::string::npos) << e.what();
  }
  ShapeParams blob;
  blob.blob_coefficients[7] = 0.6;  // the radius could reach zero
  EXPECT_THROW(check_shape_params(Shape::kBlob, blob), std::invalid_argument);
  ShapeParams box;
  box.rounding_radius = 0;
  EXPECT_THROW(make_shape(Shape::kRoundedBox, box), std::invalid_argument);
  ShapeParams sag;
  sag.max_relative_sag = 0;
  EXPECT_THROW(check_shape_params(Shape::kSphere, sag), std::invalid_argument);
}

// Volume enclosed by a closed mesh (divergence theorem); positive when faces point outward.
double mesh_volume(const TriangleMesh& m) {
  double v = 0;
  for (const auto& f : m.faces) v += m.vertices[f[0]].dot(m.vertices[f[1]].cross(m.vertices[f[2]])) / 6.0;
  return v;
}

double analytic_volume(Shape s, const ShapeParams& p) {
  switch (s) {
    case Shape::kSphere:
      return 4.0 / 3.0 * kPi * std::pow(p.radius, 3);
    case Shape::kTorus:
      return 2 * kPi * kPi * p.major_radius * p.minor_radius * p.minor_radius;
    case Shape::kRoundedBox: {
      const Eigen::Vector3d& e = p.half_extents;
      const double r = p.rounding_radius;
      return 8 * e.prod() + 8 * r * (e.x() * e.y() + e.y() * e.z() + e.z() * e.x()) +
             2 * kPi * r * r * e.sum() + 4.0 / 3.0 * kPi * r * r * r;
    }
    case Shape::kBlob:
      return 0;  // no closed form; checked against the sphere bound instead
  }
  return 0;
}

class TessellationTest : public ::testing::TestWithParam<Shape> {};

TEST_P(TessellationTest, VerticesOnSurfaceAndSagWithinBound) {
  const Shape s = GetParam();
  ShapeParams p = shape_params_for_size(s, 2.0);
  p.max_relative_sag = 4e-4;
  const TriangleMesh m = make_shape(s, p);
  const double size = shape_size(s, p);
  for (const auto& v : m.vertices) ASSERT_LT(shape_distance(s, p, v), 1e-12 * size);
  const double bound = p.max_relative_sag * size;
  EXPECT_LE(measure_sag(m, s, p), bound);
  // Independent, denser check: a 6x6 barycentric lattice on every 7th triangle.
  double worst = 0;
  for (size_t f = 0; f < m.faces.size(); f += 7) {
    const auto& t = m.faces[f];
    for (int i = 0; i <= 6; ++i) {
      for (int j = 0; i + j <= 6; ++j) {
        const double a = i / 6.0, b = j / 6.0;
        const Eigen::Vector3d x =
            (1 - a - b) * m.vertices[t[0]] + a * m.vertices[t[1]] + b * m.vertices[t[2]];
        worst = std::max(worst, shape_distance(s, p, x));
      }
    }
  }
  EXPECT_LE(worst, bound);
  // Not absurdly fine either: the sag is used, within a factor of 8 of the budget.
  EXPECT_GT(measure_sag(m, s, p), bound / 8);
}

TEST_P(TessellationTest, ClosedOrientedManifoldWithTheRightVolume) {
  const Shape s = GetParam();
  ShapeParams p;
  p.max_relative_sag = 3e-4;
  const TriangleMesh m = make_shape(s, p);
  // Every directed edge appears once and its reverse once: closed, consistently oriented.
  std::map<std::pair<int, int>, int> directed;
  for (const auto& f : m.faces) {
    ASSERT_NE(f[0], f[1]);
    ASSERT_NE(f[1], f[2]);
    ASSERT_NE(f[0], f[2]);
    for (int k = 0; k < 3; ++k) ++directed[{f[k], f[(k + 1) % 3]}];
  }
  for (const auto& [edge, count] : directed) {
    ASSERT_EQ(count, 1) << "edge " << edge.first << "-" << edge.second;
    ASSERT_EQ(directed.count({edge.second, edge.first}), 1u)
        << "open edge " << edge.first << "-" << edge.second;
  }
  // Euler characteristic: 2 for the sphere-like shapes, 0 for the torus.
  const long chi = static_cast<long>(m.vertices.size()) - static_cast<long>(directed.size() / 2) +
                   static_cast<long>(m.faces.size());
  EXPECT_EQ(chi, s == Shape::kTorus ? 0 : 2);
  const double volume = mesh_volume(m);
  EXPECT_GT(volume, 0.0);  // outward faces
  if (s != Shape::kBlob) {
    // Inscribed facets lose at most (area x sag) of volume.
    EXPECT_NEAR(volume, analytic_volume(s, p), 20 * p.max_relative_sag * analytic_volume(s, p));
    // Convex shapes contain their inscribed polyhedron.
    if (s != Shape::kTorus) {
      EXPECT_LE(volume, analytic_volume(s, p) * (1 + 1e-12));
    }
  }
  // Each face's normal agrees with the analytic normal at its centroid.
  for (const auto& f : m.faces) {
    const Eigen::Vector3d n =
        (m.vertices[f[1]] - m.vertices[f[0]]).cross(m.vertices[f[2]] - m.vertices[f[0]]);
    const Eigen::Vector3d c = (m.vertices[f[0]] + m.vertices[f[1]] + m.vertices[f[2]]) / 3;
    ASSERT_GT(n.normalized().dot(shape_true_normal(s, p, c)), 0.99);
  }
}

TEST_P(TessellationTest, CoarserToleranceGivesFewerTriangles) {
  const Shape s = GetParam();
  ShapeParams fine, coarse;
  fine.max_relative_sag = 2e-4;
  coarse.max_relative_sag = 2e-3;
  const TriangleMesh mf = make_shape(s, fine), mc = make_shape(s, coarse);
  EXPECT_LT(mc.faces.size() * 4, mf.faces.size());  // sag ~ h^2: 10x tolerance, ~10x fewer faces
  EXPECT_LE(measure_sag(mc, s, coarse), 2e-3 * shape_size(s, coarse));
}

INSTANTIATE_TEST_SUITE_P(AllShapes, TessellationTest, ::testing::ValuesIn(kAllShapes),
                         [](const ::testing::TestParamInfo<Shape>& info) { return shape_name(info.param); });

// RMS distance of the rotated surface samples to the unrotated surface.
double rotation_mismatch(Shape s, const ShapeParams& p, const std::vector<Eigen::Vector3d>& samples,
                         const Eigen::Matrix3d& rotation) {
  double sum = 0;
  for (const auto& v : samples) sum += std::pow(shape_distance(s, p, rotation * v), 2);
  return std::sqrt(sum / samples.size());
}

TEST(ShapesTest, BlobHasNoRotationalSymmetry) {
  ShapeParams p;
  p.max_relative_sag = 1e-3;
  const TriangleMesh m = make_shape(Shape::kBlob, p);
  std::vector<Eigen::Vector3d> samples;
  for (size_t i = 0; i < m.vertices.size(); i += 37) samples.push_back(m.vertices[i]);
  // Quarter and half turns about each axis move the surface by a tenth of its size.
  for (int axis = 0; axis < 3; ++axis) {
    for (double deg : {90.0, 180.0, 270.0}) {
      const Eigen::Matrix3d r =
          Eigen::AngleAxisd(deg * kPi / 180, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
      EXPECT_GT(rotation_mismatch(Shape::kBlob, p, samples, r), 0.05)
          << "axis " << axis << " " << deg << " deg";
    }
  }
  // No rotation by 20 degrees or more (2000 sampled) maps it onto itself: the best one still
  // leaves an RMS gap of several percent of the size, so the identity is the only fit.
  std::mt19937_64 gen(11);
  std::normal_distribution<double> normal;
  double best = 1e9;
  int tried = 0;
  while (tried < 2000) {
    Eigen::Quaterniond q(normal(gen), normal(gen), normal(gen), normal(gen));
    q.normalize();
    if (Eigen::AngleAxisd(q).angle() < 20 * kPi / 180) continue;
    ++tried;
    best = std::min(best, rotation_mismatch(Shape::kBlob, p, samples, q.toRotationMatrix()));
  }
  EXPECT_GT(best, 0.02);
  // The measure does detect a symmetry where there is one.
  ShapeParams tp;
  tp.max_relative_sag = 1e-3;
  const TriangleMesh torus = make_shape(Shape::kTorus, tp);
  std::vector<Eigen::Vector3d> torus_samples;
  for (size_t i = 0; i < torus.vertices.size(); i += 37) torus_samples.push_back(torus.vertices[i]);
  EXPECT_LT(rotation_mismatch(Shape::kTorus, tp, torus_samples,
                              Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix()),
            1e-12);
}

TEST(ReadMeshTest, ReadsOffObjAndPly) {
  const std::string dir = test::scratch_dir("shapes_read_mesh");
  {
    std::ofstream off(dir + "/tet.off");
    off << "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  }
  const TriangleMesh tet = read_mesh(dir + "/tet.off");
  ASSERT_EQ(tet.vertices.size(), 4u);
  ASSERT_EQ(tet.faces.size(), 4u);
  expect_vec_near(tet.vertices[3], {0, 0, 1}, 0);
  EXPECT_NEAR(mesh_volume(tet), 1.0 / 6.0, 1e-15);

  {
    std::ofstream obj(dir + "/quad.obj");  // one quad: split into two triangles
    obj << "v 0 0 0\nv 2 0 0\nv 2 3 0\nv 0 3 0.5\nf 1 2 3 4\n";
  }
  const TriangleMesh quad = read_mesh(dir + "/quad.obj");
  EXPECT_EQ(quad.vertices.size(), 4u);
  EXPECT_EQ(quad.faces.size(), 2u);
  expect_vec_near(quad.vertices[3], {0, 3, 0.5}, 0);

  {
    std::ofstream ply(dir + "/tri.ply");
    ply << "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double "
           "z\n"
           "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
           "0.1 0.2 0.3\n1.25 0 0\n0 1 0\n3 0 1 2\n";
  }
  const TriangleMesh tri = read_mesh(dir + "/tri.ply");
  ASSERT_EQ(tri.faces.size(), 1u);
  // OpenMesh's readers pass coordinates through single precision.
  expect_vec_near(tri.vertices[0], {0.1, 0.2, 0.3}, 1e-7);
  expect_vec_near(tri.vertices[1], {1.25, 0, 0}, 0);
}

TEST(ReadMeshTest, ErrorsNameTheFile) {
  const std::string dir = test::scratch_dir("shapes_read_mesh_errors");
  auto expect_io_error = [](const std::string& path) {
    try {
      read_mesh(path);
      FAIL() << "expected IoError for " << path;
    } catch (const IoError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    }
  };
  expect_io_error(dir + "/missing.ply");
  {
    std::ofstream bad(dir + "/garbage.off");
    bad << "this is not a mesh\n";
  }
  expect_io_error(dir + "/garbage.off");
  {
    std::ofstream stl(dir + "/mesh.xyz");
    stl << "0 0 0\n";
  }
  expect_io_error(dir + "/mesh.xyz");
}

TEST(RadialBumps, HandComputedDisplacements) {
  TriangleMesh mesh;
  // On the bump's axis, 90 degrees off it, and opposite; plus the origin, which stays.
  mesh.vertices = {{0, 0, 2}, {3, 0, 0}, {0, 0, -1}, {0, 0, 0}};
  mesh.normals = {{0, 0, 1}, {1, 0, 0}, {0, 0, -1}, {0, 0, 1}};
  mesh.faces = {{0, 1, 2}};
  add_radial_bumps(&mesh, {RadialBump{Eigen::Vector3d::UnitZ(), 0.1, 0.5}});
  // scale = 1 + 0.1 exp(-(1 - cos angle) / 0.25): 1.1 on the axis, 1 + 0.1 e^-4 at 90 degrees,
  // 1 + 0.1 e^-8 opposite.
  expect_vec_near(mesh.vertices[0], {0, 0, 2.2}, 1e-12);
  expect_vec_near(mesh.vertices[1], {3 * (1 + 0.1 * std::exp(-4.0)), 0, 0}, 1e-12);
  expect_vec_near(mesh.vertices[2], {0, 0, -(1 + 0.1 * std::exp(-8.0))}, 1e-12);
  expect_vec_near(mesh.vertices[3], {0, 0, 0}, 0);
  EXPECT_TRUE(mesh.normals.empty()) << "the old normals no longer hold";
  EXPECT_EQ(mesh.faces.size(), 1u);

  // A dent deeper than the radius would turn the surface inside out.
  TriangleMesh deep;
  deep.vertices = {{1, 0, 0}};
  EXPECT_THROW(add_radial_bumps(&deep, {RadialBump{Eigen::Vector3d::UnitX(), -1.5, 0.3}}), std::invalid_argument);
}

TEST(RadialBumps, RandomBumpsFollowTheirRangesAndTheSeed) {
  const std::vector<RadialBump> a = random_bumps(200, 0.06, 0.05, 0.12, 3);
  const std::vector<RadialBump> b = random_bumps(200, 0.06, 0.05, 0.12, 3);
  const std::vector<RadialBump> c = random_bumps(200, 0.06, 0.05, 0.12, 4);
  ASSERT_EQ(a.size(), 200u);
  int positive = 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_NEAR(a[i].direction.norm(), 1.0, 1e-12);
    EXPECT_GE(std::abs(a[i].height), 0.03);
    EXPECT_LE(std::abs(a[i].height), 0.06);
    EXPECT_GE(a[i].width, 0.05);
    EXPECT_LE(a[i].width, 0.12);
    EXPECT_EQ(a[i].direction, b[i].direction);
    EXPECT_EQ(a[i].height, b[i].height);
    positive += a[i].height > 0;
    mean += a[i].direction / 200.0;
  }
  EXPECT_NE(a[0].direction, c[0].direction);
  // Both signs, and directions spread over the sphere (the mean of 200 uniform unit vectors has
  // a standard deviation of about 0.04 per axis).
  EXPECT_GT(positive, 60);
  EXPECT_LT(positive, 140);
  EXPECT_LT(mean.norm(), 0.25);
  EXPECT_THROW(random_bumps(5, 0, 0.05, 0.12, 1), std::invalid_argument);
  EXPECT_THROW(random_bumps(5, 0.06, 0.2, 0.1, 1), std::invalid_argument);
}

}  // namespace
}  // namespace s2m
