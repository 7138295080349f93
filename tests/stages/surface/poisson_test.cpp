// Poisson reconstruction: marching tetrahedra on analytic level sets (closed, manifold, right
// topology, near the true surface) and CGAL's implicit function on simulated sphere scans.
#include "stages/surface/poisson.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pipeline/core/errors.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh_check.h"
#include "stages/preprocess/preprocess.h"
#include "stages/surface/merge.h"
#include "tests/stages/surface/sim_scans.h"

namespace s2m::surface {
namespace {

double sphere_distance(const Eigen::Vector3d& p) { return p.norm() - 1.0; }
double torus_distance(const Eigen::Vector3d& p) {
  const double ring = std::hypot(p.x(), p.y()) - 0.7;
  return std::hypot(ring, p.z()) - 0.3;
}

BatchEvaluator analytic(double (*f)(const Eigen::Vector3d&)) {
  return [f](const std::vector<Eigen::Vector3d>& at, std::vector<double>* out) {
    for (size_t i = 0; i < at.size(); ++i) (*out)[i] = f(at[i]);
  };
}

double rms_distance(const TriangleMesh& mesh, double (*f)(const Eigen::Vector3d&)) {
  double sum = 0;
  for (const auto& v : mesh.vertices) sum += f(v) * f(v);
  return std::sqrt(sum / static_cast<double>(mesh.vertices.size()));
}

// Euler characteristic V - E + F of a closed triangle mesh (E = 3F/2).
long euler(const TriangleMesh& mesh) {
  return static_cast<long>(mesh.vertex_count()) - static_cast<long>(mesh.face_count()) / 2;
}

LevelSetGrid grid_of(double spacing) {
  LevelSetGrid g;
  g.origin = Eigen::Vector3d::Constant(-1.5 - 0.37 * spacing);
  g.spacing = spacing;
  return g;
}

TEST(MarchingTetrahedra, SphereFromOneSeedIsClosedManifoldGenusZero) {
  // One seed point suffices: the zero set is tracked across cube faces to the whole sphere.
  const std::vector<Eigen::Vector3f> seeds = {Eigen::Vector3f(1, 0, 0)};
  LevelSetResult r = mesh_level_set(analytic(sphere_distance), seeds, grid_of(0.05));
  const MeshReport report = inspect_mesh(r.mesh);
  EXPECT_TRUE(report.closed);
  EXPECT_TRUE(report.manifold());
  EXPECT_EQ(report.components, 1u);
  EXPECT_EQ(euler(r.mesh), 2);
  // Vertices interpolate an exact distance function linearly along edges no longer than
  // sqrt(3) h: the error is of the order h^2 / R.
  EXPECT_LT(rms_distance(r.mesh, sphere_distance), 0.05 * 0.05);
  // Outward orientation: the signed volume is the sphere's (4/3 pi) within the chord error.
  double volume = 0;
  for (const auto& f : r.mesh.faces) {
    volume += r.mesh.vertices[f[0]].dot(r.mesh.vertices[f[1]].cross(r.mesh.vertices[f[2]])) / 6.0;
  }
  EXPECT_NEAR(volume, 4.0 / 3.0 * M_PI, 0.01);
}

TEST(MarchingTetrahedra, TorusIsClosedManifoldGenusOne) {
  const std::vector<Eigen::Vector3f> seeds = {Eigen::Vector3f(1.0f, 0, 0), Eigen::Vector3f(0, -0.4f, 0)};
  LevelSetResult r = mesh_level_set(analytic(torus_distance), seeds, grid_of(0.04));
  const MeshReport report = inspect_mesh(r.mesh);
  EXPECT_TRUE(report.closed);
  EXPECT_TRUE(report.manifold());
  EXPECT_EQ(report.components, 1u);
  EXPECT_EQ(euler(r.mesh), 0);
  EXPECT_LT(rms_distance(r.mesh, torus_distance), 0.04 * 0.04 / 0.3);
}

TEST(MarchingTetrahedra, SeedsAwayFromTheSurfaceMeshNothing) {
  const std::vector<Eigen::Vector3f> seeds = {Eigen::Vector3f(0, 0, 0)};
  const LevelSetResult r = mesh_level_set(analytic(sphere_distance), seeds, grid_of(0.1));
  EXPECT_EQ(r.mesh.face_count(), 0u);
  EXPECT_EQ(r.evaluations, 8u);
}

TEST(MarchingTetrahedra, CellLimitIsAnError) {
  LevelSetGrid g = grid_of(0.01);
  g.max_cells = 1000;
  const std::vector<Eigen::Vector3f> seeds = {Eigen::Vector3f(1, 0, 0)};
  EXPECT_THROW(mesh_level_set(analytic(sphere_distance), seeds, g), StageError);
}

// Noisy sphere scans preprocessed and merged under their true poses, made once.
const test::MergedScans& sphere_data() { return test::noisy_sphere_scans(); }

TEST(PoissonReconstruct, SimulatedSphereIsAccurateClosedAndManifold) {
  const test::MergedScans& d = sphere_data();
  PoissonOptions o;
  o.grid_spacing = 2 * d.resolution;
  const MergedCloud thin = thin_cloud(d.merged, 2 * d.resolution);
  PoissonResult r = poisson_reconstruct(thin.points, thin.normals, o, 2);
  ASSERT_GT(r.mesh.face_count(), 1000u);
  const MeshReport report = check_and_clean_mesh(r.mesh);
  EXPECT_TRUE(report.closed);
  EXPECT_TRUE(report.manifold());
  EXPECT_EQ(report.components, 1u);
  EXPECT_EQ(euler(r.mesh), 2);
  EXPECT_EQ(report.faces_flipped, 0u);  // already outward
  const double rms = rms_distance(r.mesh, sphere_distance);
  RecordProperty("rms_over_resolution", std::to_string(rms / d.resolution));
  EXPECT_LT(rms, 0.5 * d.resolution);
}

TEST(PoissonReconstruct, IdenticalForAnyThreadCount) {
  const test::MergedScans& d = sphere_data();
  PoissonOptions o;
  o.grid_spacing = 2 * d.resolution;
  const MergedCloud thin = thin_cloud(d.merged, 3 * d.resolution);
  const PoissonResult a = poisson_reconstruct(thin.points, thin.normals, o, 1);
  const PoissonResult b = poisson_reconstruct(thin.points, thin.normals, o, 2);
  ASSERT_EQ(a.mesh.vertex_count(), b.mesh.vertex_count());
  ASSERT_EQ(a.mesh.faces, b.mesh.faces);
  EXPECT_EQ(a.mesh.vertices, b.mesh.vertices);
}

TEST(PoissonReconstruct, DelaunayMesherIsClosedAndNearTheSurface) {
  const test::MergedScans& d = sphere_data();
  PoissonOptions o;
  o.mesher = PoissonMesher::kDelaunay;
  o.radius = 4 * d.resolution;
  o.distance = 0.3 * d.resolution;
  const MergedCloud thin = thin_cloud(d.merged, 3 * d.resolution);
  PoissonResult a = poisson_reconstruct(thin.points, thin.normals, o, 1);
  PoissonResult b = poisson_reconstruct(thin.points, thin.normals, o, 1);
  // CGAL's surface mesher refines in an order that depends on memory addresses, so two runs
  // differ in detail even with the same seed; they meet the same bounds.
  EXPECT_NEAR(static_cast<double>(a.mesh.vertex_count()), static_cast<double>(b.mesh.vertex_count()),
              0.05 * static_cast<double>(a.mesh.vertex_count()));
  for (PoissonResult* r : {&a, &b}) {
    const MeshReport report = check_and_clean_mesh(r->mesh);
    EXPECT_TRUE(report.closed);
    EXPECT_TRUE(report.manifold());
    EXPECT_EQ(euler(r->mesh), 2);
    EXPECT_LT(rms_distance(r->mesh, sphere_distance), 0.5 * d.resolution);
  }
}

TEST(PoissonReconstruct, BadInputsNameTheProblem) {
  const std::vector<Eigen::Vector3f> few(5, Eigen::Vector3f(0, 0, 1));
  PoissonOptions o;
  o.grid_spacing = 0.1;
  EXPECT_THROW(poisson_reconstruct(few, few, o), StageError);
  const test::MergedScans& d = sphere_data();
  o.grid_spacing = 0;
  try {
    poisson_reconstruct(d.merged.points, d.merged.normals, o);
    FAIL() << "expected StageError";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find("grid_spacing"), std::string::npos) << e.what();
  }
  o.grid_spacing = 0.1;
  std::vector<Eigen::Vector3f> short_normals(d.merged.normals.begin(), d.merged.normals.end() - 1);
  EXPECT_THROW(poisson_reconstruct(d.merged.points, short_normals, o), StageError);
}

}  // namespace
}  // namespace s2m::surface
