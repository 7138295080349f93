// workspace/manifest.yaml: what each stage produced, from what, with which config and program
// version, how long it took and its key figures. The runner trusts a stage's outputs only through
// this record; it is rewritten atomically after the outputs are in place.
#pragma once

#include <yaml-cpp/yaml.h>

#include <map>
#include <string>
#include <utility>
#include <vector>

namespace s2m {

// What a stage record says of its run; text only in the file ("running", "done", "failed").
enum class RecordStatus {
  kUnknown,  // missing or unrecognised in the file: not trusted, like an interrupted run
  kRunning,  // started and not finished (killed, or being written now)
  kDone,
  kFailed,
};
const char* record_status_name(RecordStatus status);  // "" for kUnknown

struct StageRecord {
  RecordStatus status = RecordStatus::kUnknown;
  std::string version;         // program version that produced it
  std::string config_digest;   // SHA-256 of the stage's canonical config
  std::vector<std::pair<std::string, std::string>> inputs;   // path -> SHA-256 of content
  std::vector<std::pair<std::string, std::string>> outputs;  // path -> SHA-256 of content
  std::string started;         // UTC, ISO 8601
  double wall_seconds = 0;
  double cpu_seconds = 0;
  double peak_rss_mb = 0;      // the process's peak resident memory when the stage ended
  std::vector<std::string> summary;  // one-line key figures
  YAML::Node metrics;          // stage-specific figures
  std::string message;         // why it failed
};

struct Manifest {
  std::string project;
  std::map<std::string, StageRecord> stages;
  // Why the file on disk could not be trusted (cut short, not YAML); its records are dropped, so
  // every stage runs again. "" for a sound (or missing) manifest.
  std::string damaged;

  const StageRecord* find(const std::string& stage) const;
};

// A missing manifest reads as empty; a damaged one as empty with `damaged` set. Throws IoError
// for a YAML file that is not a scan2mesh manifest (the workspace may be the wrong folder).
Manifest read_manifest(const std::string& path);
void write_manifest(const std::string& path, const Manifest& manifest);

}  // namespace s2m
