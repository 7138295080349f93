// Tests of write_simulated_project: the scans, ground truth and project file read back as written.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>

#include "pipeline/core/conf.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/scan_io.h"
#include "tests/test_support.h"
#include "tools/simulator/simulator.h"

namespace s2m {
namespace {

std::vector<SimulatedScan> small_scans(TriangleMesh* mesh) {
  ShapeParams params;
  params.max_relative_sag = 1e-3;
  *mesh = make_shape(Shape::kBlob, params);
  ScannerRig rig;
  rig.ring_views = 3;
  rig.rows = 30;
  rig.cols = 40;
  rig.noise_sigma = 0.001;
  return simulate_scans(*mesh, rig);
}

TEST(SimProjectTest, WritesScansGroundTruthAndProjectFile) {
  const std::string dir = test::scratch_dir("sim_project");
  TriangleMesh mesh;
  const auto scans = small_scans(&mesh);
  write_simulated_project(dir, "blob_test", scans, &mesh);

  for (const auto& s : scans) {
    const PointCloud back = read_point_cloud(dir + "/scans/" + s.name + ".ply");
    ASSERT_EQ(back.points, s.cloud.points) << s.name;
    ASSERT_TRUE(back.grid.has_value());
    EXPECT_EQ(back.grid->rows, 30);
    EXPECT_EQ(back.grid->cols, 40);
    EXPECT_EQ(back.grid->index, s.cloud.grid->index);
  }
  const ConfFile conf = read_conf(dir + "/ground_truth.conf");
  ASSERT_EQ(conf.entries.size(), scans.size());
  for (size_t i = 0; i < scans.size(); ++i) {
    EXPECT_EQ(conf.entries[i].file, scans[i].name + ".ply");
    EXPECT_TRUE(conf.entries[i].pose.isApprox(scans[i].pose, 1e-12)) << scans[i].name;
  }
  const TriangleMesh reference = read_mesh(dir + "/reference.ply");
  ASSERT_EQ(reference.faces.size(), mesh.faces.size());
  for (size_t i = 0; i < mesh.vertices.size(); i += 101) {
    // OpenMesh reads through single precision; the file itself holds doubles.
    ASSERT_LT((reference.vertices[i] - mesh.vertices[i]).norm(), 1e-6);
  }

  const YAML::Node project = YAML::LoadFile(dir + "/project.yaml");
  EXPECT_EQ(project["name"].as<std::string>(), "blob_test");
  EXPECT_EQ(project["workspace"].as<std::string>(), "work");
  EXPECT_EQ(project["scans"]["directory"].as<std::string>(), "scans");
  EXPECT_EQ(project["scans"]["glob"].as<std::string>(), "*.ply");
  EXPECT_EQ(project["ground_truth"].as<std::string>(), "ground_truth.conf");
  EXPECT_EQ(project["reference_mesh"].as<std::string>(), "reference.ply");
  EXPECT_FALSE(project["stages"]);
}

TEST(SimProjectTest, WithoutReferenceMeshNoReferenceKey) {
  const std::string dir = test::scratch_dir("sim_project_noref");
  TriangleMesh mesh;
  write_simulated_project(dir, "p", small_scans(&mesh));
  EXPECT_FALSE(std::filesystem::exists(dir + "/reference.ply"));
  EXPECT_FALSE(YAML::LoadFile(dir + "/project.yaml")["reference_mesh"]);
}

TEST(SimProjectTest, BadNamesAreRejectedBeforeWriting) {
  const std::string dir = test::scratch_dir("sim_project_bad");
  TriangleMesh mesh;
  auto scans = small_scans(&mesh);
  EXPECT_THROW(write_simulated_project(dir, "my project: x", scans), std::invalid_argument);
  scans[1].name = scans[0].name;
  EXPECT_THROW(write_simulated_project(dir, "ok", scans), std::invalid_argument);
  EXPECT_THROW(write_simulated_project(dir, "ok", {}), std::invalid_argument);
  EXPECT_TRUE(std::filesystem::is_empty(dir));
}

}  // namespace
}  // namespace s2m
