// The export stage adapter and the writing functions the CLI shares with it.
#include "stages/export/export_stage.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>

#include "config/schema.h"
#include "config/yaml_util.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/ply.h"
#include "stages/preprocess/preprocess_stage.h"
#include "stages/surface/decimate.h"
#include "stages/surface/mesh_finish.h"
#include "stages/surface/surface_stage.h"

namespace fs = std::filesystem;

namespace s2m::exporter {

namespace {

constexpr const char* kRunSurfaceFirst = "run the surface stage first (scan2mesh run PROJECT.yaml)";

// The merged cloud as read, checked for the columns the export needs.
PlyData read_surface_cloud(const Workspace& ws, bool need_scan) {
  const std::string path = surface::surface_cloud_path(ws);
  if (!file_exists(path))
    throw StageError(kExportStageName,
                     "the workspace has no merged cloud (" + path + "); " + kRunSurfaceFirst);
  PlyData ply = read_ply(path);
  const PlyElement* vertex = ply.find("vertex");
  if (vertex == nullptr) throw IoError(path, "no vertex element");
  for (const char* name : {"x", "y", "z"}) {
    const PlyProperty* p = vertex->find(name);
    if (p == nullptr || p->is_list)
      throw IoError(path, std::string("vertex element has no '") + name + "' property");
  }
  if (need_scan && (vertex->find("scan") == nullptr || vertex->find("scan")->is_list)) {
    throw IoError(path, "vertex element has no 'scan' property (needed to colour by scan)");
  }
  return ply;
}

// HSV (h in [0,1), s, v in [0,1]) to 8-bit RGB.
std::array<uint8_t, 3> hsv_to_rgb(double h, double s, double v) {
  const double h6 = h * 6.0;
  const int sector = static_cast<int>(std::floor(h6)) % 6;
  const double f = h6 - std::floor(h6);
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = v, g = t, b = p;
  switch (sector) {
    case 0:
      r = v;
      g = t;
      b = p;
      break;
    case 1:
      r = q;
      g = v;
      b = p;
      break;
    case 2:
      r = p;
      g = v;
      b = t;
      break;
    case 3:
      r = p;
      g = q;
      b = v;
      break;
    case 4:
      r = t;
      g = p;
      b = v;
      break;
    default:
      r = v;
      g = p;
      b = q;
      break;
  }
  const auto byte = [](double c) {
    return static_cast<uint8_t>(std::lround(std::clamp(c, 0.0, 1.0) * 255.0));
  };
  return {byte(r), byte(g), byte(b)};
}

// `ply_binary` chooses for PLY only: exported STL is always binary (the compact form every
// slicer and viewer reads), OBJ and OFF are text anyway.
// The offset goes back into every format but STL (float only: it stays local).
MeshWriteOptions export_write_options(MeshFormat format, bool ply_binary, const Eigen::Vector3d& offset) {
  MeshWriteOptions options;
  options.binary = format == MeshFormat::kStl || ply_binary;
  if (format != MeshFormat::kStl) options.offset = offset;
  return options;
}

bool stl_in_local_frame(MeshFormat format, const Eigen::Vector3d& offset) {
  return format == MeshFormat::kStl && offset != Eigen::Vector3d::Zero();
}

class ExportStage : public Stage {
 public:
  const std::string& name() const override { return name_; }
  const SectionSchema& schema() const override { return export_schema(); }

  // Every export option is checked by its schema alone.
  void check(const Project&, IssueList*) const override {}

  std::vector<std::string> inputs(const Project& project, const Workspace& ws) const override {
    const ExportOptions options = decode(project);
    std::vector<std::string> in = {surface::surface_mesh_path(ws)};
    if (options.cloud) in.push_back(surface::surface_cloud_path(ws));
    return in;
  }

  std::vector<std::string> outputs(const Project& project, const Workspace& ws) const override {
    const ExportOptions options = decode(project);
    std::vector<std::string> out;
    for (MeshFormat f : options.formats) out.push_back(export_mesh_path(ws, f));
    if (options.cloud) out.push_back(export_cloud_path(ws));
    return out;
  }

  void run(StageContext& ctx) const override {
    const Workspace& ws = *ctx.workspace;
    const ExportOptions options = decode(*ctx.project);
    if (ctx.cancel != nullptr) ctx.cancel->check();
    MeshReport report;
    const TriangleMesh mesh = load_surface_mesh(ws, &report);
    const Eigen::Vector3d offset = preprocess::read_preprocess_offset(ws);

    std::string written;
    size_t done = 0;
    for (MeshFormat f : options.formats) {
      if (ctx.cancel != nullptr) ctx.cancel->check();
      write_mesh(export_mesh_path(ws, f), mesh, export_write_options(f, options.ply_binary, offset));
      written += (written.empty() ? "" : ", ") + std::string(mesh_format_name(f));
      if (stl_in_local_frame(f, offset)) {
        ctx.summary.push_back(stl_local_frame_note(offset));
        ctx.metrics["stl_local_frame"] = true;
      }
      if (ctx.progress != nullptr && *ctx.progress) {
        (*ctx.progress)(ProgressEvent{name_, mesh_format_name(f), ++done, options.formats.size()});
      }
    }
    ctx.metrics["mesh"] = mesh_report_yaml(report);
    YAML::Node formats(YAML::NodeType::Sequence);
    for (MeshFormat f : options.formats) formats.push_back(mesh_format_name(f));
    ctx.metrics["formats"] = formats;
    ctx.summary.push_back(mesh_report_brief(report));
    ctx.summary.push_back("wrote mesh as " +
                          (written.empty() ? std::string("no format (formats: [])") : written));

    if (options.cloud) {
      if (ctx.cancel != nullptr) ctx.cancel->check();
      const size_t points = export_cloud_file(ws, export_cloud_path(ws), options.color_by_scan);
      ctx.metrics["cloud_points"] = points;
      ctx.summary.push_back("wrote merged cloud: " + std::to_string(points) + " points" +
                            (options.color_by_scan ? ", coloured by scan" : ""));
    }
  }

 private:
  ExportOptions decode(const Project& project) const {
    return export_schema().decode_or_throw(project.stage_section(name_), project.file);
  }

  std::string name_ = kExportStageName;
};

}  // namespace

const Schema<ExportOptions>& export_schema() {
  static const Schema<ExportOptions> schema = [] {
    Schema<ExportOptions> s(
        kExportStageName,
        "Write the surface mesh (checked and cleaned) in the listed formats, and optionally "
        "the merged aligned cloud, into workspace/export.");
    using O = ExportOptions;
    s.choice_list("formats", &O::formats,
                  {{"ply", MeshFormat::kPly},
                   {"obj", MeshFormat::kObj},
                   {"off", MeshFormat::kOff},
                   {"stl", MeshFormat::kStl}},
                  "mesh files to write as workspace/export/mesh.<ext> (vertex normals in ply, obj, off)");
    s.option("ply_binary", &O::ply_binary, "PLY files binary little-endian (false: ascii)");
    s.option("cloud", &O::cloud, "also write the merged aligned cloud as workspace/export/cloud.ply");
    s.option("color_by_scan", &O::color_by_scan,
             "colour the exported cloud's points by scan (fixed palette)");
    return s;
  }();
  return schema;
}

std::unique_ptr<Stage> make_export_stage() { return std::make_unique<ExportStage>(); }

std::string export_mesh_path(const Workspace& ws, MeshFormat format) {
  return ws.file(kExportStageName, std::string("mesh.") + mesh_format_name(format));
}

std::string export_cloud_path(const Workspace& ws) { return ws.file(kExportStageName, "cloud.ply"); }

TriangleMesh load_surface_mesh(const Workspace& ws, MeshReport* report) {
  const std::string path = surface::surface_mesh_path(ws);
  if (!file_exists(path))
    throw StageError(kExportStageName, "the workspace has no mesh yet (" + path + "); " + kRunSurfaceFirst);
  TriangleMesh mesh = read_mesh(path);
  const MeshReport r = check_and_clean_mesh(mesh);
  if (report != nullptr) *report = r;
  return mesh;
}

MeshReport export_mesh_file(const Workspace& ws, const std::string& path, bool binary, bool* local_frame,
                            double scale, double decimate_error, size_t* faces_before) {
  const MeshFormat format = mesh_format_for(path);  // a bad extension fails before any work
  MeshReport report;
  TriangleMesh mesh = load_surface_mesh(ws, &report);
  if (faces_before != nullptr) *faces_before = mesh.face_count();
  if (decimate_error > 0) {
    surface::DecimateOptions d;
    d.max_error = decimate_error;
    const surface::DecimateReport r = surface::decimate_mesh(mesh, d);
    if (!r.ran) throw StageError(kExportStageName, "the mesh could not be decimated: " + r.why);
    surface::compute_vertex_normals(mesh);
    report = inspect_mesh(mesh);
  }
  const Eigen::Vector3d offset = preprocess::read_preprocess_offset(ws);
  MeshWriteOptions options = export_write_options(format, binary, offset);
  options.scale = scale;
  write_mesh(path, mesh, options);
  if (local_frame != nullptr) *local_frame = stl_in_local_frame(format, offset);
  return report;
}

std::string stl_local_frame_note(const Eigen::Vector3d& offset) {
  return "STL is in the local frame: its float coordinates cannot hold the coordinate offset [" +
         format_number(offset.x()) + ", " + format_number(offset.y()) + ", " + format_number(offset.z()) +
         "]; add it back to every vertex, or export PLY, OBJ or OFF";
}

size_t export_cloud_file(const Workspace& ws, const std::string& path, bool color_by_scan, double scale) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext != ".ply") throw IoError(path, "the cloud is written as PLY: use a .ply file name");
  if (!(scale > 0) || !std::isfinite(scale))
    throw IoError(path, "the export scale must be positive and finite, got " + std::to_string(scale));
  PlyData ply = read_surface_cloud(ws, color_by_scan);
  PlyElement& vertex = *ply.find("vertex");
  const Eigen::Vector3d offset = preprocess::read_preprocess_offset(ws);
  if (offset != Eigen::Vector3d::Zero()) {
    // Back in the files' frame: double, so the large coordinates keep their millimetres.
    const char* names[3] = {"x", "y", "z"};
    for (int k = 0; k < 3; ++k) {
      PlyProperty& p = *vertex.find(names[k]);
      p.type = PlyType::kFloat64;
      for (double& v : p.values) v += offset[k];
    }
  }
  if (scale != 1.0) {
    for (const char* name : {"x", "y", "z"})
      for (double& v : vertex.find(name)->values) v *= scale;
  }
  if (color_by_scan) {
    const std::vector<double> scans = vertex.find("scan")->values;
    std::array<PlyProperty, 3> rgb;
    const char* names[3] = {"red", "green", "blue"};
    for (int c = 0; c < 3; ++c) {
      vertex.properties.erase(std::remove_if(vertex.properties.begin(), vertex.properties.end(),
                                             [&](const PlyProperty& p) { return p.name == names[c]; }),
                              vertex.properties.end());
      rgb[c].name = names[c];
      rgb[c].type = PlyType::kUInt8;
      rgb[c].values.resize(vertex.count);
    }
    for (size_t i = 0; i < vertex.count; ++i) {
      const auto color = scan_color(static_cast<size_t>(std::max(0.0, scans[i])));
      for (int c = 0; c < 3; ++c) rgb[c].values[i] = color[c];
    }
    for (auto& p : rgb) vertex.properties.push_back(std::move(p));
  }
  ply.comments.push_back(std::string("scan2mesh merged aligned cloud") +
                         (color_by_scan ? ", coloured by scan" : "") +
                         (offset != Eigen::Vector3d::Zero() ? ", coordinate_offset added back" : "") +
                         (scale != 1.0 ? ", scaled by " + format_number(scale) : ""));
  write_ply(path, ply, PlyFormat::kBinaryLittleEndian);
  return vertex.count;
}

std::array<uint8_t, 3> scan_color(size_t scan) {
  constexpr double kGoldenRatioConjugate = 0.6180339887498949;
  const double hue = std::fmod(static_cast<double>(scan) * kGoldenRatioConjugate, 1.0);
  return hsv_to_rgb(hue, 0.7, 0.95);
}

YAML::Node mesh_report_yaml(const MeshReport& r) {
  YAML::Node n;
  n["vertices"] = r.vertices;
  n["faces"] = r.faces;
  n["degenerate_faces_removed"] = r.degenerate_faces_removed;
  n["duplicate_faces_removed"] = r.duplicate_faces_removed;
  n["unreferenced_vertices_removed"] = r.unreferenced_vertices_removed;
  n["faces_flipped"] = r.faces_flipped;
  n["boundary_edges"] = r.boundary_edges;
  n["non_manifold_edges"] = r.non_manifold_edges;
  n["non_manifold_vertices"] = r.non_manifold_vertices;
  n["components"] = r.components;
  n["closed"] = r.closed;
  n["manifold"] = r.manifold();
  return n;
}

std::string mesh_report_brief(const MeshReport& r) {
  std::string s = "mesh " + std::to_string(r.vertices) + " vertices, " + std::to_string(r.faces) +
                  " faces, " + std::to_string(r.components) +
                  (r.components == 1 ? " component, " : " components, ") +
                  (r.closed ? "closed" : std::to_string(r.boundary_edges) + " boundary edges") + ", ";
  if (r.manifold()) {
    s += "manifold";
  } else {
    s += "NOT manifold (" + std::to_string(r.non_manifold_edges) + " edges, " +
         std::to_string(r.non_manifold_vertices) + " vertices)";
  }
  const size_t removed =
      r.degenerate_faces_removed + r.duplicate_faces_removed + r.unreferenced_vertices_removed;
  if (removed > 0 || r.faces_flipped > 0) {
    s += "; cleaned: " + std::to_string(r.degenerate_faces_removed) + " degenerate and " +
         std::to_string(r.duplicate_faces_removed) + " duplicate faces, " +
         std::to_string(r.unreferenced_vertices_removed) + " unused vertices removed, " +
         std::to_string(r.faces_flipped) + " faces flipped";
  }
  return s;
}

}  // namespace s2m::exporter
