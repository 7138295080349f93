// Loading and validating the project file: top-level keys, the scan list (explicit entries, or a
// directory and a glob), initial poses, and each stage's section checked by that stage's Schema.
#include "config/project.h"

#include <yaml-cpp/depthguard.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <system_error>

#include "config/project_keys.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/scan_io.h"
#include "pipeline/core/text.h"

namespace s2m {

namespace fs = std::filesystem;

namespace detail {

const std::vector<ProjectKey>& project_keys() {
  static const std::vector<ProjectKey> keys = {
      {"name", "string", "", true, "project name, shown by `status` and in reports"},
      {"workspace", "path", "work", false, "folder holding every stage's outputs and the manifest"},
      {"units", "string", "m", false, "unit of the scan coordinates; absolute lengths in `stages` use it"},
      {"threads", "integer >= 0", "0", false, "worker threads, 0 = all cores; results do not depend on it"},
      {"seed", "integer >= 0", "1", false, "seed of every random choice in every stage"},
      {"coordinate_offset", "[x, y, z] or auto", "none", false,
       "subtracted (in double) from every scan coordinate when read, added back on export: for "
       "georeferenced data; auto = from the first scan when its coordinates exceed 1e4 (docs/io.md)"},
      {"scans", "list or mapping", "", true, "the scans: a list of files or entries, or {directory, glob}"},
      {"initial_poses", "path", "none", false,
       "Stanford .conf with starting poses, matched to scans by file name"},
      {"ground_truth", "path", "none", false, "Stanford .conf with true poses (evaluation only)"},
      {"reference_mesh", "path", "none", false, "mesh to compare the result with (evaluation only)"},
      {"model", "path", "none", false,
       "mesh (PLY, OBJ, OFF, STL) the registered scans are fitted to: poses in its frame, each scan's "
       "deviation from it in global_relaxation/model.yaml"},
      {"stages", "mapping", "all defaults", false, "options per stage: stage name -> {option: value}"},
  };
  return keys;
}

}  // namespace detail

std::string CoordinateOffset::text() const {
  if (!given) return "none";
  if (automatic) return "auto";
  return "[" + format_number(value.x()) + ", " + format_number(value.y()) + ", " + format_number(value.z()) +
         "]";
}

namespace {

// Tolerance for a pose matrix to count as rigid; Stanford-style poses written with 15+ digits
// pass easily, a hand-typed rotation with 4 digits does not (and should not: it would shear).
constexpr double kRigidTolerance = 1e-6;
// A quaternion written by hand or with 6 digits (as in bun.conf) is normalised; one this far
// from unit length is more likely a typo than rounding.
constexpr double kQuaternionNormTolerance = 1e-3;

int line_of(const YAML::Node& node) { return node.Mark().line + 1; }

bool valid_env_name(const std::string& name) {
  if (name.empty() || std::isdigit(static_cast<unsigned char>(name[0]))) return false;
  return std::all_of(name.begin(), name.end(), [](unsigned char c) { return std::isalnum(c) || c == '_'; });
}

// Shell-style wildcard match of a whole file name: `*` any run, `?` one character. As in a
// shell, a leading dot must be matched explicitly, so "*" does not pick up hidden files.
bool glob_match(const std::string& pattern, const std::string& name) {
  if (!name.empty() && name[0] == '.' && (pattern.empty() || pattern[0] != '.')) return false;
  size_t p = 0, s = 0, star = std::string::npos, star_s = 0;
  while (s < name.size()) {
    if (p < pattern.size() && pattern[p] == '*') {
      star = p++;
      star_s = s;
    } else if (p < pattern.size() && (pattern[p] == '?' || pattern[p] == name[s])) {
      ++p;
      ++s;
    } else if (star != std::string::npos) {
      p = star + 1;
      s = ++star_s;
    } else {
      return false;
    }
  }
  while (p < pattern.size() && pattern[p] == '*') ++p;
  return p == pattern.size();
}

// Reads exactly `count` numbers from a flow or block list.
bool read_numbers(const YAML::Node& node, size_t count, std::vector<double>* out) {
  if (!node.IsSequence() || node.size() != count) return false;
  out->assign(count, 0.0);
  for (size_t i = 0; i < count; ++i) {
    if (!node[i].IsScalar() || !parse_double(node[i].Scalar(), &(*out)[i])) return false;
  }
  return true;
}

// Everything load_project needs while walking the file.
struct Loader {
  fs::path base;  // the project file's folder
  IssueList issues;

  Loader(fs::path b, const std::string& file) : base(std::move(b)), issues(file) {}

  // A path value: ${VAR} expanded, relative to the project folder, absolute and normalised.
  bool path(const YAML::Node& node, const std::string& what, std::string* out) {
    if (!node.IsScalar() || node.Scalar().empty()) {
      issues.add(node, what + ": expected a path, got " + describe(node));
      return false;
    }
    std::string expanded, missing;
    if (!expand_env(node.Scalar(), &expanded, &missing)) {
      if (missing.empty()) {
        issues.add(node, what + ": '" + node.Scalar() + "' has a '${' without its closing '}'");
      } else {
        issues.add(node, what + ": environment variable '" + missing + "' is not set (write ${" + missing +
                             ":-default} to give a default)");
      }
      return false;
    }
    if (expanded.empty()) {
      issues.add(node, what + ": '" + node.Scalar() + "' expands to an empty path");
      return false;
    }
    fs::path p(expanded);
    if (p.is_relative()) p = base / p;
    *out = p.lexically_normal().string();
    return true;
  }

  bool string(const YAML::Node& node, const std::string& what, std::string* out) {
    if (!node.IsScalar() || node.Scalar().empty()) {
      issues.add(node, what + ": expected a non-empty string, got " + describe(node));
      return false;
    }
    *out = node.Scalar();
    return true;
  }

  bool non_negative(const YAML::Node& node, const std::string& what, long long max, long long* out) {
    long long v = 0;
    if (!node.IsScalar() || !parse_int(node.Scalar(), &v)) {
      issues.add(node, what + ": expected an integer, got " + describe(node));
      return false;
    }
    if (v < 0 || v > max) {
      issues.add(node, what + ": must be " + (v < 0 ? ">= 0" : "at most " + std::to_string(max)) + ", got " +
                           node.Scalar());
      return false;
    }
    *out = v;
    return true;
  }

  // Checks that a mapping has only `allowed` keys, each once; returns them by name.
  std::map<std::string, YAML::Node> keys(const YAML::Node& map, const std::string& what,
                                         const std::vector<std::string>& allowed) {
    std::map<std::string, YAML::Node> found;
    std::map<std::string, int> key_line;
    for (const auto& kv : map) {
      const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : "";
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
        issues.add(kv.first, "unknown key '" + key + "' in " + what + did_you_mean(key, allowed));
        continue;
      }
      const auto [it, inserted] = key_line.emplace(key, line_of(kv.first));
      if (!inserted) {
        issues.add(kv.first, "duplicate key '" + key + "' in " + what + " (also at line " +
                                 std::to_string(it->second) + ")");
        continue;
      }
      found.emplace(key, kv.second);
    }
    return found;
  }

  std::optional<Eigen::Isometry3d> pose(const YAML::Node& node, const std::string& what);
};

std::optional<Eigen::Isometry3d> Loader::pose(const YAML::Node& node, const std::string& what) {
  if (!node.IsMap() || node.size() == 0) {
    issues.add(
        node,
        what +
            ": expected {translation: [x, y, z], quaternion: [x, y, z, w]} or {matrix: [16 numbers]}, got " +
            describe(node));
    return std::nullopt;
  }
  auto k = keys(node, what, {"translation", "quaternion", "matrix"});
  if (k.count("matrix")) {
    if (k.count("translation") || k.count("quaternion")) {
      issues.add(node, what + ": give either 'matrix' or 'translation'/'quaternion', not both");
      return std::nullopt;
    }
    const YAML::Node m = k.at("matrix");
    std::vector<double> v;
    if (!read_numbers(m, 16, &v)) {
      issues.add(m, what + ".matrix: expected a list of 16 numbers (4x4, row-major), got " + describe(m));
      return std::nullopt;
    }
    Eigen::Matrix4d matrix;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) matrix(r, c) = v[4 * r + c];
    const Eigen::Matrix3d rotation = matrix.topLeftCorner<3, 3>();
    const double orthonormal_error =
        (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    const double last_row_error = (matrix.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff();
    const double det = rotation.determinant();
    std::string why;
    if (last_row_error > kRigidTolerance) {
      why = "the last row must be 0 0 0 1";
    } else if (orthonormal_error > kRigidTolerance) {
      why =
          "its rotation part is not orthonormal (max |R^T R - I| = " + format_number(orthonormal_error) + ")";
    } else if (std::abs(det - 1.0) > kRigidTolerance) {
      why = "its rotation part has determinant " + format_number(det) +
            (det < 0 ? " (a reflection)" : ", not 1");
    }
    if (!why.empty()) {
      issues.add(m, what + ".matrix: not a rigid transform: " + why);
      return std::nullopt;
    }
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = rotation;
    pose.translation() = matrix.topRightCorner<3, 1>();
    return pose;
  }
  // Either part may be left out: no translation is the origin, no quaternion the identity.
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  bool ok = true;
  std::vector<double> v;
  if (k.count("translation")) {
    const YAML::Node n = k.at("translation");
    if (read_numbers(n, 3, &v)) {
      t = Eigen::Vector3d(v[0], v[1], v[2]);
    } else {
      issues.add(n, what + ".translation: expected a list of 3 numbers, got " + describe(n));
      ok = false;
    }
  }
  if (k.count("quaternion")) {
    const YAML::Node n = k.at("quaternion");
    if (!read_numbers(n, 4, &v)) {
      issues.add(n, what + ".quaternion: expected a list of 4 numbers [x, y, z, w], got " + describe(n));
      ok = false;
    } else {
      q = Eigen::Quaterniond(v[3], v[0], v[1], v[2]);  // Eigen's constructor takes w first
      const double norm = q.norm();
      if (std::abs(norm - 1.0) > kQuaternionNormTolerance) {
        issues.add(n, what + ".quaternion: must have unit length, got norm " + format_number(norm));
        ok = false;
      } else {
        q.normalize();
      }
    }
  }
  if (!ok || k.empty()) return std::nullopt;
  return pose_from_conf(t, q);
}

// One scan while loading, with the nodes that locate its issues.
struct RawScan {
  ScanEntry entry;
  YAML::Node name_at;  // where a name problem is reported
  bool pose_in_entry = false;
};

void list_scans(Loader* ld, const YAML::Node& list, std::vector<RawScan>* out) {
  for (size_t i = 0; i < list.size(); ++i) {
    const YAML::Node item = list[i];
    const std::string what = "scans[" + std::to_string(i) + "]";
    RawScan raw;
    bool ok = true;  // keep checking a broken entry, so that all its issues are reported
    YAML::Node file_node;
    if (item.IsScalar()) {
      file_node.reset(item);
    } else if (item.IsMap()) {
      auto k = ld->keys(item, what, {"file", "name", "pose"});
      if (!k.count("file")) {
        ld->issues.add(item, what + ": missing 'file'");
        continue;
      }
      file_node.reset(k.at("file"));
      if (k.count("name")) {
        raw.name_at.reset(k.at("name"));
        ok = ld->string(k.at("name"), what + ".name", &raw.entry.name) && ok;
      }
      if (k.count("pose")) {
        raw.pose_in_entry = true;
        raw.entry.initial_pose = ld->pose(k.at("pose"), what + ".pose");
        ok = raw.entry.initial_pose.has_value() && ok;
      }
    } else {
      ld->issues.add(item, what + ": expected a file path or {file, name, pose}, got " + describe(item));
      continue;
    }
    if (!ld->path(file_node, what, &raw.entry.path)) continue;
    std::error_code ec;
    if (!fs::exists(raw.entry.path, ec)) {
      ld->issues.add(file_node, "scan file not found: " + raw.entry.path);
      continue;
    }
    if (!fs::is_regular_file(raw.entry.path, ec)) {
      ld->issues.add(file_node, "scan file is not a regular file: " + raw.entry.path);
      continue;
    }
    if (!is_point_cloud_file(raw.entry.path)) {
      ld->issues.add(file_node, std::string("not a point cloud file (expected ") + kScanExtensions +
                                    "): " + raw.entry.path);
      continue;
    }
    if (!ok) continue;
    if (raw.entry.name.empty()) {
      raw.entry.name = fs::path(raw.entry.path).stem().string();
      raw.name_at.reset(file_node);
    }
    out->push_back(std::move(raw));
  }
}

void directory_scans(Loader* ld, const YAML::Node& map, std::vector<RawScan>* out) {
  auto k = ld->keys(map, "scans", {"directory", "glob"});
  if (!k.count("directory")) {
    ld->issues.add(
        map, "scans: expected a list of scans or {directory: DIR, glob: PATTERN}; 'directory' is missing");
    return;
  }
  const YAML::Node dir_node = k.at("directory");
  std::string dir;
  if (!ld->path(dir_node, "scans.directory", &dir)) return;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    ld->issues.add(dir_node, "scan directory not found: " + dir);
    return;
  }
  std::string pattern;
  YAML::Node at;
  at.reset(dir_node);
  if (k.count("glob")) {
    at.reset(k.at("glob"));
    if (!ld->string(k.at("glob"), "scans.glob", &pattern)) return;
  }
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file(ec)) continue;
    const std::string name = e.path().filename().string();
    // Hidden files (".x.ply", editor backups) are left out unless the pattern names them; so are
    // meshes (.obj, .stl), which a scan folder may hold as references.
    const bool match =
        pattern.empty() ? name[0] != '.' && is_point_format_file(name) : glob_match(pattern, name);
    if (match) files.push_back(e.path());
  }
  if (ec) {
    ld->issues.add(dir_node, "cannot list scan directory " + dir + ": " + ec.message());
    return;
  }
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return a.filename().string() < b.filename().string();
  });
  if (files.empty()) {
    ld->issues.add(at, pattern.empty()
                           ? std::string("no point cloud files (") + kPointFormatExtensions + ") in " + dir
                           : "no file in " + dir + " matches '" + pattern + "'");
    return;
  }
  for (const auto& f : files) {
    RawScan raw;
    raw.entry.path = f.lexically_normal().string();
    raw.entry.name = f.stem().string();
    raw.name_at.reset(at);
    out->push_back(std::move(raw));
  }
}

void check_names(Loader* ld, const std::vector<RawScan>& scans) {
  std::map<std::string, int> first_line;
  for (const auto& s : scans) {
    const std::string& name = s.entry.name;
    // Names become file names in the workspace (e.g. preprocess/<name>.ply).
    if (name == "." || name == ".." || name.find_first_of("/\\") != std::string::npos) {
      ld->issues.add(s.name_at, "scan name '" + name + "' cannot be used as a file name");
      continue;
    }
    const auto [it, inserted] = first_line.emplace(name, line_of(s.name_at));
    if (!inserted) {
      ld->issues.add(s.name_at,
                     "duplicate scan name '" + name + "' (also at line " + std::to_string(it->second) + ")");
    }
  }
}

// Gives each scan named in the conf its pose. A pose written in the scan's own entry wins: it is
// the more specific statement. Conf entries for other files are ignored (a conf for the full
// data set can serve a project on some of its scans), but a conf naming none is surely wrong.
void apply_initial_poses(Loader* ld, const YAML::Node& at, const std::string& conf_path,
                         std::vector<RawScan>* scans) {
  ConfFile conf;
  try {
    conf = read_conf(conf_path);
  } catch (const IoError& e) {
    ld->issues.add(at, std::string("initial_poses: ") + e.what());
    return;
  }
  std::vector<int> posed_by(scans->size(), -1);
  int matched = 0;
  for (size_t c = 0; c < conf.entries.size(); ++c) {
    const std::string key = fs::path(conf.entries[c].file).filename().string();
    std::vector<size_t> hits;
    for (size_t s = 0; s < scans->size(); ++s) {
      const fs::path file = fs::path((*scans)[s].entry.path).filename();
      if (key == file.string() || key == file.stem().string()) hits.push_back(s);
    }
    if (hits.empty()) continue;
    ++matched;
    if (hits.size() > 1) {
      std::string names;
      for (size_t h : hits) names += (names.empty() ? "'" : ", '") + (*scans)[h].entry.name + "'";
      ld->issues.add(at, "initial_poses: '" + key + "' matches several scans (" + names + ")");
      continue;
    }
    RawScan& scan = (*scans)[hits[0]];
    if (posed_by[hits[0]] >= 0) {
      ld->issues.add(at, "initial_poses: scan '" + scan.entry.name + "' is listed twice in " + conf_path);
      continue;
    }
    posed_by[hits[0]] = static_cast<int>(c);
    if (!scan.pose_in_entry) scan.entry.initial_pose = conf.entries[c].pose;
  }
  if (matched == 0) ld->issues.add(at, "initial_poses: " + conf_path + " names no scan of this project");
}

// An existing regular file for an optional key (initial_poses, ground_truth, reference_mesh).
bool existing_file(Loader* ld, const YAML::Node& node, const std::string& key, const std::string& label,
                   std::string* out) {
  if (!ld->path(node, key, out)) return false;
  std::error_code ec;
  if (!fs::is_regular_file(*out, ec)) {
    ld->issues.add(node, label + " not found: " + *out);
    out->clear();
    return false;
  }
  return true;
}

void check_stages(Loader* ld, const YAML::Node& stages, const std::vector<const SectionSchema*>& schemas) {
  if (stages.IsNull()) return;
  if (!stages.IsMap()) {
    ld->issues.add(stages, "stages: expected a mapping of stage name -> options, got " + describe(stages));
    return;
  }
  std::vector<std::string> names;
  for (const SectionSchema* s : schemas) names.push_back(s->section());
  std::map<std::string, int> seen;
  for (const auto& kv : stages) {
    const std::string name = kv.first.IsScalar() ? kv.first.Scalar() : "";
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) {
      ld->issues.add(kv.first, "unknown stage '" + name + "' in stages" + did_you_mean(name, names));
      continue;
    }
    const auto [first, inserted] = seen.emplace(name, line_of(kv.first));
    if (!inserted) {
      ld->issues.add(kv.first, "duplicate stage '" + name + "' in stages (also at line " +
                                   std::to_string(first->second) + ")");
      continue;
    }
    schemas[it - names.begin()]->validate(kv.second, "stages." + name, &ld->issues);
  }
}

// Issues in file order read best; unlocated ones (line 0) first.
// yaml-cpp takes a quoted scalar whose closing quote is missing up to the end of the file,
// swallowing every later key. Reports each quoted scalar that has no closing quote.
void check_quotes(const std::string& text, const YAML::Node& node, IssueList* issues) {
  if (node.IsMap()) {
    for (const auto& kv : node) {
      check_quotes(text, kv.first, issues);
      check_quotes(text, kv.second, issues);
    }
  } else if (node.IsSequence()) {
    for (const auto& item : node) check_quotes(text, item, issues);
  } else if (node.IsScalar()) {
    const YAML::Mark mark = node.Mark();
    if (mark.is_null() || mark.pos < 0 || static_cast<size_t>(mark.pos) >= text.size()) return;
    const char quote = text[static_cast<size_t>(mark.pos)];
    if (quote != '"' && quote != '\'') return;
    for (size_t i = static_cast<size_t>(mark.pos) + 1; i < text.size(); ++i) {
      if (quote == '"' && text[i] == '\\') {
        ++i;  // an escaped character
      } else if (text[i] == quote) {
        if (quote == '\'' && i + 1 < text.size() && text[i + 1] == '\'') {
          ++i;  // '' is a quote inside a single-quoted scalar
        } else {
          return;
        }
      }
    }
    issues->add(node, std::string("invalid YAML: this ") + (quote == '"' ? "double" : "single") +
                          "-quoted string has no closing quote (it runs to the end of the file)");
  }
}

[[noreturn]] void throw_sorted(const IssueList& issues) {
  std::vector<ConfigIssue> sorted = issues.issues();
  std::stable_sort(sorted.begin(), sorted.end(), [](const ConfigIssue& a, const ConfigIssue& b) {
    return a.line != b.line ? a.line < b.line : a.column < b.column;
  });
  throw ConfigError(std::move(sorted));
}

}  // namespace

YAML::Node Project::stage_section(const std::string& stage) const {
  if (!stages || !stages.IsMap()) return YAML::Node();
  for (const auto& kv : stages) {
    if (kv.first.IsScalar() && kv.first.Scalar() == stage) return kv.second;
  }
  return YAML::Node();
}

int Project::scan_index(const std::string& scan_name) const {
  for (size_t i = 0; i < scans.size(); ++i)
    if (scans[i].name == scan_name) return static_cast<int>(i);
  return -1;
}

bool expand_env(const std::string& text, std::string* out, std::string* missing) {
  std::string result;
  size_t i = 0;
  while (i < text.size()) {
    if (text.compare(i, 2, "${") != 0) {
      result += text[i++];
      continue;
    }
    // Find the closing brace; a default may itself hold ${...}.
    int depth = 1;
    size_t j = i + 2;
    for (; j < text.size() && depth > 0; ++j) {
      if (text.compare(j, 2, "${") == 0) {
        ++depth;
        ++j;
      } else if (text[j] == '}') {
        --depth;
      }
    }
    if (depth != 0) {  // unterminated: most likely a typo, which would become a folder name
      missing->clear();
      return false;
    }
    const std::string body = text.substr(i + 2, j - 1 - (i + 2));
    const size_t sep = body.find(":-");
    const std::string name = body.substr(0, sep);
    if (!valid_env_name(name)) {  // e.g. "${}" or "${a b}": not a reference either
      result += text.substr(i, j - i);
      i = j;
      continue;
    }
    const char* value = std::getenv(name.c_str());
    if (sep == std::string::npos) {
      if (value == nullptr) {
        if (missing != nullptr) *missing = name;
        return false;
      }
      result += value;
    } else if (value != nullptr && *value != '\0') {
      result += value;
    } else {  // as in the shell, ${VAR:-x} also replaces a set but empty VAR
      std::string fallback;
      if (!expand_env(body.substr(sep + 2), &fallback, missing)) return false;
      result += fallback;
    }
    i = j;
  }
  *out = result;
  return true;
}

Project load_project(const std::string& path, const std::vector<const SectionSchema*>& stage_schemas) {
  const fs::path file = fs::absolute(path).lexically_normal();
  std::error_code ec;
  if (!fs::exists(file, ec)) throw IoError(file.string(), "no such file");
  if (fs::is_directory(file, ec)) throw IoError(file.string(), "is a folder, not a project file");
  std::string text;
  try {
    text = read_text_file(file.string());
  } catch (const IoError&) {
    throw IoError(file.string(), "cannot be read");
  }
  YAML::Node root;
  {
    IssueList syntax(file.string());
    if (const size_t nul = text.find('\0'); nul != std::string::npos) {
      const auto line = static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(nul), '\n'));
      const size_t line_start = text.rfind('\n', nul);
      const int column = static_cast<int>(nul - (line_start == std::string::npos ? 0 : line_start + 1));
      syntax.add(line + 1, column + 1, "invalid YAML: a NUL byte (is this a binary file?)");
      syntax.throw_if_any();
    }
    try {
      root = YAML::Load(text);
    } catch (const YAML::Exception& e) {
      std::string message = "invalid YAML: " + e.msg;
      if (dynamic_cast<const YAML::DeepRecursion*>(&e) != nullptr) message = "invalid YAML: nested too deeply";
      if (e.mark.is_null()) {
        syntax.add_unlocated(message);
      } else {
        // YAML indents with spaces only; say so when the line's indentation holds a tab.
        size_t start = 0;
        for (int l = 0; l < e.mark.line && start != std::string::npos; ++l) start = text.find('\n', start) + 1;
        if (start != std::string::npos && start <= text.size()) {
          const size_t indent_end = text.find_first_not_of(" \t", start);
          if (text.substr(start, indent_end - start).find('\t') != std::string::npos)
            message += " (a tab in the indentation: YAML indents with spaces)";
        }
        syntax.add(e.mark.line + 1, e.mark.column + 1, message);
      }
      syntax.throw_if_any();
    }
    check_quotes(text, root, &syntax);
    syntax.throw_if_any();
  }

  Project project;
  project.file = file.string();
  project.directory = file.parent_path().string();
  Loader ld(file.parent_path(), project.file);
  if (!root || root.IsNull()) {
    ld.issues.add_unlocated("the project file is empty; it needs at least 'name' and 'scans'");
    throw_sorted(ld.issues);
  }
  if (!root.IsMap()) {
    ld.issues.add(root,
                  "expected a mapping of project keys (name, scans, stages, ...), got " + describe(root));
    throw_sorted(ld.issues);
  }

  std::vector<std::string> known;
  for (const auto& k : detail::project_keys()) known.push_back(k.name);
  auto values = ld.keys(root, "the project file", known);
  for (const auto& k : detail::project_keys()) {
    if (k.required && !values.count(k.name)) ld.issues.add_unlocated("missing required key '" + k.name + "'");
  }
  auto has = [&](const char* key) { return values.count(key) > 0; };

  if (has("name")) ld.string(values.at("name"), "name", &project.name);
  if (has("workspace")) {
    ld.path(values.at("workspace"), "workspace", &project.workspace);
  } else {
    project.workspace = (file.parent_path() / "work").lexically_normal().string();
  }
  if (has("units")) ld.string(values.at("units"), "units", &project.units);
  long long v = 0;
  if (has("threads") && ld.non_negative(values.at("threads"), "threads", 1 << 16, &v)) {
    project.threads = static_cast<int>(v);
  }
  if (has("seed") && ld.non_negative(values.at("seed"), "seed", std::numeric_limits<long long>::max(), &v)) {
    project.seed = static_cast<uint64_t>(v);
  }
  if (has("coordinate_offset")) {
    const YAML::Node node = values.at("coordinate_offset");
    std::vector<double> xyz;
    if (node.IsScalar() && node.Scalar() == "auto") {
      project.coordinate_offset.given = true;
      project.coordinate_offset.automatic = true;
    } else if (read_numbers(node, 3, &xyz)) {
      project.coordinate_offset.given = true;
      project.coordinate_offset.value = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
    } else {
      ld.issues.add(node, "coordinate_offset: expected [x, y, z] (3 numbers) or auto, got " +
                              (node.IsSequence() ? "a list of " + std::to_string(node.size()) + " items"
                                                 : describe(node)));
    }
  }

  std::vector<RawScan> scans;
  if (has("scans")) {
    const YAML::Node node = values.at("scans");
    if (node.IsSequence()) {
      if (node.size() == 0) ld.issues.add(node, "scans: the list is empty");
      list_scans(&ld, node, &scans);
    } else if (node.IsMap()) {
      directory_scans(&ld, node, &scans);
    } else {
      ld.issues.add(
          node, "scans: expected a list of scans or {directory: DIR, glob: PATTERN}, got " + describe(node));
    }
  }
  check_names(&ld, scans);

  if (has("initial_poses") &&
      existing_file(&ld, values.at("initial_poses"), "initial_poses", "initial poses file",
                    &project.initial_poses_file) &&
      !scans.empty()) {
    apply_initial_poses(&ld, values.at("initial_poses"), project.initial_poses_file, &scans);
  }
  if (has("ground_truth")) {
    existing_file(&ld, values.at("ground_truth"), "ground_truth", "ground truth file",
                  &project.ground_truth_file);
  }
  if (has("reference_mesh")) {
    existing_file(&ld, values.at("reference_mesh"), "reference_mesh", "reference mesh",
                  &project.reference_mesh_file);
  }
  if (has("model") && existing_file(&ld, values.at("model"), "model", "model mesh", &project.model_file)) {
    const std::string ext = lower_extension(project.model_file);
    if (ext != ".ply" && ext != ".obj" && ext != ".off" && ext != ".stl") {
      ld.issues.add(values.at("model"),
                    "model: '" + project.model_file + "' is not a mesh file (.ply, .obj, .off, .stl)");
    }
  }
  if (has("stages")) {
    check_stages(&ld, values.at("stages"), stage_schemas);
    project.stages.reset(values.at("stages"));
  }

  if (!ld.issues.empty()) throw_sorted(ld.issues);
  for (auto& s : scans) project.scans.push_back(std::move(s.entry));
  return project;
}

}  // namespace s2m
