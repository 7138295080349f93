// The surface computation on simulated sphere and torus scans under their true poses (accuracy
// against the analytic surface, closed and manifold untrimmed, trimmed faces within the
// threshold of the data), and the stage adapter end to end on a simulated project.
#include "stages/surface/surface_stage.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "config/project.h"
#include "config/schema.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/ply.h"
#include "pipeline/core/scan_io.h"
#include "stages/preprocess/preprocess.h"
#include "stages/preprocess/preprocess_stage.h"
#include "tests/stages/surface/sim_scans.h"
#include "tests/test_support.h"

namespace s2m::surface {
namespace {

double sphere_distance(const Eigen::Vector3d& p) { return p.norm() - 1.0; }
double torus_distance(const Eigen::Vector3d& p) {
  const double ring = std::hypot(p.x(), p.y()) - 0.7;
  return std::hypot(ring, p.z()) - 0.3;
}
double rms_distance(const TriangleMesh& mesh, double (*f)(const Eigen::Vector3d&)) {
  double sum = 0;
  for (const auto& v : mesh.vertices) sum += f(v) * f(v);
  return std::sqrt(sum / static_cast<double>(mesh.vertices.size()));
}

test::SimulatedRig noisy_rig() {
  test::SimulatedRig rig;
  rig.noise_sigma = 0.002;
  rig.rows = 90;
  rig.cols = 120;
  return rig;
}

TEST(ReconstructSurface, WatertightSphereIsAccurateClosedManifold) {
  const test::MergedScans d = test::merged_shape_scans("sphere", noisy_rig());
  SurfaceOptions o;
  o.watertight = true;
  const SurfaceResult r = reconstruct_surface(d.merged, o, d.resolution, 2);
  EXPECT_FALSE(r.trimmed);
  EXPECT_TRUE(r.report.closed);
  EXPECT_TRUE(r.report.manifold());
  EXPECT_EQ(r.report.components, 1u);
  EXPECT_TRUE(r.mesh.has_normals());
  EXPECT_LT(rms_distance(r.mesh, sphere_distance), 0.5 * d.resolution);
  // Vertex normals point outward: along the position on the unit sphere.
  for (size_t i = 0; i < r.mesh.vertex_count(); i += 97) {
    ASSERT_GT(r.mesh.normals[i].dot(r.mesh.vertices[i].normalized()), 0.9);
  }
}

TEST(ReconstructSurface, WatertightTorusIsAccurateClosedManifoldGenusOne) {
  const test::MergedScans d = test::merged_shape_scans("torus", noisy_rig());
  SurfaceOptions o;
  o.watertight = true;
  const SurfaceResult r = reconstruct_surface(d.merged, o, d.resolution, 2);
  EXPECT_TRUE(r.report.closed);
  EXPECT_TRUE(r.report.manifold());
  EXPECT_EQ(r.report.components, 1u);
  EXPECT_EQ(static_cast<long>(r.mesh.vertex_count()) - static_cast<long>(r.mesh.face_count()) / 2, 0);
  EXPECT_LT(rms_distance(r.mesh, torus_distance), 0.5 * d.resolution);
}

TEST(ReconstructSurface, TrimmedSphereKeepsOnlySurfaceNearTheData) {
  // No view from below and a high ring: the bottom cap is never seen, Poisson closes it, and
  // the trim band must leave that invented cap out (only its rim, in the band's edge, is built
  // and dropped there), so distance trimming finds nothing left to remove.
  test::SimulatedRig rig = noisy_rig();
  rig.bottom_view = false;
  rig.elevation_deg = 40;
  const test::MergedScans d = test::merged_shape_scans("sphere", rig);
  SurfaceOptions o;  // defaults: trimmed
  const SurfaceResult r = reconstruct_surface(d.merged, o, d.resolution, 2);
  ASSERT_TRUE(r.trimmed);
  ASSERT_TRUE(r.banded);
  EXPECT_GT(r.band_faces_dropped, 0u);
  EXPECT_EQ(r.faces_built, r.raw_faces + r.band_faces_dropped);
  EXPECT_EQ(r.trim.faces_before, r.raw_faces);
  EXPECT_EQ(r.trim.faces_removed_distance, 0u);
  EXPECT_FALSE(r.report.closed);
  EXPECT_TRUE(r.report.manifold());
  const double threshold = r.lengths.trim_distance;
  EXPECT_DOUBLE_EQ(threshold, 3.0 * d.resolution);
  const KdTree tree(d.merged.points);
  for (size_t f = 0; f < r.mesh.face_count(); ++f) {
    ASSERT_LE(face_distance_to_points(r.mesh, f, tree), threshold) << "face " << f;
  }
  float lowest = 0;
  for (const auto& p : d.merged.points) lowest = std::min(lowest, p.z());
  for (const auto& v : r.mesh.vertices) ASSERT_GE(v.z(), lowest - threshold);
  EXPECT_LT(rms_distance(r.mesh, sphere_distance), 0.5 * d.resolution);
}

// Decimation after trimming: far fewer faces, the open rim kept where it was, and the surface as
// close to the true sphere as the undecimated mesh (the bound is a tenth of the resolution).
TEST(ReconstructSurface, DecimatedTrimmedSphereKeepsItsAccuracyAndItsRim) {
  test::SimulatedRig rig = noisy_rig();
  rig.bottom_view = false;
  rig.elevation_deg = 40;
  const test::MergedScans d = test::merged_shape_scans("sphere", rig);
  SurfaceOptions o;
  o.decimate_error = Length::Absolute(0);
  const SurfaceResult dense = reconstruct_surface(d.merged, o, d.resolution, 2);
  o.decimate_error = Length::Auto(0.1);
  const SurfaceResult r = reconstruct_surface(d.merged, o, d.resolution, 2);
  ASSERT_TRUE(r.decimated) << r.decimation.why;
  EXPECT_DOUBLE_EQ(r.lengths.decimate_error, 0.1 * d.resolution);
  EXPECT_EQ(r.decimation.faces_before, dense.report.faces);
  EXPECT_EQ(r.report.faces, r.decimation.faces_after);
  EXPECT_LT(r.report.faces, dense.report.faces / 2);
  EXPECT_TRUE(r.report.manifold());
  EXPECT_EQ(r.report.boundary_edges, dense.report.boundary_edges);  // border vertices are locked
  EXPECT_TRUE(r.mesh.has_normals());
  EXPECT_LT(rms_distance(r.mesh, sphere_distance),
            rms_distance(dense.mesh, sphere_distance) + 0.1 * d.resolution);
  EXPECT_NE(r.brief().find("decimated"), std::string::npos) << r.brief();
}

TEST(SurfaceOptionsCheck, BadValuesNameTheField) {
  const auto message_of = [](const SurfaceOptions& o) {
    try {
      check_options(o);
    } catch (const StageError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  SurfaceOptions o;
  o.thin = Length::Absolute(-1);
  EXPECT_NE(message_of(o).find("thin"), std::string::npos);
  o = SurfaceOptions();
  o.min_component_share = 2;
  EXPECT_NE(message_of(o).find("min_component_share"), std::string::npos);
  o = SurfaceOptions();
  o.angle = 45;
  EXPECT_NE(message_of(o).find("angle"), std::string::npos);
  o = SurfaceOptions();
  o.decimate_error = Length::Absolute(0);
  o.decimate_faces = 1000;  // a face count with decimation off has no bound to keep
  EXPECT_NE(message_of(o).find("decimate_faces: needs decimate_error > 0"), std::string::npos)
      << message_of(o);
  EXPECT_EQ(message_of(SurfaceOptions()), "");

  IssueList issues("p.yaml");
  const YAML::Node node = YAML::Load("method: poison\ntrim_distance: far\n");
  surface_schema().decode(node, "stages.surface", &issues);
  try {
    issues.throw_if_any();
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    ASSERT_EQ(e.issues().size(), 2u);
    EXPECT_NE(e.issues()[0].message.find("stages.surface.method"), std::string::npos)
        << e.issues()[0].message;
    EXPECT_NE(e.issues()[0].message.find("poisson"), std::string::npos) << e.issues()[0].message;
    EXPECT_NE(e.issues()[1].message.find("stages.surface.trim_distance"), std::string::npos);
  }
}

std::vector<const SectionSchema*> schemas() { return {&preprocess::preprocess_schema(), &surface_schema()}; }

TEST(SurfaceStage, RunsOnAWorkspaceAndWritesItsOutputs) {
  const std::string dir = test::scratch_dir("surface_stage_run");
  test::SimulatedRig rig;
  rig.ring_views = 6;
  rig.rows = 80;
  rig.cols = 100;
  test::write_shape_project(dir, "sphere", rig);
  const Project project = load_project(dir + "/project.yaml", schemas());
  const Workspace ws(project.workspace);
  {
    StageContext ctx;
    ctx.project = &project;
    ctx.workspace = &ws;
    ctx.threads = 2;
    preprocess::make_preprocess_stage()->run(ctx);
  }
  // Poses of all scans but the last (it is then left out).
  ConfFile conf = read_conf(dir + "/ground_truth.conf");
  const std::string left_out = project.scans.back().name;
  conf.entries.pop_back();
  std::filesystem::create_directories(ws.stage_dir("global_relaxation"));
  write_conf(ws.file("global_relaxation", "poses.conf"), conf);

  const auto stage = make_surface_stage();
  EXPECT_EQ(stage->name(), "surface");
  EXPECT_EQ(&stage->schema(), &surface_schema());
  const auto inputs = stage->inputs(project, ws);
  EXPECT_EQ(inputs.back(), ws.file("global_relaxation", "poses.conf"));
  const auto outputs = stage->outputs(project, ws);
  ASSERT_EQ(outputs.size(), 3u);
  EXPECT_EQ(outputs[0], surface_mesh_path(ws));
  EXPECT_EQ(outputs[1], surface_cloud_path(ws));

  std::string digests[2][2];
  for (int run = 0; run < 2; ++run) {
    StageContext ctx;
    ctx.project = &project;
    ctx.workspace = &ws;
    ctx.threads = run + 1;
    CancelToken token;
    ctx.cancel = &token;
    stage->run(ctx);
    digests[run][0] = sha256_file(outputs[0]);
    digests[run][1] = sha256_file(outputs[1]);
    ASSERT_EQ(ctx.summary.size(), 2u);
    EXPECT_NE(ctx.summary[1].find(left_out), std::string::npos) << ctx.summary[1];
    EXPECT_GT(ctx.metrics["faces"].as<size_t>(), 1000u);
  }
  EXPECT_EQ(digests[0][0], digests[1][0]);  // identical for 1 and 2 threads
  EXPECT_EQ(digests[0][1], digests[1][1]);

  // Read back with our own PLY reader (format and properties as written).
  const PlyData mesh = read_ply(outputs[0]);
  EXPECT_EQ(mesh.format, PlyFormat::kBinaryLittleEndian);
  ASSERT_NE(mesh.find("vertex"), nullptr);
  ASSERT_NE(mesh.find("face"), nullptr);
  EXPECT_NE(mesh.find("vertex")->find("nx"), nullptr);
  const YAML::Node summary = YAML::LoadFile(outputs[2]);
  EXPECT_EQ(summary["method"].as<std::string>(), "poisson");
  EXPECT_EQ(summary["mesh"]["faces"].as<size_t>(), mesh.find("face")->count);
  EXPECT_EQ(summary["mesh"]["vertices"].as<size_t>(), mesh.find("vertex")->count);
  ASSERT_EQ(summary["points"]["scans_without_pose"].size(), 1u);
  EXPECT_EQ(summary["points"]["scans_without_pose"][0].as<std::string>(), left_out);
  EXPECT_EQ(summary["options"]["method"].as<std::string>(), "auto");  // the option; "method" is what it chose
  EXPECT_GT(summary["resolved"]["grid_spacing"].as<double>(), 0.0);

  const PlyData merged = read_ply(outputs[1]);
  const PlyElement* vertex = merged.find("vertex");
  ASSERT_NE(vertex, nullptr);
  EXPECT_EQ(vertex->count, summary["points"]["merged"].as<size_t>());
  const PlyProperty* scan = vertex->find("scan");
  ASSERT_NE(scan, nullptr);
  EXPECT_EQ(scan->type, PlyType::kUInt16);
  std::map<int, size_t> per_scan;
  for (double s : scan->values) ++per_scan[static_cast<int>(s)];
  EXPECT_EQ(per_scan.size(), project.scans.size() - 1);
  EXPECT_EQ(per_scan.count(static_cast<int>(project.scans.size()) - 1), 0u);
  for (const char* name : {"x", "y", "z", "nx", "ny", "nz"}) {
    ASSERT_NE(vertex->find(name), nullptr) << name;
    EXPECT_EQ(vertex->find(name)->type, PlyType::kFloat32);
  }
}

// The other source and method through the stage: full-resolution scans (normals recomputed) and
// the interpolating advancing front, whose vertices are scan points on the unit sphere (kept
// undecimated here, so they stay the scan points).
TEST(SurfaceStage, FullResolutionAdvancingFrontInterpolatesTheScans) {
  const std::string dir = test::scratch_dir("surface_stage_afront");
  test::SimulatedRig rig;
  rig.ring_views = 6;
  rig.rows = 60;
  rig.cols = 80;
  test::write_shape_project(dir, "sphere", rig);
  {
    std::ofstream f(dir + "/project.yaml", std::ios::app);
    f << "stages:\n  surface:\n    source: full_resolution\n    method: advancing_front\n    decimate_error: "
         "0\n";
  }
  const Project project = load_project(dir + "/project.yaml", schemas());
  const Workspace ws(project.workspace);
  StageContext ctx;
  ctx.project = &project;
  ctx.workspace = &ws;
  ctx.threads = 2;
  test::preprocess_under_truth(ctx, dir);

  const auto stage = make_surface_stage();
  const auto inputs = stage->inputs(project, ws);
  for (const auto& scan : project.scans)  // the raw scans are inputs now
    EXPECT_NE(std::find(inputs.begin(), inputs.end(), scan.path), inputs.end()) << scan.path;
  stage->run(ctx);

  const YAML::Node summary = YAML::LoadFile(ws.file("surface", "surface.yaml"));
  EXPECT_EQ(summary["method"].as<std::string>(), "advancing_front");
  size_t preprocessed = 0, raw = 0;
  for (const auto& c : preprocess::read_preprocessed_clouds(project, ws)) preprocessed += c.size();
  for (const auto& scan : project.scans) raw += read_point_cloud(scan.path).size();
  EXPECT_EQ(summary["points"]["merged"].as<size_t>(), raw);
  EXPECT_GT(raw, preprocessed);

  const TriangleMesh mesh = read_mesh(surface_mesh_path(ws));
  ASSERT_GT(mesh.face_count(), 1000u);
  ASSERT_TRUE(mesh.has_normals());
  const double resolution = preprocess::read_preprocess_resolution(ws);
  EXPECT_LT(rms_distance(mesh, sphere_distance), 0.01 * resolution);  // vertices are scan points
  size_t outward = 0;
  for (size_t v = 0; v < mesh.vertex_count(); ++v) outward += mesh.normals[v].dot(mesh.vertices[v]) > 0;
  EXPECT_GT(outward, mesh.vertex_count() * 99 / 100);
}

TEST(SurfaceStage, InvalidSectionIsAConfigErrorNamingTheField) {
  const std::string dir = test::scratch_dir("surface_stage_bad");
  test::SimulatedRig rig;
  rig.ring_views = 2;
  rig.top_view = rig.bottom_view = false;
  rig.rows = 20;
  rig.cols = 20;
  test::write_shape_project(dir, "sphere", rig);
  {
    std::ofstream f(dir + "/project.yaml", std::ios::app);
    f << "stages:\n  surface:\n    mesher: marching_cubes\n";
  }
  try {
    load_project(dir + "/project.yaml", schemas());
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    ASSERT_EQ(e.issues().size(), 1u);
    EXPECT_NE(e.issues()[0].message.find("stages.surface.mesher"), std::string::npos)
        << e.issues()[0].message;
    EXPECT_GT(e.issues()[0].line, 0);
  }
}

TEST(SurfaceStage, MissingPosesAreAnError) {
  const std::string dir = test::scratch_dir("surface_stage_no_poses");
  test::SimulatedRig rig;
  rig.ring_views = 2;
  rig.top_view = rig.bottom_view = false;
  rig.rows = 30;
  rig.cols = 30;
  test::write_shape_project(dir, "sphere", rig);
  const Project project = load_project(dir + "/project.yaml", schemas());
  const Workspace ws(project.workspace);
  StageContext ctx;
  ctx.project = &project;
  ctx.workspace = &ws;
  preprocess::make_preprocess_stage()->run(ctx);
  EXPECT_THROW(make_surface_stage()->run(ctx), IoError);  // no poses.conf yet
  std::filesystem::create_directories(ws.stage_dir("global_relaxation"));
  write_conf(ws.file("global_relaxation", "poses.conf"), ConfFile());
  EXPECT_THROW(make_surface_stage()->run(ctx), StageError);  // no scan has a pose
}

}  // namespace
}  // namespace s2m::surface
