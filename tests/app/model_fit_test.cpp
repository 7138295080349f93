// The project's `model` end to end: simulated scans of a bumpy blob, run by the CLI with the blob's
// own mesh as the model, land on their true poses in the model's frame (absolute, not only
// relative to each other), whether the placement comes from features (no pose given) or from given
// poses, and model.yaml reports each scan's deviation at the level of the scans' noise.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "pipeline/app/cli.h"
#include "pipeline/app/registry.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/files.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/ply.h"
#include "pipeline/core/readable.h"
#include "pipeline/core/scan_io.h"
#include "pipeline/report/report_data.h"
#include "pipeline/report/report_html.h"
#include "tests/bumpy_blob.h"
#include "tests/test_support.h"
#include "tools/simulator/shapes.h"
#include "tools/simulator/simulator.h"

namespace s2m {
namespace {

constexpr double kNoise = 0.002;  // range noise, scan units (m); the resolution is ~0.02

struct Simulated {
  TriangleMesh mesh;
  std::vector<SimulatedScan> scans;
};

const Simulated& simulated() {
  static const Simulated s = [] {
    Simulated out;
    out.mesh = test::bumpy_blob();
    out.scans = simulate_scans(out.mesh, test::nine_view_rig(kNoise));
    return out;
  }();
  return s;
}

double angle_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd((a.linear().transpose() * b.linear())).angle() * 180.0 / M_PI;
}

// Runs the project through global_relaxation; `pose_lines` (one per scan, "" = none) follow each
// scan's file entry, `extra` is appended to the project. Returns the workspace.
std::string run(const std::string& name, const std::vector<std::string>& pose_lines,
                const std::string& extra = "") {
  const Simulated& sim = simulated();
  const std::string dir = test::scratch_dir(name);
  write_mesh(dir + "/model.ply", sim.mesh);
  std::string yaml = "name: " + name + "\nseed: 1\nthreads: 2\nmodel: model.ply\nscans:\n";
  for (size_t i = 0; i < sim.scans.size(); ++i) {
    write_ply(dir + "/" + sim.scans[i].name + ".ply", cloud_to_ply(sim.scans[i].cloud),
              PlyFormat::kBinaryLittleEndian);
    yaml += "  - {file: " + sim.scans[i].name + ".ply" + pose_lines[i] + "}\n";
  }
  yaml += extra;
  atomic_write_text(dir + "/project.yaml", yaml);
  std::vector<std::string> args = {"scan2mesh",          "run", "-q", "--until", "global_relaxation",
                                   dir + "/project.yaml"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  EXPECT_EQ(run_cli(static_cast<int>(argv.size()), argv.data()), 0) << name;
  return dir + "/work";
}

// Every scan's pose in poses.conf against the truth, absolute; and the deviations in model.yaml.
void check(const std::string& ws, const std::string& start) {
  const Simulated& sim = simulated();
  const ConfFile conf = read_conf(ws + "/global_relaxation/poses.conf");
  ASSERT_EQ(conf.entries.size(), sim.scans.size());
  const double resolution = YAML::LoadFile(ws + "/preprocess/summary.yaml")["resolution"].as<double>();
  for (size_t i = 0; i < sim.scans.size(); ++i) {
    const Eigen::Isometry3d& estimate = conf.entries[i].pose;
    const Eigen::Isometry3d& truth = sim.scans[i].pose;
    EXPECT_LE(angle_deg(estimate, truth), 0.05) << sim.scans[i].name;
    // The error at the scan's points (its origin, the scanner, is 3 object radii away).
    double worst = 0;
    for (const auto& p : sim.scans[i].cloud.points)
      worst = std::max(worst, (estimate * p.cast<double>() - truth * p.cast<double>()).norm());
    EXPECT_LE(worst, 0.1 * resolution) << sim.scans[i].name;
  }
  const YAML::Node model = YAML::LoadFile(ws + "/global_relaxation/model.yaml");
  EXPECT_EQ(model["start"].as<std::string>(), start);
  EXPECT_GT(model["fitness"].as<double>(), 0.99);
  ASSERT_EQ(model["scans"].size(), sim.scans.size());
  for (const YAML::Node& s : model["scans"]) {
    // Voxel-averaged points of range noise sigma lie within about sigma of the true surface.
    EXPECT_LT(s["median"].as<double>(), kNoise) << s["scan"].as<std::string>();
    EXPECT_LT(std::fabs(s["mean_signed"].as<double>()), 0.25 * kNoise) << s["scan"].as<std::string>();
  }
}

TEST(ModelFit, ScansWithoutPosesLandOnTheirTruePosesInTheModelsFrameByFeatures) {
  const std::string ws = run("model_fit_features", std::vector<std::string>(simulated().scans.size(), ""));
  check(ws, "features");
}

TEST(ModelFit, PerScanRefinesEveryScanAloneAndSaysSo) {
  const std::string ws = run("model_fit_per_scan", std::vector<std::string>(simulated().scans.size(), ""),
                             "stages:\n  global_relaxation:\n    model_fit: per_scan\n");
  check(ws, "features");
  const YAML::Node model = YAML::LoadFile(ws + "/global_relaxation/model.yaml");
  for (const YAML::Node& s : model["scans"]) {
    EXPECT_EQ(s["placed"].as<std::string>(), "refined") << s["scan"].as<std::string>();
    EXPECT_GT(s["fitness"].as<double>(), 0.99) << s["scan"].as<std::string>();
  }
}

TEST(ModelFit, TheReportShowsEachScansDeviationAsModelYamlHasIt) {
  const std::string ws = run("model_fit_report", std::vector<std::string>(simulated().scans.size(), ""));
  const Project project = load_project(ws + "/../project.yaml", stage_schemas());
  std::vector<const Stage*> stages;
  for (const auto& st : stage_registry()) stages.push_back(st.get());
  report::ReportOptions options;
  options.evaluate = false;
  const report::ReportData d = report::collect_report(project, Workspace(project.workspace), stages, options);
  ASSERT_TRUE(d.model.has_value());
  const YAML::Node model = YAML::LoadFile(ws + "/global_relaxation/model.yaml");
  ASSERT_EQ(d.model->scans.size(), model["scans"].size());
  for (size_t i = 0; i < d.model->scans.size(); ++i) {
    EXPECT_EQ(d.model->scans[i].median, model["scans"][i]["median"].as<double>());
    EXPECT_EQ(d.model->scans[i].rms, model["scans"][i]["rms"].as<double>());
  }
  const std::string page = report::render_report_html(d, "");
  EXPECT_NE(page.find("Against the model"), std::string::npos);
  EXPECT_NE(page.find(">" + readable_length(d.model->scans[0].median, "m") + "<"), std::string::npos);
}

TEST(ModelFit, GivenPosesOffByADegreeLandOnTheTruePoses) {
  // Each scan's true pose turned by 1 degree about a random axis through the object's centre and
  // moved by 1 cm: the pairs and the relaxation fix the scans to each other, the model the whole.
  const Simulated& sim = simulated();
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  std::vector<std::string> lines;
  for (const auto& scan : sim.scans) {
    const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    const Eigen::Vector3d shift = 0.01 * Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    const Eigen::Isometry3d off =
        Eigen::Translation3d(shift) * Eigen::AngleAxisd(M_PI / 180, axis) * scan.pose;
    std::string m;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) {
        char v[32];
        std::snprintf(v, sizeof v, "%.17g", off.matrix()(r, c));
        m += (m.empty() ? "" : ", ") + std::string(v);
      }
    }
    lines.push_back(", pose: {matrix: [" + m + "]}");
  }
  const std::string ws = run("model_fit_given", lines);
  check(ws, "given poses");
}

}  // namespace
}  // namespace s2m
