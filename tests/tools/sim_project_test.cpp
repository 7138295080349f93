// Tests of write_simulated_project: the scans, ground truth and project file read back as written,
// and LiDAR / depth camera sequences with odometry load as projects (config/project), byte for
// byte the same for a seed and any thread count.
#include <gtest/gtest.h>
#include <omp.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "config/project.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/scan_io.h"
#include "tests/test_support.h"
#include "tools/simulator/depth_camera.h"
#include "tools/simulator/lidar.h"
#include "tools/simulator/scenes.h"
#include "tools/simulator/simulator.h"
#include "tools/simulator/trajectory.h"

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

// A small LiDAR sequence down the corridor: 16 beams x 360 steps, 6 frames 1.5 m apart.
struct Sequence {
  TriangleMesh mesh;
  std::vector<SimulatedScan> scans;
  std::vector<Eigen::Isometry3d> odometry;
};

Sequence lidar_sequence() {
  Sequence s;
  s.mesh = make_corridor(CorridorParams());
  LidarModel lidar;
  lidar.beams = 16;
  lidar.azimuth_steps = 360;
  lidar.dropout = 0.05;
  const auto poses = corridor_trajectory(CorridorParams(), 6);
  s.scans = simulate_lidar(s.mesh, lidar, poses);
  s.odometry = odometry_poses(poses, OdometryNoise());
  return s;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Every file under `dir`, relative path -> bytes.
std::map<std::string, std::string> tree(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    if (e.is_regular_file())
      out[std::filesystem::relative(e.path(), dir).string()] = slurp(e.path().string());
  }
  return out;
}

TEST(SimProjectTest, LidarSequenceLoadsWithGroundTruthAndOdometryMatchedToScans) {
  const std::string dir = test::scratch_dir("sim_project_lidar");
  const Sequence seq = lidar_sequence();
  write_simulated_project(dir, "corridor", seq.scans, &seq.mesh, &seq.odometry);

  const Project project = load_project(dir + "/project.yaml", {});
  ASSERT_EQ(project.scans.size(), seq.scans.size());
  EXPECT_EQ(project.initial_poses_file, dir + "/odometry.conf");
  EXPECT_EQ(project.ground_truth_file, dir + "/ground_truth.conf");
  EXPECT_EQ(project.reference_mesh_file, dir + "/reference.ply");
  std::vector<std::string> paths, names;
  for (size_t i = 0; i < project.scans.size(); ++i) {
    const ScanEntry& scan = project.scans[i];
    EXPECT_EQ(scan.name, seq.scans[i].name);  // frame_000 ..: the directory's sort is the sequence
    ASSERT_TRUE(scan.initial_pose.has_value()) << scan.name;
    EXPECT_TRUE(scan.initial_pose->isApprox(seq.odometry[i], 1e-12)) << scan.name;
    paths.push_back(scan.path);
    names.push_back(scan.name);
    // The scan reads back with its zeros (no-returns) and its sensor at the origin.
    const PointCloud back = read_point_cloud(scan.path);
    EXPECT_EQ(back.points, seq.scans[i].cloud.points) << scan.name;
    EXPECT_EQ(back.size(), 16u * 360u);
    ASSERT_TRUE(back.sensor.origin.has_value());
    EXPECT_EQ(*back.sensor.origin, Eigen::Vector3d::Zero());
    EXPECT_FALSE(back.grid.has_value());
  }
  const auto truth = match_conf_poses(read_conf(project.ground_truth_file), paths, names);
  for (size_t i = 0; i < truth.size(); ++i) {
    ASSERT_TRUE(truth[i].has_value());
    EXPECT_TRUE(truth[i]->isApprox(seq.scans[i].pose, 1e-12));
    EXPECT_FALSE(truth[i]->isApprox(seq.odometry[i], 1e-6) && i > 0);  // odometry is not the truth
  }
  // The ground truth maps the scans onto the corridor: a no-return-free point of frame 3 lies
  // inside the corridor's box (within the wall recesses and noise).
  for (const auto& p : seq.scans[3].cloud.points) {
    if (p.isZero()) continue;
    const Eigen::Vector3d w = seq.scans[3].pose * p.cast<double>();
    ASSERT_GT(w.x(), -0.1);
    ASSERT_LT(w.x(), 48.1);
    ASSERT_LT(std::abs(w.y()), 1.0 + 0.12 + 0.1);
    ASSERT_GT(w.z(), -0.1);
    ASSERT_LT(w.z(), 2.8);
  }
}

TEST(SimProjectTest, WrongNumberOfInitialPosesIsRejectedBeforeWriting) {
  const std::string dir = test::scratch_dir("sim_project_bad_odometry");
  const Sequence seq = lidar_sequence();
  const std::vector<Eigen::Isometry3d> short_list(seq.odometry.begin(), seq.odometry.begin() + 2);
  EXPECT_THROW(write_simulated_project(dir, "c", seq.scans, nullptr, &short_list), std::invalid_argument);
  EXPECT_TRUE(std::filesystem::is_empty(dir));
}

TEST(SimProjectTest, SequenceFilesAreByteIdenticalForASeedAndAnyThreadCount) {
  const std::string dir = test::scratch_dir("sim_project_bytes");
  const int before = omp_get_max_threads();
  omp_set_num_threads(1);
  const Sequence one = lidar_sequence();
  omp_set_num_threads(2);
  const Sequence two = lidar_sequence();
  omp_set_num_threads(before);
  write_simulated_project(dir + "/one", "c", one.scans, &one.mesh, &one.odometry);
  write_simulated_project(dir + "/two", "c", two.scans, &two.mesh, &two.odometry);
  const auto a = tree(dir + "/one"), b = tree(dir + "/two");
  EXPECT_EQ(a.size(), 6u + 4u);  // scans, ground truth, odometry, reference, project file
  EXPECT_TRUE(a == b);

  // A depth camera sequence in the room too (organised: grid kept).
  DepthCameraModel camera;
  camera.rows = 60;
  camera.cols = 80;
  const TriangleMesh room = make_room(RoomParams());
  const auto poses = camera_poses(room_trajectory(RoomParams(), 4));
  omp_set_num_threads(1);
  const auto d1 = simulate_depth_camera(room, camera, poses);
  omp_set_num_threads(2);
  const auto d2 = simulate_depth_camera(room, camera, poses);
  omp_set_num_threads(before);
  write_simulated_project(dir + "/d1", "room", d1);
  write_simulated_project(dir + "/d2", "room", d2);
  EXPECT_TRUE(tree(dir + "/d1") == tree(dir + "/d2"));
  const PointCloud back = read_point_cloud(dir + "/d1/scans/frame_002.ply");
  ASSERT_TRUE(back.grid.has_value());
  EXPECT_EQ(back.grid->index, d1[2].cloud.grid->index);
  EXPECT_GT(back.size(), 60u * 80u / 2);  // most of the view is furniture, floor and walls in range
  EXPECT_EQ(*back.sensor.view_direction, Eigen::Vector3d::UnitZ());
}

}  // namespace
}  // namespace s2m
