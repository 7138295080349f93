// The export stage: the surface mesh, checked and cleaned, in the formats the project lists
// (workspace/export/mesh.<ext>), and optionally the merged aligned cloud coloured by scan. The
// writing functions are shared with `scan2mesh export --mesh/--cloud`.
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "config/vocabulary.h"
#include "pipeline/core/mesh.h"
#include "pipeline/core/mesh_check.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/stage/stage.h"

namespace s2m::exporter {

inline constexpr const char* kExportStageName = "export";

struct ExportOptions {
  std::vector<MeshFormat> formats{MeshFormat::kPly};  // mesh files written into workspace/export
  bool ply_binary = true;                             // PLY as binary little-endian (false: ascii)
  bool cloud = false;          // also write the merged aligned cloud, workspace/export/cloud.ply
  bool color_by_scan = false;  // give the cloud's points one colour per scan
};

const Schema<ExportOptions>& export_schema();

std::unique_ptr<Stage> make_export_stage();

// Where the stage writes: workspace/export/mesh.<ext> and workspace/export/cloud.ply.
std::string export_mesh_path(const Workspace& ws, MeshFormat format);
std::string export_cloud_path(const Workspace& ws);

// The surface stage's mesh, read and cleaned by check_and_clean_mesh (the report says what was
// found and removed). Throws StageError("export", "... run the surface stage first") when the
// workspace has no mesh yet, IoError when the file is unreadable.
TriangleMesh load_surface_mesh(const Workspace& ws, MeshReport* report);

// load_surface_mesh, then writes `path` in the format of its extension (binary applies to PLY;
// STL is always binary). Returns the report. With a coordinate offset (read_preprocess_offset)
// the vertices get it back in double (PLY double x y z, OBJ/OFF full digits); STL cannot hold
// it and is written in the local frame, saying so in *local_frame (false otherwise). `scale`
// multiplies the vertices after the offset (a change of units, unit_scale in units.h).
// `decimate_error` > 0 first decimates the mesh within that distance of its vertices (scan units;
// surface/decimate.h), recomputes its normals, and returns the report of the mesh written, with
// the faces before in *faces_before when given.
MeshReport export_mesh_file(const Workspace& ws, const std::string& path, bool binary,
                            bool* local_frame = nullptr, double scale = 1.0, double decimate_error = 0,
                            size_t* faces_before = nullptr);

// The note an STL export in the local frame comes with, naming the offset left out.
std::string stl_local_frame_note(const Eigen::Vector3d& offset);

// Writes the surface stage's merged cloud (x y z nx ny nz float, scan ushort) to `path` (.ply,
// binary), adding red/green/blue from scan_color() when `color_by_scan`. With a coordinate offset
// x y z become double with the offset added back; `scale` then multiplies x y z (a change of
// units). Returns the point count. Throws StageError when the workspace has no merged cloud yet,
// IoError when `path` is not .ply or the scale is not positive and finite.
size_t export_cloud_file(const Workspace& ws, const std::string& path, bool color_by_scan,
                         double scale = 1.0);

// A fixed palette: scan i gets hue i x golden ratio (mod 1) at fixed saturation and value, so
// neighbouring scans differ strongly and the colours never depend on the number of scans.
std::array<uint8_t, 3> scan_color(size_t scan);

// The report as a YAML map (for manifests and summaries) and as one line for people.
YAML::Node mesh_report_yaml(const MeshReport& report);
std::string mesh_report_brief(const MeshReport& report);

}  // namespace s2m::exporter
