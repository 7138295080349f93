// Tests of the report's data and page on a simulated project run through every stage: the numbers
// equal those in the workspace files, the heat map sees a scan moved by a known distance, and the
// page carries the same numbers (formatted) and the same points (decoded from its base64 data).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "pipeline/app/cli.h"
#include "pipeline/app/manifest.h"
#include "pipeline/app/registry.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/files.h"
#include "pipeline/core/ply.h"
#include "pipeline/core/readable.h"
#include "pipeline/core/scan_io.h"
#include "pipeline/report/report_data.h"
#include "pipeline/report/report_html.h"
#include "stages/global_relaxation/global_relaxation_stage.h"
#include "stages/pairwise_icp/pairwise_icp_stage.h"
#include "stages/preprocess/preprocess_stage.h"
#include "tests/bumpy_blob.h"
#include "tests/test_support.h"
#include "tools/simulator/shapes.h"
#include "tools/simulator/simulator.h"

namespace s2m::report {
namespace {

constexpr double kNoise = 0.002;  // simulated range noise, scan units (m): ~0.1 x the resolution

std::vector<const Stage*> all_stages() {
  std::vector<const Stage*> out;
  for (const auto& s : stage_registry()) out.push_back(s.get());
  return out;
}

// Eight ring views and one from above of a blob with bumps (structure for the features to find),
// with a ground-truth .conf, run through every stage by the CLI.
struct Simulated {
  std::string dir;
  Project project;
};

const Simulated& simulated() {
  static const Simulated s = [] {
    Simulated out;
    out.dir = test::scratch_dir("report_project");
    const auto scans = simulate_scans(test::bumpy_blob(), test::nine_view_rig(kNoise));
    std::string yaml = "name: report test\nseed: 1\nthreads: 2\nground_truth: truth.conf\nscans:\n";
    ConfFile truth;
    for (const auto& scan : scans) {
      write_ply(out.dir + "/" + scan.name + ".ply", cloud_to_ply(scan.cloud), PlyFormat::kBinaryLittleEndian);
      yaml += "  - " + scan.name + ".ply\n";
      truth.entries.push_back({scan.name + ".ply", scan.pose});
    }
    write_conf(out.dir + "/truth.conf", truth);
    atomic_write_text(out.dir + "/project.yaml", yaml);
    std::vector<std::string> args = {"scan2mesh", "run", "-q", out.dir + "/project.yaml"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    EXPECT_EQ(run_cli(static_cast<int>(argv.size()), argv.data()), 0);
    out.project = load_project(out.dir + "/project.yaml", stage_schemas());
    return out;
  }();
  return s;
}

ReportData collect(const Project& project, ReportOptions options = {}) {
  options.threads = 2;
  return collect_report(project, Workspace(project.workspace), all_stages(), options);
}

TEST(Report, NumbersEqualTheWorkspaceFiles) {
  const Simulated& sim = simulated();
  const Workspace ws(sim.project.workspace);
  const ReportData d = collect(sim.project);

  // Stages: the manifest's records.
  const Manifest manifest = read_manifest(ws.manifest());
  ASSERT_EQ(d.stages.size(), stage_registry().size());
  for (const StageRow& s : d.stages) {
    const StageRecord* r = manifest.find(s.name);
    ASSERT_NE(r, nullptr) << s.name;
    EXPECT_EQ(s.state, "done") << s.name;
    EXPECT_EQ(s.wall_seconds, r->wall_seconds) << s.name;
    EXPECT_EQ(s.peak_rss_mb, r->peak_rss_mb) << s.name;
    EXPECT_EQ(s.summary, r->summary) << s.name;
  }

  // Scans: the preprocess summary's counts.
  const YAML::Node summary = YAML::LoadFile(preprocess::preprocess_summary_path(ws));
  ASSERT_EQ(d.scans.size(), 9u);
  for (size_t i = 0; i < d.scans.size(); ++i) {
    const YAML::Node s = summary["scans"][i];
    EXPECT_EQ(d.scans[i].name, s["name"].as<std::string>());
    EXPECT_EQ(d.scans[i].points, s["points_out"].as<size_t>());
    EXPECT_EQ(d.scans[i].raw_points, s["points_in"].as<size_t>() - s["invalid"].as<size_t>());
    EXPECT_TRUE(d.scans[i].registered) << d.scans[i].name;
    EXPECT_TRUE(d.scans[i].has_position) << d.scans[i].name;
  }
  EXPECT_EQ(d.resolution, summary["resolution"].as<double>());

  // Pairs: ICP's figures, and the pose graph's residuals.
  const PairsFile refined = icp::read_refined_pairs(ws);
  std::map<std::string, const PairRow*> rows;
  for (const PairRow& p : d.pairs) rows[p.source + ">" + p.target] = &p;
  size_t kept = 0;
  for (const PairResult& r : refined.pairs) {
    const auto it = rows.find(r.source + ">" + r.target);
    ASSERT_NE(it, rows.end()) << r.source << " -> " << r.target;
    EXPECT_EQ(it->second->fitness, r.fitness);
    EXPECT_EQ(it->second->rmse, r.inlier_rmse);
    EXPECT_EQ(it->second->overlap, r.overlap);
    EXPECT_EQ(it->second->error_trace, r.error_trace);
    kept += r.accepted;
  }
  EXPECT_GE(kept, 9u);  // a ring of nine views joins every neighbour at least
  const YAML::Node poses = YAML::LoadFile(relax::global_poses_report_path(ws));
  size_t edges = 0;
  for (const YAML::Node& e : poses["edges"]) {
    const auto it = rows.find(e["source"].as<std::string>() + ">" + e["target"].as<std::string>());
    ASSERT_NE(it, rows.end());
    EXPECT_EQ(it->second->residual_after, e["residual_after"].as<double>());
    ++edges;
  }
  EXPECT_EQ(d.pose_graph_edges, edges);

  // The fixed scan did not move; the others moved by what poses.yaml's start and end poses say.
  for (const ScanRow& s : d.scans) {
    if (s.fixed) {
      EXPECT_NEAR(s.change_rotation_deg, 0, 1e-9);
      EXPECT_NEAR(s.change_translation, 0, 1e-12);
    } else {
      EXPECT_GE(s.change_rotation_deg, 0) << s.name;
    }
  }
  ASSERT_TRUE(d.registration_evaluation.has_value());
  EXPECT_LT(d.registration_evaluation->scan_rotation.max, 0.5);
}

TEST(Report, HeatMapSeesTheScansFitAndAScanMovedOffTheOthers) {
  const Simulated& sim = simulated();
  ReportOptions options;
  options.max_cloud_points = 5000;
  const ReportData good = collect(sim.project, options);
  ASSERT_TRUE(good.heat.has_value());
  EXPECT_LE(good.heat->points.size(), 5000u);
  EXPECT_GT(good.heat->points.size(), 2500u);
  for (const Finding& f : good.findings)
    EXPECT_EQ(f.what.find("not registered"), std::string::npos) << f.what;
  // Registered scans disagree by their noise: two independent range errors of sigma along nearly
  // the same ray give a median |distance| near 0.67 x sqrt(2) sigma.
  EXPECT_GT(good.heat->median, 0.3 * kNoise);
  EXPECT_LT(good.heat->median, 2.0 * kNoise);
  for (const Finding& f : good.findings) EXPECT_NE(f.severity, "warning") << f.what;

  // Move view_03 by 5 x the noise along its viewing axis in a copy of the workspace: its pairs'
  // plane fit and its heat-map points show it, and the report names one of its pairs first.
  const std::string dir = test::scratch_dir("report_moved");
  std::filesystem::copy(sim.project.workspace, dir + "/work", std::filesystem::copy_options::recursive);
  Project moved = sim.project;
  moved.workspace = dir + "/work";
  const Workspace ws(moved.workspace);
  ConfFile conf = relax::read_global_poses(ws);
  const double shift = 5 * kNoise;
  for (auto& e : conf.entries) {
    if (e.file == "view_03.ply")
      e.pose = Eigen::Translation3d(e.pose.linear() * Eigen::Vector3d(0, 0, shift)) * e.pose;
  }
  write_conf(relax::global_poses_path(ws), conf);
  const ReportData bad = collect(moved, options);
  std::vector<double> own;
  for (size_t i = 0; i < bad.heat->points.size(); ++i)
    if (bad.scans[bad.heat->scan[i]].name == "view_03" && std::isfinite(bad.heat->distance[i]))
      own.push_back(std::fabs(bad.heat->distance[i]));
  ASSERT_FALSE(own.empty());
  std::sort(own.begin(), own.end());
  EXPECT_GT(own[own.size() / 2], 0.5 * shift);  // its overlap sits off the others by ~the shift
  bool named = false;
  for (const Finding& f : bad.findings)
    if (f.severity == "warning" && f.what.find("view_03") != std::string::npos) named = true;
  EXPECT_TRUE(named);
  // Its ring neighbours look along nearly the same axis, so their plane fit sees most of the shift.
  size_t neighbours = 0;
  for (size_t i = 0; i < bad.pairs.size(); ++i) {
    const PairRow& p = bad.pairs[i];
    const std::string other = p.source == "view_03" ? p.target : (p.target == "view_03" ? p.source : "");
    if (p.plane_rmse < 0 || (other != "view_02" && other != "view_04")) continue;
    EXPECT_GT(p.plane_rmse, 0.5 * shift) << p.source << " -> " << p.target;
    EXPECT_GT(p.plane_rmse, 3 * good.pairs[i].plane_rmse) << p.source << " -> " << p.target;
    ++neighbours;
  }
  EXPECT_GE(neighbours, 1u);
}

// Decodes the page's base64 (the inverse of base64()).
std::vector<unsigned char> unbase64(const std::string& text) {
  std::vector<unsigned char> out;
  unsigned buffer = 0;
  int bits = 0;
  for (char c : text) {
    int v = -1;
    if (c >= 'A' && c <= 'Z') v = c - 'A';
    if (c >= 'a' && c <= 'z') v = c - 'a' + 26;
    if (c >= '0' && c <= '9') v = c - '0' + 52;
    if (c == '+') v = 62;
    if (c == '/') v = 63;
    if (v < 0) continue;
    buffer = (buffer << 6) | static_cast<unsigned>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<unsigned char>((buffer >> bits) & 0xff));
    }
  }
  return out;
}

TEST(Report, Base64RoundTripsEveryLength) {
  for (size_t n = 0; n < 10; ++n) {
    std::vector<unsigned char> bytes;
    for (size_t i = 0; i < n; ++i) bytes.push_back(static_cast<unsigned char>(37 * i + 250));
    const std::string text = base64(bytes.data(), bytes.size());
    EXPECT_EQ(text.size(), (n + 2) / 3 * 4);
    EXPECT_EQ(unbase64(text), bytes) << n;
  }
  EXPECT_EQ(base64("Man", 3), "TWFu");
  EXPECT_EQ(base64("Ma", 2), "TWE=");
}

TEST(Report, PageCarriesTheNumbersAndThePoints) {
  const Simulated& sim = simulated();
  ReportOptions options;
  options.max_cloud_points = 3000;
  options.max_mesh_faces = 4000;
  const ReportData d = collect(sim.project, options);
  const std::string page = render_report_html(d, "/* viewer */");
  EXPECT_EQ(page.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_EQ(page.find("http://"), std::string::npos);  // nothing to fetch
  EXPECT_EQ(page.find("https://"), std::string::npos);
  for (const ScanRow& s : d.scans)
    EXPECT_NE(page.find(">" + readable_count(s.points) + "<"), std::string::npos);
  for (const PairRow& p : d.pairs) {
    if (p.fitness >= 0) {
      EXPECT_NE(page.find(">" + readable_percent(p.fitness) + "<"), std::string::npos);
    }
  }
  EXPECT_NE(page.find(readable_length(d.resolution, "m")), std::string::npos);
  EXPECT_NE(page.find("id=\"pair-graph\""), std::string::npos);

  // The 3D view's data: the heat-map points, relative to the scene's centre, bit for bit.
  const std::string open = "<script type=\"application/json\" id=\"s2m-view-data\">";
  const size_t from = page.find(open);
  ASSERT_NE(from, std::string::npos);
  const size_t to = page.find("</script>", from);
  const YAML::Node view = YAML::Load(page.substr(from + open.size(), to - from - open.size()));
  const std::vector<unsigned char> bytes = unbase64(view["cloud"]["positions"].as<std::string>());
  ASSERT_EQ(bytes.size(), d.heat->points.size() * 3 * sizeof(float));
  std::vector<float> xyz(bytes.size() / sizeof(float));
  std::memcpy(xyz.data(), bytes.data(), bytes.size());
  const Eigen::Vector3f centre = d.scene_centre.cast<float>();
  for (size_t i = 0; i < d.heat->points.size(); ++i)
    for (int k = 0; k < 3; ++k) ASSERT_EQ(xyz[3 * i + k], d.heat->points[i][k] - centre[k]);
  // The mesh, decimated to about the face budget.
  ASSERT_TRUE(d.mesh.has_value());
  EXPECT_LE(d.mesh->faces.size(), 4000u + 4000u / 10);
  EXPECT_GT(d.mesh->faces_full, d.mesh->faces.size());
  EXPECT_EQ(unbase64(view["mesh"]["indices"].as<std::string>()).size(),
            d.mesh->faces.size() * 3 * sizeof(uint32_t));

  // Without the viewer the page says why there is no 3D view, and carries no view data.
  const std::string plain = render_report_html(d, "");
  EXPECT_EQ(plain.find(open), std::string::npos);
  EXPECT_NE(plain.find("built without the 3D viewer"), std::string::npos);
}

}  // namespace
}  // namespace s2m::report
