// write_simulated_project and write_mesh_ply (declared in simulator.h): simulated scans as a
// ready-to-run scan2mesh project. Separate from the ray caster so that code which only simulates
// does not pull in the file writers.
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <set>
#include <sstream>
#include <stdexcept>

#include "pipeline/core/conf.h"
#include "pipeline/core/files.h"
#include "pipeline/core/ply.h"
#include "pipeline/core/scan_io.h"
#include "tools/simulator/simulator.h"

namespace s2m {

namespace {

bool valid_file_name(const std::string& name) {
  if (name.empty() || name == "." || name == "..") return false;
  return std::all_of(name.begin(), name.end(), [](unsigned char ch) {
    return std::isalnum(ch) || ch == '_' || ch == '-' || ch == '.';
  });
}

}  // namespace

void write_mesh_ply(const std::string& path, const TriangleMesh& mesh) {
  PlyData ply;
  ply.comments.push_back("scan2mesh-sim reference mesh");
  PlyElement vertex;
  vertex.name = "vertex";
  vertex.count = mesh.vertices.size();
  for (int a = 0; a < 3; ++a) {
    PlyProperty p;
    p.name = std::string(1, "xyz"[a]);
    p.type = PlyType::kFloat64;
    p.values.reserve(mesh.vertices.size());
    for (const auto& v : mesh.vertices) p.values.push_back(v[a]);
    vertex.properties.push_back(std::move(p));
  }
  PlyElement face;
  face.name = "face";
  face.count = mesh.faces.size();
  PlyProperty indices;
  indices.name = "vertex_indices";
  indices.type = PlyType::kInt32;
  indices.is_list = true;
  indices.count_type = PlyType::kUInt8;
  indices.values.reserve(mesh.faces.size() * 3);
  indices.list_offsets.reserve(mesh.faces.size() + 1);
  indices.list_offsets.push_back(0);
  for (const auto& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) indices.values.push_back(f[k]);
    indices.list_offsets.push_back(static_cast<uint32_t>(indices.values.size()));
  }
  face.properties.push_back(std::move(indices));
  ply.elements.push_back(std::move(vertex));
  ply.elements.push_back(std::move(face));
  write_ply(path, ply, PlyFormat::kBinaryLittleEndian);
}

void write_simulated_project(const std::string& dir, const std::string& name,
                             const std::vector<SimulatedScan>& scans, const TriangleMesh* reference_mesh,
                             const std::vector<Eigen::Isometry3d>* initial_poses) {
  if (!valid_file_name(name)) {
    throw std::invalid_argument("project name '" + name +
                                "' may hold only letters, digits, '_', '-' and '.'");
  }
  if (scans.empty()) throw std::invalid_argument("no scans to write");
  if (initial_poses != nullptr && initial_poses->size() != scans.size()) {
    throw std::invalid_argument("initial poses: " + std::to_string(initial_poses->size()) + " given for " +
                                std::to_string(scans.size()) + " scans");
  }
  std::set<std::string> seen;
  for (const auto& s : scans) {
    if (!valid_file_name(s.name))
      throw std::invalid_argument("scan name '" + s.name + "' is not a plain file name");
    if (!seen.insert(s.name).second) throw std::invalid_argument("scan name '" + s.name + "' is used twice");
  }
  namespace fs = std::filesystem;
  const fs::path root(dir);
  ConfFile conf;
  for (const auto& s : scans) {
    write_point_cloud((root / "scans" / (s.name + ".ply")).string(), s.cloud);
    conf.entries.push_back(ConfEntry{s.name + ".ply", s.pose});
  }
  write_conf((root / "ground_truth.conf").string(), conf);
  if (initial_poses != nullptr) {
    ConfFile odometry;
    for (size_t i = 0; i < scans.size(); ++i)
      odometry.entries.push_back(ConfEntry{scans[i].name + ".ply", (*initial_poses)[i]});
    write_conf((root / "odometry.conf").string(), odometry);
  }
  if (reference_mesh != nullptr) write_mesh_ply((root / "reference.ply").string(), *reference_mesh);

  std::ostringstream yaml;
  yaml << "# Simulated by scan2mesh-sim: " << scans.size() << " scans with ground-truth poses.\n"
       << "name: " << name << "\n"
       << "workspace: work\n"
       << "scans:\n"
       << "  directory: scans\n"
       << "  glob: \"*.ply\"\n"
       << "ground_truth: ground_truth.conf\n";
  if (initial_poses != nullptr) yaml << "initial_poses: odometry.conf\n";
  if (reference_mesh != nullptr) yaml << "reference_mesh: reference.ply\n";
  atomic_write_text((root / "project.yaml").string(), yaml.str());
}

}  // namespace s2m
