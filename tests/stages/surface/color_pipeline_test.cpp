// Colour through the pipeline with a known answer: the simulator textures a sphere (sinusoidal
// RGB bands) and gives each of its ten views its own gain within +-20 %; preprocess, the surface
// stage (under the true poses) and export must give vertex colours that match the texture and
// show no step where one scan's region meets another's, in the PLY and OBJ that OpenMesh reads.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "config/project.h"
#include "config/schema.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/ply.h"
#include "stages/export/export_stage.h"
#include "stages/preprocess/preprocess.h"
#include "stages/preprocess/preprocess_stage.h"
#include "stages/surface/surface_stage.h"
#include "tests/stages/surface/sim_scans.h"
#include "tests/test_support.h"
#include "tools/simulator/simulator.h"

namespace s2m::surface {
namespace {

std::vector<const SectionSchema*> schemas() {
  return {&preprocess::preprocess_schema(), &surface_schema(), &exporter::export_schema()};
}

constexpr double kPeriod = 0.8;  // texture bands on the unit sphere: about eight per circumference

struct ColourFigures {
  double mean_error = 0;  // |vertex colour - texture|, mean over vertices and channels, 0-255
  double border_jump = 0;  // over edges joining two scans' regions: |colour step - texture step|, mean
  size_t border_edges = 0;
  TriangleMesh mesh;
};

// Runs preprocess and the surface stage (under the true poses, whose world frame is the
// texture's) and measures the mesh's colours. Each vertex belongs to the region of the scan of
// its nearest merged point.
ColourFigures run_coloured(const std::string& dir, bool balance) {
  test::SimulatedRig rig;
  rig.ring_views = 8;
  rig.rows = 100;
  rig.cols = 130;
  rig.noise_sigma = 0.001;
  rig.texture_period = kPeriod;
  rig.gain_spread = 0.2;
  rig.seed = 3;
  test::write_shape_project(dir, "sphere", rig);
  {
    std::ofstream f(dir + "/project.yaml", std::ios::app);
    f << "stages:\n  surface:\n    balance_colors: " << (balance ? "true" : "false")
      << "\n  export:\n    formats: [ply, obj]\n";
  }
  const Project project = load_project(dir + "/project.yaml", schemas());
  const Workspace ws(project.workspace);
  StageContext ctx;
  ctx.project = &project;
  ctx.workspace = &ws;
  ctx.threads = 2;
  test::preprocess_under_truth(ctx, dir);
  make_surface_stage()->run(ctx);
  exporter::make_export_stage()->run(ctx);

  ColourFigures f;
  f.mesh = read_mesh(surface_mesh_path(ws));
  const TriangleMesh& m = f.mesh;
  EXPECT_TRUE(m.has_colors());
  if (!m.has_colors()) return f;
  std::vector<Eigen::Vector3d> expected;
  for (const auto& v : m.vertices) expected.push_back(texture_color(v, kPeriod));
  for (size_t v = 0; v < m.vertex_count(); ++v)
    f.mean_error += (m.colors[v].cast<double>() - expected[v]).cwiseAbs().sum() / 3.0;
  f.mean_error /= static_cast<double>(m.vertex_count());

  const PlyData merged = read_ply(surface_cloud_path(ws));
  const PlyElement* vertex = merged.find("vertex");
  std::vector<Eigen::Vector3f> points;
  for (size_t i = 0; i < vertex->count; ++i)
    points.emplace_back(vertex->find("x")->values[i], vertex->find("y")->values[i], vertex->find("z")->values[i]);
  const std::vector<double>& scan = vertex->find("scan")->values;
  const KdTree tree(points);
  std::vector<int> region(m.vertex_count());
  for (size_t v = 0; v < m.vertex_count(); ++v)
    region[v] = static_cast<int>(scan[static_cast<size_t>(tree.nearest(m.vertices[v].cast<float>()))]);
  std::set<std::pair<int32_t, int32_t>> edges;
  for (const auto& t : m.faces)
    for (int k = 0; k < 3; ++k) edges.insert(std::minmax(t[k], t[(k + 1) % 3]));
  for (const auto& [a, b] : edges) {
    if (region[a] == region[b]) continue;
    const Eigen::Vector3d step = m.colors[a].cast<double>() - m.colors[b].cast<double>();
    f.border_jump += (step - (expected[a] - expected[b])).cwiseAbs().sum() / 3.0;
    ++f.border_edges;
  }
  if (f.border_edges > 0) f.border_jump /= static_cast<double>(f.border_edges);
  return f;
}

const std::string& balanced_dir() {
  static const std::string dir = test::scratch_dir("color_pipeline_balanced");
  return dir;
}
const ColourFigures& balanced() {
  static const ColourFigures f = run_coloured(balanced_dir(), true);
  return f;
}

TEST(ColourPipeline, VertexColoursMatchTheTextureWithoutSeamsAcrossScanGains) {
  const std::string& dir = balanced_dir();
  const ColourFigures& f = balanced();
  RecordProperty("mean_error_percent", std::to_string(100 * f.mean_error / 255));
  RecordProperty("border_jump_percent", std::to_string(100 * f.border_jump / 255));
  EXPECT_LT(f.mean_error, 0.05 * 255);
  EXPECT_GT(f.border_edges, 100u);
  EXPECT_LT(f.border_jump, 0.05 * 255);

  const YAML::Node summary = YAML::LoadFile(dir + "/work/surface/surface.yaml");
  // The gains divided out are in the stage's summary, one per scan, and they are the simulator's
  // up to a common factor (their geometric mean is 1; the views' is not), within 5 % (the
  // texture changes between neighbouring points of two scans; the bottom view's blue is 4 % off).
  const YAML::Node gains = summary["colors"]["gains"];
  ASSERT_EQ(gains.size(), 10u);
  EXPECT_GE(summary["colors"]["balanced_pairs"].as<size_t>(), 10u);
  ScannerRig rig;  // view_gain() depends on the seed and the spread only
  rig.seed = 3;
  rig.gain_spread = 0.2;
  const std::vector<std::string> names = view_names(10);
  for (int i = 1; i < 10; ++i) {
    const double truth = view_gain(rig, i) / view_gain(rig, 0);
    for (int k = 0; k < 3; ++k) {
      const double found = gains[names[i]][k].as<double>() / gains[names[0]][k].as<double>();
      EXPECT_NEAR(found, truth, 0.05 * truth) << names[i] << " channel " << k;
    }
  }

  // The exported PLY and OBJ, read through OpenMesh, hold the same vertices and colours (OBJ
  // stores them as floats in [0, 1]: within rounding).
  const TriangleMesh ply = read_mesh(dir + "/work/export/mesh.ply");
  const TriangleMesh obj = read_mesh(dir + "/work/export/mesh.obj");
  ASSERT_EQ(ply.vertex_count(), f.mesh.vertex_count());
  ASSERT_EQ(obj.vertex_count(), f.mesh.vertex_count());
  ASSERT_TRUE(ply.has_colors());
  ASSERT_TRUE(obj.has_colors());
  for (size_t v = 0; v < f.mesh.vertex_count(); ++v) {
    ASSERT_EQ(ply.colors[v], f.mesh.colors[v]) << v;
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(obj.colors[v][k], f.mesh.colors[v][k], 1) << v;
  }
}

// Without the balance the same scans leave the texture farther off: the test above can fail.
TEST(ColourPipeline, WithoutBalanceTheGainsShowInTheColours) {
  const ColourFigures raw = run_coloured(test::scratch_dir("color_pipeline_raw"), false);
  RecordProperty("raw_mean_error_percent", std::to_string(100 * raw.mean_error / 255));
  RecordProperty("raw_border_jump_percent", std::to_string(100 * raw.border_jump / 255));
  EXPECT_GT(raw.mean_error, 2 * balanced().mean_error);
  EXPECT_GT(raw.border_jump, 2 * balanced().border_jump);
}

}  // namespace
}  // namespace s2m::surface
