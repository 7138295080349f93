// The project-level coordinate_offset end to end: simulated scans written at UTM-like
// coordinates register and mesh like the same scans near the origin, and the exports carry the
// large coordinates back to the millimetre.
#include "pipeline/core/coordinate_offset.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <cmath>
#include <string>
#include <vector>

#include "pipeline/app/cli.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/ply.h"
#include "pipeline/core/scan_io.h"
#include "tests/test_support.h"
#include "tools/simulator/shapes.h"
#include "tools/simulator/simulator.h"

namespace s2m {
namespace {

// Where the georeferenced copy lies (a UTM easting/northing and a height), and what `auto` must
// pick for it: x and y rounded to 100 m, z (below 1e4) not shifted.
const Eigen::Vector3d kUtm(558312.218, 5210000.0, 300.0);
const Eigen::Vector3d kAutoOffset(558300.0, 5210000.0, 0.0);

const std::vector<SimulatedScan>& scans() {
  static const std::vector<SimulatedScan> s = [] {
    ScannerRig rig;
    rig.ring_views = 4;
    rig.top_view = true;
    rig.rows = 60;
    rig.cols = 80;
    rig.noise_sigma = 0.002;
    rig.seed = 3;
    return simulate_scans(make_shape(Shape::kBlob, shape_params_for_size(Shape::kBlob, 1.0)), rig);
  }();
  return s;
}

// A scan as a georeferenced (pre-registered) export writes it: world coordinates at kUtm, in
// double, with the scanner position and view direction in the same frame. With `minus`, the same
// file less `minus` (exact in double at these magnitudes): the same scan near the origin.
void write_world_scan(const std::string& path, const SimulatedScan& scan,
                      const Eigen::Vector3d& minus = Eigen::Vector3d::Zero()) {
  auto file_coordinates = [&](const Eigen::Vector3d& world) -> Eigen::Vector3d {
    return (world + kUtm) - minus;
  };
  PlyData ply = cloud_to_ply(scan.cloud);
  PlyElement& vertex = *ply.find("vertex");
  const char* names[3] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k) {
    PlyProperty& p = *vertex.find(names[k]);
    p.type = PlyType::kFloat64;
    for (size_t i = 0; i < scan.cloud.size(); ++i)
      p.values[i] = file_coordinates(scan.pose * scan.cloud.points[i].cast<double>())[k];
  }
  auto text = [](const Eigen::Vector3d& v) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g", v.x(), v.y(), v.z());
    return std::string(buf);
  };
  for (auto& line : ply.obj_info) {
    if (line.rfind("sensor_origin ", 0) == 0)
      line = "sensor_origin " + text(file_coordinates(scan.pose.translation()));
    if (line.rfind("view_direction ", 0) == 0)
      line = "view_direction " + text(scan.pose.linear() * *scan.cloud.sensor.view_direction);
  }
  write_ply(path, ply, PlyFormat::kBinaryLittleEndian);
}

// A project of the scans (at kUtm less `minus`), run through every stage by the CLI.
std::string run_project(const std::string& name, const Eigen::Vector3d& minus,
                        const std::string& offset_line) {
  const std::string dir = test::scratch_dir(name);
  std::string yaml = "name: " + name + "\nseed: 1\nthreads: 2\n" + offset_line + "scans:\n";
  for (const auto& s : scans()) {
    write_world_scan(dir + "/" + s.name + ".ply", s, minus);
    // Pre-registered: the files are in one frame, so every starting pose is the identity.
    yaml += "  - {file: " + s.name + ".ply, pose: {translation: [0, 0, 0]}}\n";
  }
  yaml += "stages:\n  export:\n    formats: [ply, obj, stl]\n    cloud: true\n";
  atomic_write_text(dir + "/project.yaml", yaml);
  const std::string project = dir + "/project.yaml";
  std::vector<std::string> args = {"scan2mesh", "run", "-q", project};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  EXPECT_EQ(run_cli(static_cast<int>(argv.size()), argv.data()), 0) << name;
  return dir;
}

std::vector<Eigen::Vector3d> ply_points(const std::string& path) {
  const PlyData ply = read_ply(path);
  const PlyElement& v = *ply.find("vertex");
  std::vector<Eigen::Vector3d> out(v.count);
  for (size_t i = 0; i < v.count; ++i)
    out[i] = Eigen::Vector3d(v.find("x")->values[i], v.find("y")->values[i], v.find("z")->values[i]);
  return out;
}

TEST(CoordinateOffset, UtmScansRegisterAndMeshLikeTheSameScansNearTheOriginAndExportInUtm) {
  // Near the origin: the UTM files less the offset `auto` picks, i.e. what the readers of the UTM
  // copy compute in double before rounding: every stage must then see the same floats.
  const std::string a = run_project("offset_near", kAutoOffset, "");
  const std::string b = run_project("offset_utm", Eigen::Vector3d::Zero(), "coordinate_offset: auto\n");

  // The offset auto picked, recorded where the exports find it.
  const YAML::Node summary_b = YAML::LoadFile(b + "/work/preprocess/summary.yaml");
  ASSERT_TRUE(summary_b["coordinate_offset"]);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(summary_b["coordinate_offset"][k].as<double>(), kAutoOffset[k]);
  EXPECT_FALSE(YAML::LoadFile(a + "/work/preprocess/summary.yaml")["coordinate_offset"]);

  // Preprocess, registration and surface: the same bytes (they work in the local frame only).
  for (const auto& s : scans()) {
    const std::string f = "/work/preprocess/" + s.name + ".ply";
    EXPECT_EQ(sha256_file(a + f), sha256_file(b + f)) << s.name;
  }
  for (const char* f :
       {"/work/pairwise_icp/pairs.yaml", "/work/global_relaxation/poses.conf", "/work/surface/mesh.ply"})
    EXPECT_EQ(sha256_file(a + f), sha256_file(b + f)) << f;
  const ConfFile ca = read_conf(a + "/work/global_relaxation/poses.conf");

  // Export: the mesh and cloud in UTM, double, matching the near copy + the offset to 1 mm.
  for (const char* file : {"mesh.ply", "cloud.ply"}) {
    const std::vector<Eigen::Vector3d> va = ply_points(a + "/work/export/" + file);
    const std::vector<Eigen::Vector3d> vb = ply_points(b + "/work/export/" + file);
    ASSERT_EQ(va.size(), vb.size()) << file;
    ASSERT_GT(vb.size(), 1000u) << file;
    double worst = 0;
    for (size_t i = 0; i < va.size(); ++i) worst = std::max(worst, (vb[i] - (va[i] + kAutoOffset)).norm());
    EXPECT_LT(worst, 1e-4) << file;  // the near copy's float rounding at ~300: 3e-5
    std::printf("%s: %zu vertices, worst |utm - (near + offset)| = %.3g\n", file, vb.size(), worst);
    EXPECT_GT(vb[0].y(), 5.2e6) << file;
    EXPECT_EQ(read_ply(b + "/work/export/" + file).find("vertex")->find("x")->type, PlyType::kFloat64);
  }
  // OBJ (text) reads back to the same UTM vertices; STL stays local (float) and says so.
  const TriangleMesh obj = read_mesh(b + "/work/export/mesh.obj");  // OpenMesh reads float: 0.5 m steps
  EXPECT_GT(obj.vertices[0].y(), 5.2e6);
  const std::string obj_text = read_text_file(b + "/work/export/mesh.obj");
  const std::vector<Eigen::Vector3d> mesh_b = ply_points(b + "/work/export/mesh.ply");
  double vx = 0, vy = 0, vz = 0;
  ASSERT_EQ(std::sscanf(obj_text.c_str(), "v %lf %lf %lf", &vx, &vy, &vz), 3);
  EXPECT_EQ(Eigen::Vector3d(vx, vy, vz), mesh_b[0]);  // same double, digit for digit
  const TriangleMesh stl = read_mesh(b + "/work/export/mesh.stl");
  EXPECT_LT(stl.vertices[0].cwiseAbs().maxCoeff(), 1e3);  // local

  // Poses exported for the files as written: applied to a UTM scan they give UTM points that match
  // the near copy's registered points + the offset.
  const std::string conf_out = b + "/poses_utm.conf";
  std::vector<std::string> args = {"scan2mesh", "export", b + "/project.yaml", "--poses", conf_out};
  std::vector<char*> argv;
  for (auto& x : args) argv.push_back(x.data());
  ASSERT_EQ(run_cli(static_cast<int>(argv.size()), argv.data()), 0);
  const ConfFile exported = read_conf(conf_out);
  for (size_t i = 0; i < exported.entries.size(); ++i) {
    const SimulatedScan& s = scans()[i];
    const Eigen::Vector3d p = s.pose * s.cloud.points[0].cast<double>();
    const Eigen::Vector3d utm = exported.entries[i].pose * (p + kUtm);
    const Eigen::Vector3d local = ca.entries[i].pose * (p + kUtm - kAutoOffset);
    EXPECT_LT((utm - (local + kAutoOffset)).norm(), 1e-3) << i;
  }
}

TEST(CoordinateOffset, WithoutTheOffsetFloatLosesTheMillimetres) {
  // Why the option exists: the same UTM file read without it, against the double truth.
  const std::string dir = test::scratch_dir("offset_float");
  const SimulatedScan& s = scans()[0];
  write_world_scan(dir + "/s.ply", s);
  const PointCloud plain = read_point_cloud(dir + "/s.ply");
  const PointCloud local = read_point_cloud(dir + "/s.ply", kAutoOffset);
  double worst_plain = 0, worst_local = 0;
  for (size_t i = 0; i < s.cloud.size(); ++i) {
    const Eigen::Vector3d truth = s.pose * s.cloud.points[i].cast<double>() + kUtm;
    worst_plain = std::max(worst_plain, (plain.points[i].cast<double>() - truth).norm());
    worst_local = std::max(worst_local, (local.points[i].cast<double>() + kAutoOffset - truth).norm());
  }
  std::printf("worst error against the double truth: %.3g without the offset, %.3g with it\n", worst_plain,
              worst_local);
  EXPECT_GT(worst_plain, 0.05);  // float spacing at 5.2e6 is 0.5, at 5.6e5 0.0625
  EXPECT_LT(worst_local, 3e-5);  // at ~300 (the local z), 3e-5
  EXPECT_EQ(auto_coordinate_offset(plain), kAutoOffset);
  ASSERT_TRUE(local.sensor.origin.has_value());
  EXPECT_LT((*local.sensor.origin + kAutoOffset - (s.pose.translation() + kUtm)).norm(), 1e-9);
}

}  // namespace
}  // namespace s2m
