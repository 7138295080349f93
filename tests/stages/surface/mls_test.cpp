// MLS surface: the function against hand-computed values on a plane, the mesh of simulated sphere
// scans against the true sphere, an open patch stays open, and `auto`'s choice of method.
#include "stages/surface/mls.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "pipeline/core/errors.h"
#include "pipeline/core/mesh_check.h"
#include "stages/surface/merge.h"
#include "stages/surface/surface_stage.h"
#include "tests/stages/surface/sim_scans.h"

namespace s2m::surface {
namespace {

// A jittered grid on the plane z = 0 with normals +z, spacing 1.
void plane_points(int side, std::vector<Eigen::Vector3f>* points, std::vector<Eigen::Vector3f>* normals) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> jitter(-0.25f, 0.25f);
  for (int i = 0; i < side; ++i) {
    for (int j = 0; j < side; ++j) {
      points->emplace_back(static_cast<float>(i) + jitter(rng), static_cast<float>(j) + jitter(rng), 0.0f);
      normals->emplace_back(0.0f, 0.0f, 1.0f);
    }
  }
}

TEST(MlsFunction, IsTheSignedDistanceAboveAndBelowAPlane) {
  std::vector<Eigen::Vector3f> p, n;
  plane_points(20, &p, &n);
  const MlsFunction f(p, n, 1.5, 16);
  // Every tangent plane is the plane itself, so any weighting gives z exactly.
  const std::vector<Eigen::Vector3d> at = {{10, 10, 0.3}, {5.5, 7.2, -0.8}, {12, 3, 0}, {40, 40, 2}};
  std::vector<double> v;
  f.evaluate(at, &v, 2);
  ASSERT_EQ(v.size(), at.size());
  for (size_t i = 0; i < at.size(); ++i) EXPECT_NEAR(v[i], at[i].z(), 1e-6) << i;
}

TEST(MlsFunction, WeighsTheNearerTangentPlaneAsTheGaussianSays) {
  // Two points with tangent planes z = 0 (at the origin) and z = 1 (at (2, 0, 1)); at x = (0, 0, 0.5)
  // the squared distances are 0.25 and 4.25: w = exp(-d^2 / h^2), h = 1, relative to the nearest.
  const std::vector<Eigen::Vector3f> p = {{0, 0, 0}, {2, 0, 1}};
  const std::vector<Eigen::Vector3f> n = {{0, 0, 1}, {0, 0, 1}};
  const MlsFunction f(p, n, 1.0, 2);
  std::vector<double> v;
  f.evaluate({{0, 0, 0.5}}, &v);
  const double w0 = 1.0, w1 = std::exp(-(4.25 - 0.25));
  EXPECT_NEAR(v[0], (w0 * 0.5 + w1 * -0.5) / (w0 + w1), 1e-12);
}

const test::MergedScans& sphere_data() { return test::noisy_sphere_scans(); }

double rms_sphere_distance(const TriangleMesh& mesh) {
  double sum = 0;
  for (const auto& v : mesh.vertices) sum += std::pow(v.cast<double>().norm() - 1.0, 2);
  return std::sqrt(sum / static_cast<double>(mesh.vertex_count()));
}

TEST(MlsReconstruct, SimulatedSphereIsAccurateManifoldAndTheSameForAnyThreadCount) {
  const test::MergedScans& d = sphere_data();
  const MergedCloud thin = thin_cloud(d.merged, 2 * d.resolution);
  MlsOptions o;
  o.grid_spacing = 2 * d.resolution;
  o.kernel_radius = 3 * d.resolution;
  o.band_distance = 3 * d.resolution;
  o.band_points = &d.merged.points;
  MlsResult a = mls_reconstruct(thin.points, thin.normals, o, 1);
  const MlsResult b = mls_reconstruct(thin.points, thin.normals, o, 2);
  ASSERT_EQ(a.mesh.faces, b.mesh.faces);
  EXPECT_EQ(a.mesh.vertices, b.mesh.vertices);
  ASSERT_GT(a.mesh.face_count(), 1000u);
  const MeshReport report = check_and_clean_mesh(a.mesh);
  EXPECT_TRUE(report.manifold());
  EXPECT_EQ(report.faces_flipped, 0u);  // already outward
  // The sphere is seen from every side: the band holds it all, and it closes.
  EXPECT_TRUE(report.closed);
  EXPECT_EQ(report.components, 1u);
  const double rms = rms_sphere_distance(a.mesh);
  RecordProperty("rms_over_resolution", std::to_string(rms / d.resolution));
  EXPECT_LT(rms, 0.5 * d.resolution);
}

TEST(MlsReconstruct, AnOpenPatchStaysOpenAndEndsNearItsData) {
  std::vector<Eigen::Vector3f> p, n;
  plane_points(30, &p, &n);
  MlsOptions o;
  o.grid_spacing = 1;
  o.kernel_radius = 1.5;
  o.band_distance = 2;
  const MlsResult r = mls_reconstruct(p, n, o, 2);
  ASSERT_GT(r.mesh.face_count(), 100u);
  double lo = 1e9, hi = -1e9;
  for (const auto& v : r.mesh.vertices) {
    EXPECT_NEAR(v.z(), 0.0, 1e-4);  // the zero set of an exact plane is the plane
    lo = std::min<double>({lo, v.x(), v.y()});
    hi = std::max<double>({hi, v.x(), v.y()});
  }
  // Data span [-0.25, 29.25]; surface beyond it is dropped at the band (2) plus a cube.
  EXPECT_GT(lo, -0.25 - 3.0);
  EXPECT_LT(hi, 29.25 + 3.0);
  TriangleMesh mesh = r.mesh;
  EXPECT_FALSE(check_and_clean_mesh(mesh).closed);
}

TEST(MlsReconstruct, BadInputsNameTheProblem) {
  std::vector<Eigen::Vector3f> p, n;
  plane_points(5, &p, &n);
  MlsOptions o;
  o.grid_spacing = 1;
  o.kernel_radius = 1;
  const auto message = [&](const MlsOptions& options, size_t normals) {
    try {
      std::vector<Eigen::Vector3f> nn(n.begin(), n.begin() + static_cast<long>(normals));
      mls_reconstruct(p, nn, options);
    } catch (const StageError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(o, n.size()).find("needs a band"), std::string::npos);
  o.band_distance = 1;
  EXPECT_NE(message(o, 3).find("25 points but 3 normals"), std::string::npos);
  o.kernel_radius = 0;
  EXPECT_NE(message(o, n.size()).find("kernel_radius"), std::string::npos);
}

MergedCloud box_with_sensors(const std::vector<std::optional<Eigen::Vector3d>>& sensors) {
  MergedCloud m;
  m.points = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}, {0, 0, 3}};
  m.normals.assign(4, Eigen::Vector3f(0, 0, 1));
  m.scan.assign(4, 0);
  m.sensors = sensors;
  return m;
}

TEST(AutoMethod, MlsWhenMostScannersStandInsideTheDataElsePoisson) {
  SurfaceOptions o;  // method auto
  EXPECT_EQ(auto_method(o, box_with_sensors({Eigen::Vector3d(5, 5, 1.5), Eigen::Vector3d(2, 2, 1)})),
            SurfaceMethod::kMls);
  // Two of three inside: more than half.
  EXPECT_EQ(auto_method(o, box_with_sensors({Eigen::Vector3d(5, 5, 1.5), Eigen::Vector3d(2, 2, 1),
                                             Eigen::Vector3d(50, 5, 1)})),
            SurfaceMethod::kMls);
  // One of two: not more than half. Scanners without a position (a view direction) count outside.
  EXPECT_EQ(auto_method(o, box_with_sensors({Eigen::Vector3d(5, 5, 1.5), Eigen::Vector3d(50, 5, 1)})),
            SurfaceMethod::kPoisson);
  EXPECT_EQ(auto_method(o, box_with_sensors({std::nullopt, std::nullopt})), SurfaceMethod::kPoisson);
  // A closed surface needs Poisson whatever the scanners.
  o.watertight = true;
  EXPECT_EQ(auto_method(o, box_with_sensors({Eigen::Vector3d(5, 5, 1.5)})), SurfaceMethod::kPoisson);
  o.watertight = false;
  o.method = SurfaceMethod::kAdvancingFront;
  EXPECT_EQ(auto_method(o, box_with_sensors({Eigen::Vector3d(5, 5, 1.5)})), SurfaceMethod::kAdvancingFront);
}

TEST(AutoMethod, TheSimulatedSphereRigChoosesPoisson) {
  // Views from outside the object, each scanner's position known.
  const MergedCloud& m = sphere_data().merged;
  size_t known = 0;
  for (const auto& s : m.sensors) known += s.has_value() ? 1 : 0;
  EXPECT_EQ(known, m.sensors.size());
  EXPECT_GT(known, 0u);
  EXPECT_EQ(auto_method(SurfaceOptions(), m), SurfaceMethod::kPoisson);
}

TEST(AutoMethod, MlsRefusesAWatertightSurfaceAndNoBand) {
  SurfaceOptions o;
  o.method = SurfaceMethod::kMls;
  o.watertight = true;
  EXPECT_THROW(check_options(o), StageError);
  o.watertight = false;
  o.trim_distance = Length::Absolute(0);
  try {
    check_options(o);
    ADD_FAILURE() << "no error";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find("trim_distance"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace s2m::surface
