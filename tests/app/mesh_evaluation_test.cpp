// Tests for the mesh part of pipeline/app/evaluate: the metric calibrated on the real bunny
// (Stanford's own bun_zipper.ply against its ground-truth-aligned scans, the calibration figures),
// a mesh against itself as reference, and the tolerance rule.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "pipeline/app/evaluate.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/mesh_io.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

namespace fs = std::filesystem;

// The ten bunny scans under bun.conf, as a project built in code.
Project bunny_project(const std::string& bunny, const std::string& workspace) {
  Project p;
  p.file = workspace + "/project.yaml";
  p.directory = workspace;
  p.name = "bunny";
  p.workspace = workspace;
  p.units = "m";
  for (const char* name :
       {"bun000", "bun045", "bun090", "bun180", "bun270", "bun315", "chin", "ear_back", "top2", "top3"}) {
    p.scans.push_back(ScanEntry{name, bunny + "/" + name + ".ply", std::nullopt});
  }
  p.ground_truth_file = bunny + "/bun.conf";
  return p;
}

// Global poses as a pipeline run would leave them: the true poses seen from another world frame
// (`motion` maps the ground truth's frame into it), written to global_relaxation/poses.conf.
void write_global_poses(const Project& project, const Workspace& ws, const Eigen::Isometry3d& motion) {
  std::vector<std::string> paths, names;
  for (const auto& s : project.scans) paths.push_back(s.path), names.push_back(s.name);
  const auto truth = match_conf_poses(read_conf(project.ground_truth_file), paths, names);
  ConfFile conf;
  for (size_t i = 0; i < paths.size(); ++i) conf.entries.push_back({fs::path(paths[i]).filename().string(), motion * *truth[i]});
  fs::create_directories(ws.stage_dir("global_relaxation"));
  write_conf(ws.file("global_relaxation", "poses.conf"), conf);
}

// A rigid motion far from the identity, so a frame mix-up cannot go unnoticed.
Eigen::Isometry3d some_motion() {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  m.translation() = Eigen::Vector3d(0.3, -0.2, 0.1);
  return m;
}

TriangleMesh moved(TriangleMesh mesh, const Eigen::Isometry3d& motion) {
  for (auto& v : mesh.vertices) v = motion * v;
  return mesh;
}

TEST(MeshEvaluation, ReproducesStanfordZipperFiguresOnTheRealBunny) {
  const std::string bunny = test::bunny_dir();
  if (bunny.empty()) GTEST_SKIP() << "shared bunny data not found";
  const std::string dir = test::scratch_dir("mesh_evaluation_bunny");
  const Project project = bunny_project(bunny, dir);
  const Workspace ws(dir);
  const std::string zipper = bunny + "/reconstruction/bun_zipper.ply";
  // The mesh and the global poses in another frame than bun.conf's: evaluate maps them back.
  write_global_poses(project, ws, some_motion());
  const TriangleMesh mesh = moved(read_mesh(zipper), some_motion());
  EXPECT_EQ(mesh.vertex_count(), 35947u);
  EXPECT_EQ(mesh.face_count(), 69451u);

  MeshEvaluationOptions options;
  options.threads = 2;
  const MeshEvaluation ev = evaluate_mesh(project, ws, mesh, zipper, options);
  EXPECT_DOUBLE_EQ(ev.tolerance, 0.001);  // 1 mm, units m
  EXPECT_EQ(ev.tolerance_rule, "1 mm (units: m)");
  const MeshMetrics& m = ev.scans.metrics;
  EXPECT_EQ(m.accuracy.count, options.samples);
  EXPECT_EQ(m.completeness.count, ev.scans.reference_points);
  // Recorded in the gtest XML output (--gtest_output=xml) for docs/benchmarks.md.
  RecordProperty("accuracy_mean_mm", std::to_string(m.accuracy.mean * 1e3));
  RecordProperty("accuracy_median_mm", std::to_string(m.accuracy.median * 1e3));
  RecordProperty("accuracy_p95_mm", std::to_string(m.accuracy.p95 * 1e3));
  RecordProperty("completeness_mean_mm", std::to_string(m.completeness.mean * 1e3));
  RecordProperty("completeness_median_mm", std::to_string(m.completeness.median * 1e3));
  RecordProperty("completeness_p95_mm", std::to_string(m.completeness.p95 * 1e3));
  RecordProperty("completeness_within_1mm_percent", std::to_string(m.completeness_within * 100));
  RecordProperty("reference_points", std::to_string(ev.scans.reference_points));
  // Acceptance figures: mean 0.215 mm, median 0.208 mm, 99.92 % of scan points within 1 mm.
  EXPECT_NEAR(m.accuracy.mean * 1e3, 0.215, 0.01);
  EXPECT_NEAR(m.accuracy.median * 1e3, 0.208, 0.01);
  EXPECT_NEAR(m.completeness_within * 100, 99.92, 0.02);
  EXPECT_FALSE(ev.reference_mesh.has_value());

  // Same answer for one thread (the metric is deterministic).
  options.threads = 1;
  options.samples = 20000;
  const MeshEvaluation one = evaluate_mesh(project, ws, mesh, zipper, options);
  options.threads = 2;
  const MeshEvaluation two = evaluate_mesh(project, ws, mesh, zipper, options);
  EXPECT_EQ(one.scans.metrics.accuracy.mean, two.scans.metrics.accuracy.mean);
  EXPECT_EQ(one.scans.metrics.completeness.p95, two.scans.metrics.completeness.p95);

  // The global poses are the truth seen from another frame, so the scans as registered are the
  // scans under the truth: the same figures, up to float rounding.
  const MeshMetrics& own = one.registered_scans.metrics;
  EXPECT_EQ(one.registered_scans.reference_points, one.scans.reference_points);
  EXPECT_NEAR(own.accuracy.mean, one.scans.metrics.accuracy.mean, 1e-8);
  EXPECT_NEAR(own.completeness.mean, one.scans.metrics.completeness.mean, 1e-8);
  // One scan registered 2 mm off: its points leave the mesh (completeness as registered worsens)
  // while the comparison under the truth does not move.
  ConfFile conf = read_conf(ws.file("global_relaxation", "poses.conf"));
  conf.entries[2].pose.pretranslate(Eigen::Vector3d(0.002, 0, 0));
  write_conf(ws.file("global_relaxation", "poses.conf"), conf);
  const MeshEvaluation shifted = evaluate_mesh(project, ws, mesh, zipper, options);
  EXPECT_EQ(shifted.scans.metrics.completeness.mean, two.scans.metrics.completeness.mean);
  EXPECT_GT(shifted.registered_scans.metrics.completeness.mean, own.completeness.mean + 5e-5);
}

// A mesh compared with itself as the reference mesh: every distance is float rounding only.
TEST(MeshEvaluation, MeshAgainstItselfAsReferenceIsZero) {
  const std::string bunny = test::bunny_dir();
  if (bunny.empty()) GTEST_SKIP() << "shared bunny data not found";
  const std::string dir = test::scratch_dir("mesh_evaluation_self");
  Project project = bunny_project(bunny, dir);
  project.reference_mesh_file = bunny + "/reconstruction/bun_zipper_res3.ply";
  write_global_poses(project, Workspace(dir), some_motion());
  const TriangleMesh mesh = moved(read_mesh(project.reference_mesh_file), some_motion());
  MeshEvaluationOptions options;
  options.samples = 5000;
  options.tolerance = 1e-6;
  const MeshEvaluation ev =
      evaluate_mesh(project, Workspace(dir), mesh, project.reference_mesh_file, options);
  ASSERT_TRUE(ev.reference_mesh.has_value());
  const MeshMetrics& r = ev.reference_mesh->metrics;
  EXPECT_EQ(r.accuracy.count, 5000u);
  EXPECT_EQ(r.completeness.count, 5000u);
  EXPECT_LT(r.accuracy.max, 1e-7);  // float storage of samples ~0.1 m from the origin
  EXPECT_LT(r.completeness.max, 1e-7);
  EXPECT_EQ(r.accuracy_within, 1.0);
  EXPECT_EQ(r.completeness_within, 1.0);
  EXPECT_EQ(ev.tolerance_rule, "given");

  const std::string yaml = mesh_evaluation_to_yaml(ev);
  const YAML::Node n = YAML::Load(yaml);
  EXPECT_EQ(n["faces"].as<size_t>(), mesh.face_count());
  EXPECT_EQ(n["reference_mesh"]["completeness"]["within_tolerance"].as<double>(), 1.0);
  EXPECT_EQ(n["scans"]["accuracy"]["count"].as<size_t>(), 5000u);
}

TEST(MeshEvaluation, ToleranceRule) {
  const std::string dir = test::scratch_dir("mesh_evaluation_tolerance");
  Project project;
  project.units = "mm";
  const Workspace ws(dir);
  std::string rule;
  EXPECT_DOUBLE_EQ(default_mesh_tolerance(project, ws, &rule), 1.0);
  project.units = "cm";
  EXPECT_DOUBLE_EQ(default_mesh_tolerance(project, ws, &rule), 0.1);
  project.units = "m";
  EXPECT_DOUBLE_EQ(default_mesh_tolerance(project, ws, &rule), 0.001);
  project.units = "ft";  // a length unit, if not a metric one: 1 mm in feet
  EXPECT_DOUBLE_EQ(default_mesh_tolerance(project, ws, &rule), 0.001 / 0.3048);
  // Not a known length unit, and no preprocess resolution in the workspace: the user must say.
  project.units = "pixels";
  EXPECT_THROW(default_mesh_tolerance(project, ws, &rule), StageError);
  fs::create_directories(dir + "/preprocess");
  std::ofstream(dir + "/preprocess/summary.yaml") << "resolution: 0.25\n";
  EXPECT_DOUBLE_EQ(default_mesh_tolerance(project, ws, &rule), 0.5);
  EXPECT_NE(rule.find("2 x resolution"), std::string::npos) << rule;
  // Metric units with scans noisier than 1 mm (LiDAR: 8.5 mm): twice the noise.
  project.units = "m";
  std::ofstream(dir + "/preprocess/summary.yaml") << "resolution: 0.053\nnoise: 0.0085\n";
  EXPECT_DOUBLE_EQ(default_mesh_tolerance(project, ws, &rule), 0.017);
  EXPECT_EQ(rule, "2 x the scans' noise (coarser than 1 mm)");
  std::ofstream(dir + "/preprocess/summary.yaml") << "resolution: 0.0005\nnoise: 0.00007\n";  // bunny-like
  EXPECT_DOUBLE_EQ(default_mesh_tolerance(project, ws, &rule), 0.001);
  EXPECT_EQ(rule, "1 mm (units: m)");
}

TEST(MeshEvaluation, NoGroundTruthIsAStageError) {
  Project project;
  EXPECT_THROW(ground_truth_points(project), StageError);
}

}  // namespace
}  // namespace s2m
