// The project file: what scans to use, where the workspace is, and each stage's options (kept
// as YAML here and decoded by the stage's own Schema). Loading validates everything it can and
// reports all problems at once.
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "config/schema.h"

namespace s2m {

struct ScanEntry {
  std::string name;  // unique; default: file name without extension
  std::string path;  // absolute, ${ENV} expanded
  std::optional<Eigen::Isometry3d> initial_pose;  // scan -> world, from the scan entry or initial_poses
};

// What the readers subtract from every coordinate (docs/io.md, "Large coordinates"): none, a fixed
// vector, or `auto` (pipeline/core/coordinate_offset.h picks one from the first scan).
struct CoordinateOffset {
  bool given = false;                               // the project sets coordinate_offset
  bool automatic = false;                           // `auto`
  Eigen::Vector3d value = Eigen::Vector3d::Zero();  // the fixed offset (not automatic)
  std::string text() const;                         // "none", "auto" or "[x, y, z]"
};

struct Project {
  std::string file;       // absolute path of the project file
  std::string directory;  // its folder; relative paths in the file are relative to it
  std::string name;
  std::string workspace;  // absolute
  std::string units = "m";
  int threads = 0;        // 0 = all cores
  uint64_t seed = 1;      // every random choice in every stage derives from it
  CoordinateOffset coordinate_offset;  // subtracted by the readers; restored on export
  std::vector<ScanEntry> scans;       // in file order (directory+glob: sorted by name)
  std::string initial_poses_file;     // absolute, or "" (Stanford .conf)
  std::string ground_truth_file;      // absolute, or "" (Stanford .conf; evaluation only)
  std::string reference_mesh_file;    // absolute, or "" (evaluation only)
  std::string model_file;             // absolute, or "": the mesh the registered scans are fitted to
  YAML::Node stages;                  // the `stages` mapping as written (may be null)

  // The stage's section node (null when absent).
  YAML::Node stage_section(const std::string& stage) const;
  int scan_index(const std::string& name) const;  // -1 when absent
};

// Loads and validates a project. `stage_schemas` are the known stages, in pipeline order: their
// sections are validated, and an unknown stage name is an issue. Checks that scan files exist
// and names are unique. Throws ConfigError listing every issue (FILE:LINE:COL: message), or
// IoError when the project file itself cannot be read or parsed as YAML.
Project load_project(const std::string& path, const std::vector<const SectionSchema*>& stage_schemas);

// Expands ${VAR} and ${VAR:-default} in a path. Unset VAR without default: throws nothing,
// returns false and names the variable in *missing; a '${' without its '}': false, *missing "".
bool expand_env(const std::string& text, std::string* out, std::string* missing);

// The text of a commented project file for the scans in `scan_dir`, every stage's options
// spelled out with their defaults (lengths as `auto`). `initial_poses` is used only when not "".
std::string project_template(const std::string& project_name, const std::string& scan_dir,
                             const std::vector<std::string>& scan_files, const std::string& initial_poses,
                             const std::vector<const SectionSchema*>& stage_schemas);

// docs/config.md generated from the declarations (a test checks the committed file matches).
std::string config_reference_markdown(const std::vector<const SectionSchema*>& stage_schemas);

}  // namespace s2m
