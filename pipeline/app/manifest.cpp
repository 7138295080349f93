#include "pipeline/app/manifest.h"

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"

namespace s2m {

namespace {

constexpr int kManifestFormat = 1;
// The last key of every manifest written: a file without it was cut short (or edited).
constexpr const char* kEndKey = "end_of_manifest";

void emit_digests(YAML::Emitter& out, const char* key, const std::vector<std::pair<std::string, std::string>>& list) {
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  for (const auto& [path, digest] : list) out << YAML::Key << path << YAML::Value << digest;
  out << YAML::EndMap;
}

std::vector<std::pair<std::string, std::string>> read_digests(const YAML::Node& node) {
  std::vector<std::pair<std::string, std::string>> list;
  if (!node || !node.IsMap()) return list;
  for (const auto& kv : node) list.emplace_back(kv.first.as<std::string>(), kv.second.as<std::string>());
  return list;
}

}  // namespace

const StageRecord* Manifest::find(const std::string& stage) const {
  const auto it = stages.find(stage);
  return it == stages.end() ? nullptr : &it->second;
}

Manifest read_manifest(const std::string& path) {
  Manifest m;
  if (!file_exists(path)) return m;
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    m.damaged = std::string("not valid YAML (") + e.what() + ")";
    return m;
  }
  try {
    if (!root.IsMap() || !root["scan2mesh_manifest"]) throw IoError(path, "not a scan2mesh manifest");
    if (root["scan2mesh_manifest"].as<int>() != kManifestFormat) {
      throw IoError(path, "manifest format " + root["scan2mesh_manifest"].as<std::string>() + " is not supported");
    }
    if (root["project"]) m.project = root["project"].as<std::string>();
    for (const auto& kv : root["stages"]) {
      const YAML::Node& n = kv.second;
      StageRecord r;
      const std::string status = n["status"].as<std::string>("");
      for (RecordStatus s : {RecordStatus::kRunning, RecordStatus::kDone, RecordStatus::kFailed})
        if (status == record_status_name(s)) r.status = s;
      r.version = n["version"].as<std::string>("");
      r.config_digest = n["config_digest"].as<std::string>("");
      r.inputs = read_digests(n["inputs"]);
      r.outputs = read_digests(n["outputs"]);
      r.started = n["started"].as<std::string>("");
      r.wall_seconds = n["wall_seconds"].as<double>(0.0);
      r.cpu_seconds = n["cpu_seconds"].as<double>(0.0);
      r.peak_rss_mb = n["peak_rss_mb"].as<double>(0.0);
      if (n["summary"]) r.summary = n["summary"].as<std::vector<std::string>>();
      if (n["metrics"]) r.metrics = n["metrics"];
      r.message = n["message"].as<std::string>("");
      m.stages[kv.first.as<std::string>()] = std::move(r);
    }
  } catch (const YAML::Exception& e) {
    m = Manifest();
    m.damaged = std::string("unreadable records (") + e.what() + ")";
    return m;
  }
  if (!root[kEndKey]) {
    // Nothing of a cut manifest is trusted: a record may have lost its last outputs.
    m = Manifest();
    m.damaged = "cut short: its last key is missing";
  }
  return m;
}

const char* record_status_name(RecordStatus status) {
  switch (status) {
    case RecordStatus::kRunning:
      return "running";
    case RecordStatus::kDone:
      return "done";
    case RecordStatus::kFailed:
      return "failed";
    case RecordStatus::kUnknown:
      break;
  }
  return "";
}

void write_manifest(const std::string& path, const Manifest& m) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "scan2mesh_manifest" << YAML::Value << kManifestFormat;
  out << YAML::Key << "project" << YAML::Value << m.project;
  out << YAML::Key << "stages" << YAML::Value << YAML::BeginMap;
  for (const auto& [name, r] : m.stages) {
    out << YAML::Key << name << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "status" << YAML::Value << record_status_name(r.status);
    out << YAML::Key << "version" << YAML::Value << r.version;
    out << YAML::Key << "config_digest" << YAML::Value << r.config_digest;
    emit_digests(out, "inputs", r.inputs);
    emit_digests(out, "outputs", r.outputs);
    out << YAML::Key << "started" << YAML::Value << r.started;
    out << YAML::Key << "wall_seconds" << YAML::Value << r.wall_seconds;
    out << YAML::Key << "cpu_seconds" << YAML::Value << r.cpu_seconds;
    out << YAML::Key << "peak_rss_mb" << YAML::Value << r.peak_rss_mb;
    out << YAML::Key << "summary" << YAML::Value << YAML::BeginSeq;
    for (const auto& s : r.summary) out << s;
    out << YAML::EndSeq;
    if (r.metrics && !r.metrics.IsNull()) out << YAML::Key << "metrics" << YAML::Value << r.metrics;
    if (!r.message.empty()) out << YAML::Key << "message" << YAML::Value << r.message;
    out << YAML::EndMap;
  }
  out << YAML::EndMap;
  out << YAML::Key << kEndKey << YAML::Value << true;
  out << YAML::EndMap;
  atomic_write_text(path, std::string(out.c_str()) + "\n");
}

}  // namespace s2m
