// The surface computation on open analytic scenes (the inside of a small room, a street between
// two facades): the mesh lies near the true surface and covers it, the trim band builds no face
// that distance trimming would remove and gives exactly the unbanded mesh trimmed, and the result
// is identical for 1 and 2 threads. Also marching tetrahedra restricted to a band on a sphere.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <set>

#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh_check.h"
#include "pipeline/core/mesh_metrics.h"
#include "stages/surface/poisson.h"
#include "stages/surface/surface_stage.h"
#include "stages/surface/trim.h"
#include "tests/stages/surface/open_scenes.h"

namespace s2m::surface {
namespace {

constexpr double kSpacing = 0.025;  // metres, the scenes' sample grid
constexpr double kNoise = 0.001;    // metres, along the normal

struct Scene {
  test::OpenScene truth;
  MergedCloud cloud;
  double resolution = 0;
};

const Scene& room() {
  static const Scene s = [] {
    Scene r;
    r.truth = test::box_room(Eigen::Vector3d(2.0, 1.5, 1.0));
    r.cloud = test::sample_scene(r.truth, kSpacing, kNoise, 7);
    r.resolution = median_spacing(r.cloud.points, 0, 2);
    return r;
  }();
  return s;
}

const Scene& street() {
  static const Scene s = [] {
    Scene r;
    r.truth = test::corridor(3.0, 1.2, 1.0, false);
    r.cloud = test::sample_scene(r.truth, kSpacing, kNoise, 11);
    r.resolution = median_spacing(r.cloud.points, 0, 2);
    return r;
  }();
  return s;
}

TEST(OpenScene, RoomMeshIsNearTheTrueSurfaceAndCoversIt) {
  const Scene& s = room();
  const SurfaceResult r = reconstruct_surface(s.cloud, SurfaceOptions(), s.resolution, 2);
  ASSERT_TRUE(r.banded);
  ASSERT_GT(r.mesh.face_count(), 1000u);
  EXPECT_TRUE(r.report.manifold());
  // Accuracy: area samples of the mesh against the analytic rectangles. Poisson rounds the room's
  // edges and corners by about a grid cube; elsewhere it follows the walls within the noise.
  // Measured: mean 0.15, median 0.08 resolution.
  const std::vector<Eigen::Vector3d> samples = sample_mesh_surface(r.mesh, 50000, 1);
  std::vector<double> to_truth;
  for (const auto& p : samples) to_truth.push_back(test::distance_to_scene(s.truth, p));
  const DistanceStats accuracy = distance_stats(to_truth);
  RecordProperty("accuracy_mean_over_resolution", std::to_string(accuracy.mean / s.resolution));
  EXPECT_LT(accuracy.mean, 0.25 * s.resolution);
  EXPECT_LT(accuracy.median, 0.15 * s.resolution);
  // No surface is left farther from the data than trimming allows (plus half a face, trim.h).
  EXPECT_LT(accuracy.max, r.lengths.trim_distance + r.lengths.grid_spacing);
  // Completeness: the true surface, door and window frames included, lies on the mesh.
  const std::vector<Eigen::Vector3f> reference = test::scene_reference(s.truth, 2 * kSpacing);
  const std::vector<double> to_mesh = distances_to_mesh(r.mesh, reference, 2);
  // Measured: 81 % within 0.25 resolution, 99.1 % within 1, all within 2 (the misses are the
  // rounded edges and corners).
  EXPECT_GT(share_at_most(to_mesh, 0.25 * s.resolution), 0.7);
  EXPECT_GT(share_at_most(to_mesh, 1.0 * s.resolution), 0.97);
  EXPECT_GT(share_at_most(to_mesh, 2.0 * s.resolution), 0.995);
}

TEST(OpenScene, BandBuildsNoFaceThatTrimmingWouldRemove) {
  const Scene& s = street();
  const SurfaceOptions defaults;
  const double trim = defaults.trim_distance.resolve(s.resolution);
  const MergedCloud thin = thin_cloud(s.cloud, defaults.thin.resolve(s.resolution));
  PoissonOptions po;
  po.grid_spacing = defaults.grid_spacing.resolve(s.resolution);
  po.band_distance = trim;
  po.band_points = &s.cloud.points;
  PoissonResult banded = poisson_reconstruct(thin.points, thin.normals, po, 2);
  ASSERT_GT(banded.mesh.face_count(), 1000u);
  // Every face the band lets through passes the distance rule, so trimming removes none.
  const KdTree tree(s.cloud.points);
  for (size_t f = 0; f < banded.mesh.face_count(); ++f) {
    ASSERT_LE(face_distance_to_points(banded.mesh, f, tree), trim) << "face " << f;
  }
  EXPECT_EQ(banded.faces_built, banded.mesh.face_count() + banded.band_faces_dropped);
  EXPECT_GT(banded.cells_outside_band, 0u);
  // Without the band Poisson's closure over the open street (roof and ends) is meshed too: most
  // of the faces would be built only to be trimmed. Trimmed by distance, that mesh is exactly the
  // banded one, vertex order included.
  po.band_distance = 0;
  PoissonResult full = poisson_reconstruct(thin.points, thin.normals, po, 2);
  EXPECT_GT(full.faces_built, 3 * banded.faces_built / 2);
  EXPECT_LT(banded.band_faces_dropped, banded.faces_built / 5);
  EXPECT_LT(banded.function_evaluations, full.function_evaluations);
  remove_far_faces(full.mesh, tree, trim, 2);
  EXPECT_EQ(full.mesh.faces, banded.mesh.faces);
  EXPECT_EQ(full.mesh.vertices, banded.mesh.vertices);

  // Through the stage's computation: trimming finds nothing left to remove by distance, and the
  // faces built are the faces kept plus the band's thin edge.
  SurfaceOptions undecimated = defaults;  // the face counts are the band's, before any decimation
  undecimated.decimate_error = Length::Absolute(0);
  const SurfaceResult r = reconstruct_surface(s.cloud, undecimated, s.resolution, 2);
  ASSERT_TRUE(r.banded);
  EXPECT_EQ(r.faces_built, banded.faces_built);
  EXPECT_EQ(r.raw_faces, banded.mesh.face_count());
  EXPECT_EQ(r.trim.faces_removed_distance, 0u);
  EXPECT_LT(r.faces_built, r.report.faces + r.report.faces / 4);
}

TEST(OpenScene, WatertightIsNotBanded) {
  const Scene& s = street();
  SurfaceOptions o;
  o.watertight = true;
  const SurfaceResult r = reconstruct_surface(s.cloud, o, s.resolution, 2);
  EXPECT_FALSE(r.banded);
  EXPECT_FALSE(r.trimmed);
  EXPECT_EQ(r.band_faces_dropped, 0u);
  EXPECT_TRUE(r.report.closed);  // the whole closed Poisson surface, roof over the street included
  EXPECT_TRUE(r.report.manifold());
}

TEST(OpenScene, IdenticalForOneAndTwoThreads) {
  const Scene& s = room();
  const SurfaceResult a = reconstruct_surface(s.cloud, SurfaceOptions(), s.resolution, 1);
  const SurfaceResult b = reconstruct_surface(s.cloud, SurfaceOptions(), s.resolution, 2);
  ASSERT_EQ(a.mesh.vertex_count(), b.mesh.vertex_count());
  EXPECT_EQ(a.faces_built, b.faces_built);
  EXPECT_EQ(a.mesh.faces, b.mesh.faces);
  EXPECT_EQ(a.mesh.vertices, b.mesh.vertices);
  EXPECT_EQ(a.mesh.normals, b.mesh.normals);
}

// Marching tetrahedra on the unit sphere restricted to the cubes whose centre has z > 0.4: the
// cap is meshed open at the band's edge, with the faces of the unbanded mesh and no duplicate
// vertex between neighbouring cubes.
TEST(MarchingTetrahedraBand, MeshesOnlyTheAcceptedCubesWithSharedVertices) {
  const BatchEvaluator sphere = [](const std::vector<Eigen::Vector3d>& at, std::vector<double>* out) {
    for (size_t i = 0; i < at.size(); ++i) (*out)[i] = at[i].norm() - 1.0;
  };
  const BatchCellFilter upper = [](const std::vector<Eigen::Vector3d>& centres, std::vector<uint8_t>* keep) {
    for (size_t i = 0; i < centres.size(); ++i) (*keep)[i] = centres[i].z() > 0.4 ? 1 : 0;
  };
  LevelSetGrid grid;
  grid.spacing = 0.05;
  grid.origin = Eigen::Vector3d::Constant(-1.5 - 0.37 * grid.spacing);
  const std::vector<Eigen::Vector3f> seeds = {Eigen::Vector3f(0, 0, 1), Eigen::Vector3f(1, 0, 0)};
  const LevelSetResult full = mesh_level_set(sphere, seeds, grid);
  const LevelSetResult cap = mesh_level_set(sphere, seeds, grid, nullptr, upper);
  ASSERT_GT(cap.mesh.face_count(), 100u);
  EXPECT_LT(cap.evaluations, full.evaluations);
  EXPECT_GT(cap.cells_outside_band, 0u);  // the seed at (1, 0, 0) among them
  const MeshReport report = inspect_mesh(cap.mesh);
  EXPECT_TRUE(report.manifold());
  EXPECT_FALSE(report.closed);
  EXPECT_EQ(report.components, 1u);
  // A cube's corners lie within half a diagonal of its centre.
  const double reach = 0.5 * std::sqrt(3.0) * grid.spacing;
  std::set<std::array<double, 3>> positions;
  for (const auto& v : cap.mesh.vertices) {
    EXPECT_GT(v.z(), 0.4 - reach);
    positions.insert({v.x(), v.y(), v.z()});
  }
  EXPECT_EQ(positions.size(), cap.mesh.vertex_count());  // no vertex made twice
  // Every face of the cap is a face of the unbanded sphere.
  std::set<std::array<double, 9>> full_faces;
  for (const auto& f : full.mesh.faces) {
    std::array<double, 9> key{};
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) key[3 * k + a] = full.mesh.vertices[f[k]][a];
    full_faces.insert(key);
  }
  for (const auto& f : cap.mesh.faces) {
    std::array<double, 9> key{};
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) key[3 * k + a] = cap.mesh.vertices[f[k]][a];
    ASSERT_TRUE(full_faces.count(key)) << "a cap face that the full sphere does not have";
  }
  // The cap's area: the spherical cap above z = 0.4 (2 pi (1 - 0.4)) within a ring of one cube.
  double area = 0;
  for (const auto& f : cap.mesh.faces) {
    area += 0.5 * (cap.mesh.vertices[f[1]] - cap.mesh.vertices[f[0]])
                      .cross(cap.mesh.vertices[f[2]] - cap.mesh.vertices[f[0]])
                      .norm();
  }
  EXPECT_NEAR(area, 2 * M_PI * 0.6, 2 * M_PI * std::sqrt(1 - 0.16) * 2 * reach);
}

}  // namespace
}  // namespace s2m::surface
