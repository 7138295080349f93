// Tests for stages/export: a hand-built workspace (surface/mesh.ply with a duplicate and a
// degenerate face, surface/merged.ply from three scans) run through the export stage and the
// shared writing functions; files, counts, the mesh report, colours and errors are checked.
#include "stages/export/export_stage.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/ply.h"
#include "stages/surface/surface_stage.h"
#include "tests/test_support.h"

namespace s2m::exporter {
namespace {

// A unit octahedron, outward, plus one face repeated and one with a repeated corner: after
// cleaning, 6 vertices and 8 faces, closed, manifold, one component.
TriangleMesh dirty_octahedron() {
  TriangleMesh m;
  m.vertices = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  m.normals = m.vertices;
  m.faces = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  m.faces.push_back({2, 1, 4});  // duplicate
  m.faces.push_back({0, 0, 3});  // degenerate
  return m;
}

// merged.ply as the surface stage writes it: x y z nx ny nz float, scan ushort; point i from scan i % 3.
void write_merged_cloud(const std::string& path, size_t points) {
  PlyData ply;
  PlyElement vertex;
  vertex.name = "vertex";
  vertex.count = points;
  for (const char* name : {"x", "y", "z", "nx", "ny", "nz"}) {
    PlyProperty p;
    p.name = name;
    p.type = PlyType::kFloat32;
    p.values.resize(points);
    vertex.properties.push_back(p);
  }
  PlyProperty scan;
  scan.name = "scan";
  scan.type = PlyType::kUInt16;
  scan.values.resize(points);
  vertex.properties.push_back(scan);
  for (size_t i = 0; i < points; ++i) {
    vertex.properties[0].values[i] = 0.25 * static_cast<double>(i);
    vertex.properties[1].values[i] = 1.0;
    vertex.properties[2].values[i] = -0.5;
    vertex.properties[5].values[i] = 1.0;
    vertex.properties[6].values[i] = static_cast<double>(i % 3);
  }
  ply.elements.push_back(vertex);
  write_ply(path, ply, PlyFormat::kBinaryLittleEndian);
}

Project hand_project(const std::string& dir, const std::string& export_yaml) {
  Project project;
  project.file = dir + "/project.yaml";
  project.directory = dir;
  project.name = "octahedron";
  project.workspace = dir + "/work";
  project.stages = YAML::Load("export:\n" + export_yaml);
  return project;
}

void fill_workspace(const Workspace& ws) {
  write_mesh(surface::surface_mesh_path(ws), dirty_octahedron());
  write_merged_cloud(surface::surface_cloud_path(ws), 7);
}

TEST(ExportStage, WritesEveryListedFormatAndTheColouredCloud) {
  const std::string dir = test::scratch_dir("export_stage_all");
  const Project project = hand_project(
      dir, "  formats: [ply, obj, off, stl]\n  cloud: true\n  color_by_scan: true\n  ply_binary: false\n");
  const Workspace ws(project.workspace);
  fill_workspace(ws);
  const auto stage = make_export_stage();
  EXPECT_EQ(stage->name(), "export");
  EXPECT_EQ(stage->schema().section(), "export");
  EXPECT_EQ(stage->inputs(project, ws),
            (std::vector<std::string>{surface::surface_mesh_path(ws), surface::surface_cloud_path(ws)}));
  const std::vector<std::string> outputs = stage->outputs(project, ws);
  ASSERT_EQ(outputs, (std::vector<std::string>{ws.file("export", "mesh.ply"), ws.file("export", "mesh.obj"),
                                               ws.file("export", "mesh.off"), ws.file("export", "mesh.stl"),
                                               ws.file("export", "cloud.ply")}));

  std::vector<std::string> digests[2];
  for (int run = 0; run < 2; ++run) {
    StageContext ctx;
    ctx.project = &project;
    ctx.workspace = &ws;
    stage->run(ctx);
    for (const auto& out : outputs) digests[run].push_back(sha256_file(out));

    const YAML::Node mesh = ctx.metrics["mesh"];
    EXPECT_EQ(mesh["vertices"].as<size_t>(), 6u);
    EXPECT_EQ(mesh["faces"].as<size_t>(), 8u);
    EXPECT_EQ(mesh["duplicate_faces_removed"].as<size_t>(), 1u);
    EXPECT_EQ(mesh["degenerate_faces_removed"].as<size_t>(), 1u);
    EXPECT_EQ(mesh["components"].as<size_t>(), 1u);
    EXPECT_TRUE(mesh["closed"].as<bool>());
    EXPECT_TRUE(mesh["manifold"].as<bool>());
    EXPECT_EQ(ctx.metrics["cloud_points"].as<size_t>(), 7u);
    ASSERT_EQ(ctx.summary.size(), 3u);
    EXPECT_NE(ctx.summary[0].find("6 vertices, 8 faces"), std::string::npos) << ctx.summary[0];
    EXPECT_NE(ctx.summary[1].find("ply, obj, off, stl"), std::string::npos) << ctx.summary[1];
  }
  EXPECT_EQ(digests[0], digests[1]);

  for (size_t f = 0; f < 4; ++f) {
    const TriangleMesh m = read_mesh(outputs[f]);
    EXPECT_EQ(m.vertex_count(), 6u) << outputs[f];
    EXPECT_EQ(m.face_count(), 8u) << outputs[f];
    EXPECT_EQ(m.has_normals(), f != 3) << outputs[f];  // STL carries no vertex normals
  }
  EXPECT_EQ(read_ply(outputs[0]).format, PlyFormat::kAscii);  // ply_binary: false
  // ...which leaves STL binary: 80-byte header, facet count, 50 bytes per facet.
  EXPECT_EQ(std::filesystem::file_size(outputs[3]), 84u + 50u * 8u);

  const PlyData cloud = read_ply(outputs[4]);
  const PlyElement* v = cloud.find("vertex");
  ASSERT_NE(v, nullptr);
  ASSERT_EQ(v->count, 7u);
  ASSERT_TRUE(v->find("red") && v->find("green") && v->find("blue") && v->find("scan") && v->find("nz"));
  EXPECT_EQ(v->find("red")->type, PlyType::kUInt8);
  EXPECT_DOUBLE_EQ(v->find("x")->values[6], 1.5);
  for (size_t i = 0; i < 7; ++i) {
    const auto c = scan_color(i % 3);
    EXPECT_EQ(v->find("red")->values[i], c[0]);
    EXPECT_EQ(v->find("green")->values[i], c[1]);
    EXPECT_EQ(v->find("blue")->values[i], c[2]);
  }
}

TEST(ExportStage, DefaultsWriteBinaryPlyOnly) {
  const std::string dir = test::scratch_dir("export_stage_default");
  Project project = hand_project(dir, "  {}\n");
  project.stages = YAML::Node();  // no stages section at all: every default
  const Workspace ws(project.workspace);
  fill_workspace(ws);
  const auto stage = make_export_stage();
  EXPECT_EQ(stage->inputs(project, ws), std::vector<std::string>{surface::surface_mesh_path(ws)});
  ASSERT_EQ(stage->outputs(project, ws), std::vector<std::string>{ws.file("export", "mesh.ply")});
  StageContext ctx;
  ctx.project = &project;
  ctx.workspace = &ws;
  stage->run(ctx);
  EXPECT_EQ(read_ply(ws.file("export", "mesh.ply")).format, PlyFormat::kBinaryLittleEndian);
  EXPECT_FALSE(file_exists(ws.file("export", "cloud.ply")));
  EXPECT_FALSE(ctx.metrics["cloud_points"]);
}

TEST(ExportStage, BadFormatNameIsAConfigError) {
  const std::string dir = test::scratch_dir("export_stage_bad_format");
  const Project project = hand_project(dir, "  formats: [ply, vrml]\n");
  const Workspace ws(project.workspace);
  EXPECT_THROW(make_export_stage()->outputs(project, ws), ConfigError);
}

TEST(ExportStage, WorkspaceWithoutMeshSaysRunTheSurfaceStageFirst) {
  const std::string dir = test::scratch_dir("export_stage_no_mesh");
  const Project project = hand_project(dir, "  formats: [obj]\n");
  const Workspace ws(project.workspace);
  StageContext ctx;
  ctx.project = &project;
  ctx.workspace = &ws;
  try {
    make_export_stage()->run(ctx);
    FAIL() << "expected a StageError";
  } catch (const StageError& e) {
    EXPECT_EQ(e.stage(), "export");
    EXPECT_NE(std::string(e.what()).find("run the surface stage first"), std::string::npos) << e.what();
  }
  EXPECT_THROW(export_cloud_file(ws, dir + "/cloud.ply", false), StageError);
  EXPECT_FALSE(file_exists(ws.file("export", "mesh.obj")));
}

TEST(ExportFunctions, MeshFileFormatFromExtensionAndCloudWithoutColour) {
  const std::string dir = test::scratch_dir("export_functions");
  const Workspace ws(dir + "/work");
  fill_workspace(ws);
  const MeshReport report = export_mesh_file(ws, dir + "/out/bunny.OBJ", false);
  EXPECT_EQ(report.faces, 8u);
  const TriangleMesh m = read_mesh(dir + "/out/bunny.OBJ");
  EXPECT_EQ(m.face_count(), 8u);
  EXPECT_THROW(export_mesh_file(ws, dir + "/out/bunny.wrl", true), IoError);
  export_mesh_file(ws, dir + "/out/bunny.stl", /*binary=*/false);  // STL stays binary
  EXPECT_EQ(std::filesystem::file_size(dir + "/out/bunny.stl"), 84u + 50u * 8u);

  EXPECT_EQ(export_cloud_file(ws, dir + "/out/cloud.ply", false), 7u);
  const PlyData cloud = read_ply(dir + "/out/cloud.ply");
  EXPECT_EQ(cloud.find("vertex")->find("red"), nullptr);
  EXPECT_NE(cloud.find("vertex")->find("scan"), nullptr);
  EXPECT_THROW(export_cloud_file(ws, dir + "/out/cloud.xyz", false), IoError);
}

TEST(ExportFunctions, ScanPaletteIsFixedAndDistinct) {
  // Hue 0 and the golden-ratio steps, saturation 0.7, value 0.95 (computed by hand).
  EXPECT_EQ(scan_color(0), (std::array<uint8_t, 3>{242, 73, 73}));
  EXPECT_EQ(scan_color(1), (std::array<uint8_t, 3>{73, 122, 242}));
  EXPECT_EQ(scan_color(2), (std::array<uint8_t, 3>{172, 242, 73}));
  std::set<std::array<uint8_t, 3>> colours;
  for (size_t i = 0; i < 20; ++i) colours.insert(scan_color(i));
  EXPECT_EQ(colours.size(), 20u);
}

TEST(ExportFunctions, ReportBriefNamesProblems) {
  MeshReport r;
  r.vertices = 10;
  r.faces = 12;
  r.components = 2;
  r.boundary_edges = 4;
  r.non_manifold_edges = 1;
  r.degenerate_faces_removed = 3;
  const std::string s = mesh_report_brief(r);
  EXPECT_NE(s.find("10 vertices, 12 faces, 2 components, 4 boundary edges"), std::string::npos) << s;
  EXPECT_NE(s.find("NOT manifold (1 edges"), std::string::npos) << s;
  EXPECT_NE(s.find("3 degenerate"), std::string::npos) << s;
  EXPECT_FALSE(mesh_report_yaml(r)["manifold"].as<bool>());
}

}  // namespace
}  // namespace s2m::exporter
