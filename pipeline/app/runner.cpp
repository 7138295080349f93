#include "pipeline/app/runner.h"

#include <omp.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <functional>
#include <thread>

#include "pipeline/app/workspace_lock.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "scan2mesh/version.h"

namespace fs = std::filesystem;

namespace s2m {

namespace {

// How a file is keyed in the manifest, so a moved project (or scan folder) whose files are
// unchanged stays up to date: a path inside the workspace relative to it, a scan file by the
// scan's name, anything else by its absolute path.
std::string record_path(const Project& project, const Workspace& ws, const std::string& path) {
  const fs::path rel = fs::path(path).lexically_relative(ws.root());
  if (!rel.empty() && rel.native().rfind("..", 0) != 0) return rel.string();
  for (const auto& scan : project.scans) {
    if (scan.path == path) return "scan:" + scan.name;
  }
  return path;
}

std::vector<std::pair<std::string, std::string>> digests(const Project& project, const Workspace& ws,
                                                         const std::vector<std::string>& paths) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& p : paths) out.emplace_back(record_path(project, ws, p), sha256_file(p));
  return out;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // Linux reports kilobytes
}

double process_cpu_seconds() {
  return static_cast<double>(std::clock()) / CLOCKS_PER_SEC;
}

// Why the stage's recorded outputs cannot be trusted, or "" when they can.
std::string stale_reason(const Project& project, const Workspace& ws, const Stage& stage, const StageRecord* r) {
  if (r == nullptr) return "not run";
  if (r->status == RecordStatus::kFailed) return "failed: " + r->message;
  if (r->status != RecordStatus::kDone) return "interrupted";
  if (r->version != kVersion) return "program version changed (" + r->version + " -> " + kVersion + ")";
  if (r->config_digest != stage_config_digest(project, stage)) return "config changed";

  const auto inputs = stage.inputs(project, ws);
  if (inputs.size() != r->inputs.size()) return "inputs changed (" + std::to_string(inputs.size()) + " files, was " +
                                                   std::to_string(r->inputs.size()) + ")";
  for (size_t i = 0; i < inputs.size(); ++i) {
    const std::string rec = record_path(project, ws, inputs[i]);
    if (rec != r->inputs[i].first) return "inputs changed (" + rec + ")";
    if (!file_exists(inputs[i])) return "input missing: " + rec;
    if (sha256_file(inputs[i]) != r->inputs[i].second) return "input changed: " + rec;
  }
  const auto outputs = stage.outputs(project, ws);
  if (outputs.size() != r->outputs.size()) return "outputs changed";
  for (size_t i = 0; i < outputs.size(); ++i) {
    const std::string rec = record_path(project, ws, outputs[i]);
    if (rec != r->outputs[i].first) return "outputs changed (" + rec + ")";
    if (!file_exists(outputs[i])) return "output missing: " + rec;
    if (sha256_file(outputs[i]) != r->outputs[i].second) return "output modified: " + rec;
  }
  return "";
}

StageState state_of(const StageRecord* r, const std::string& reason) {
  if (reason.empty()) return StageState::kDone;
  if (r == nullptr) return StageState::kNotRun;
  if (r->status == RecordStatus::kFailed) return StageState::kFailed;
  if (r->status == RecordStatus::kRunning) return StageState::kRunning;
  return StageState::kStale;
}

int stage_index(const std::vector<const Stage*>& stages, const std::string& name, const char* flag) {
  for (size_t i = 0; i < stages.size(); ++i)
    if (stages[i]->name() == name) return static_cast<int>(i);
  std::string known;
  for (const auto* s : stages) known += (known.empty() ? "" : ", ") + s->name();
  throw UsageError(flag, "unknown stage '" + name + "' (stages: " + known + ")");
}

}  // namespace

const char* state_name(StageState state) {
  switch (state) {
    case StageState::kDone: return "done";
    case StageState::kStale: return "stale";
    case StageState::kWaiting: return "waiting";
    case StageState::kNotRun: return "not run";
    case StageState::kFailed: return "failed";
    case StageState::kRunning: return "interrupted";
  }
  return "?";
}

std::string stage_config_digest(const Project& project, const Stage& stage) {
  std::string text = "stage=" + stage.name() + "\n";
  text += "seed=" + std::to_string(project.seed) + "\n";
  text += "units=" + project.units + "\n";
  // Only when set: the digests of projects without it stay as they were.
  if (project.coordinate_offset.given) text += "coordinate_offset=" + project.coordinate_offset.text() + "\n";
  for (const auto& s : project.scans) {
    text += "scan=" + s.name + "\n";
    // A changed prior pose changes what the registration starts from.
    if (s.initial_pose && stage.uses_prior_poses()) {
      text += "pose=";
      for (int k = 0; k < 16; ++k) text += format_number(s.initial_pose->matrix()(k / 4, k % 4)) + " ";
      text += "\n";
    }
  }
  text += stage.schema().canonical(project.stage_section(stage.name()));
  return sha256_text(text);
}

void check_project(const Project& project, const std::vector<const Stage*>& stages) {
  IssueList issues(project.file);
  for (const Stage* stage : stages) stage->check(project, &issues);
  if (issues.empty()) return;
  std::vector<ConfigIssue> sorted = issues.issues();
  std::stable_sort(sorted.begin(), sorted.end(), [](const ConfigIssue& a, const ConfigIssue& b) {
    return a.line != b.line ? a.line < b.line : a.column < b.column;
  });
  throw ConfigError(std::move(sorted));
}

int resolve_threads(const Project& project, int requested) {
  if (requested > 0) return requested;
  if (project.threads > 0) return project.threads;
  const unsigned hw = std::thread::hardware_concurrency();
  return hw > 0 ? static_cast<int>(hw) : 1;
}

std::vector<StageStatus> stage_statuses(const Project& project, const std::vector<const Stage*>& stages,
                                        const Manifest& manifest) {
  const Workspace ws(project.workspace);
  std::vector<StageStatus> out;
  std::string blocked_by;
  for (const Stage* stage : stages) {
    StageStatus s;
    s.stage = stage;
    s.record = manifest.find(stage->name());
    s.reason = stale_reason(project, ws, *stage, s.record);
    s.state = state_of(s.record, s.reason);
    if (s.state == StageState::kDone && !blocked_by.empty()) {
      // Its own files match; `run` redoes it only if the earlier stage's new outputs differ.
      s.state = StageState::kWaiting;
      s.reason = "on " + blocked_by + ": reruns only if its outputs change";
    }
    if (s.state != StageState::kDone && blocked_by.empty()) blocked_by = stage->name();
    out.push_back(std::move(s));
  }
  return out;
}

namespace {

// Throws StageError when a stage before `index` is not done: a stage run alone (--only, a
// scale-out job) must not consume stale or missing inputs. `advice`, when given, ends the message,
// followed by that stage's name.
void require_done_before(const Project& project, const std::vector<const Stage*>& stages,
                         const Manifest& manifest, int index, const std::string& how,
                         const std::string& advice = "") {
  const auto statuses = stage_statuses(project, stages, manifest);
  for (int i = 0; i < index; ++i) {
    if (statuses[i].state != StageState::kDone) {
      throw StageError(stages[index]->name(), "cannot run " + how + ": input stage " + stages[i]->name() +
                                                  " is " + state_name(statuses[i].state) + " (" +
                                                  statuses[i].reason + ")" + advice +
                                                  (advice.empty() ? "" : stages[i]->name()));
    }
  }
}

// Throws StageError when a stage before `index` has no done record: what a prepare or shard job
// checks. Their inputs' contents are the shard's key, which the join checks against the workspace
// (with require_done_before), so a job among many does not digest every earlier file again.
void require_recorded_before(const std::vector<const Stage*>& stages, const Manifest& manifest, int index,
                             const std::string& how) {
  for (int i = 0; i < index; ++i) {
    const StageRecord* r = manifest.find(stages[i]->name());
    if (r != nullptr && r->status == RecordStatus::kDone) continue;
    const std::string state = r == nullptr || r->status == RecordStatus::kUnknown
                                  ? std::string("not run")
                                  : record_status_name(r->status);
    throw StageError(stages[index]->name(), "cannot run " + how + ": input stage " + stages[i]->name() +
                                                " is " + state + " (run it first)");
  }
}

// What a stage's work gets: the project, the workspace, `threads` (set for OpenMP too), progress
// and cancellation, empty metrics.
StageContext job_context(const Project& project, const Workspace& ws, int threads,
                         const ProgressSink* progress, const CancelToken* cancel) {
  StageContext ctx;
  ctx.project = &project;
  ctx.workspace = &ws;
  ctx.threads = threads;
  ctx.progress = progress;
  ctx.cancel = cancel;
  ctx.metrics = YAML::Node(YAML::NodeType::Map);
  omp_set_num_threads(threads);
  return ctx;
}

// Runs `body` as the stage's work and records it in the manifest: "running" first (a killed run
// leaves nothing trusted), then done with the outputs' digests, or failed with the message.
// Returns false when the stage failed (the kFail event sent).
bool execute_stage(const Project& project, const Workspace& ws, const Stage& stage, Manifest& manifest,
                   const std::string& reason, int threads, const ProgressSink* progress,
                   const CancelToken* cancel, const RunnerEventSink& events,
                   const std::function<void(StageContext&)>& body) {
  StageRecord record;
  record.status = RecordStatus::kRunning;
  record.version = kVersion;
  record.config_digest = stage_config_digest(project, stage);
  record.started = utc_now();
  manifest.stages[stage.name()] = record;
  try {
    write_manifest(ws.manifest(), manifest);
  } catch (const IoError& e) {
    throw StageError(stage.name(), std::string("cannot start: ") + e.what());
  }
  if (events) events({RunnerEvent::kStart, stage.name(), reason, nullptr});

  StageContext ctx = job_context(project, ws, threads, progress, cancel);
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = process_cpu_seconds();
  try {
    record.inputs = digests(project, ws, stage.inputs(project, ws));
    body(ctx);
    const auto outputs = stage.outputs(project, ws);
    for (const auto& o : outputs) {
      if (!file_exists(o)) throw StageError(stage.name(), "did not write its output " + o);
    }
    record.outputs = digests(project, ws, outputs);
    record.status = RecordStatus::kDone;
  } catch (const std::exception& e) {
    record.status = RecordStatus::kFailed;
    record.message = e.what();
    // A StageError already names its stage; the record belongs to the stage anyway.
    const std::string prefix = stage.name() + ": ";
    while (record.message.rfind(prefix, 0) == 0) record.message.erase(0, prefix.size());
    if (dynamic_cast<const Cancelled*>(&e) != nullptr) record.message = "interrupted by the user";
  }
  record.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  record.cpu_seconds = process_cpu_seconds() - c0;
  record.peak_rss_mb = peak_rss_mb();
  record.summary = ctx.summary;
  record.metrics = ctx.metrics;
  manifest.stages[stage.name()] = record;
  try {
    write_manifest(ws.manifest(), manifest);
  } catch (const IoError& e) {
    // The record on disk still says running, so the stage reruns next time: say both things.
    throw StageError(stage.name(),
                     (record.status == RecordStatus::kDone ? std::string("finished") : record.message) +
                         "; then its record could not be written (" + e.what() +
                         "): it will run again next time");
  }
  if (record.status != RecordStatus::kDone) {
    if (events) events({RunnerEvent::kFail, stage.name(), record.message, &manifest.stages[stage.name()]});
    return false;
  }
  if (events) events({RunnerEvent::kFinish, stage.name(), "", &manifest.stages[stage.name()]});
  return true;
}

// The manifest under an exclusive lock, its damage reported, the temporaries of an interrupted
// run removed.
Manifest open_for_writing(const Project& project, const Workspace& ws, const RunnerEventSink& events) {
  Manifest manifest = read_manifest(ws.manifest());
  if (!manifest.damaged.empty() && events) {
    events({RunnerEvent::kNote, "",
            "warning: " + ws.manifest() + " is damaged (" + manifest.damaged +
                "): its records are ignored and every stage runs again"});
  }
  manifest.damaged.clear();
  manifest.project = project.name;
  return manifest;
}

// The digest a shard is made from: the stage's config and its inputs' contents, so a join never
// gathers shards of another config or of other inputs.
std::string shard_key(const Project& project, const Workspace& ws, const Stage& stage) {
  std::string text = stage_config_digest(project, stage) + "\n";
  std::vector<std::string> files = stage.inputs(project, ws);
  for (const auto& p : stage.prepare_outputs(project, ws)) files.push_back(p);
  for (const auto& [path, digest] : digests(project, ws, files)) text += path + " " + digest + "\n";
  return sha256_text(text);
}

constexpr const char* kShardKey = "scan2mesh_shard";

const Stage& shardable_stage(const std::vector<const Stage*>& stages, const std::string& name, int* index) {
  *index = stage_index(stages, name, "STAGE");
  const Stage& stage = *stages[*index];
  if (!stage.shardable()) {
    std::string which;
    for (const auto* s : stages)
      if (s->shardable()) which += (which.empty() ? "" : ", ") + s->name();
    throw UsageError("STAGE",
                     "stage " + name + " does not split into shards (stages that do: " + which + ")");
  }
  return stage;
}

void check_shard(int index, int count) {
  if (count < 1 || index < 0 || index >= count)
    throw UsageError("--shard", "shard " + std::to_string(index) + " of " + std::to_string(count) +
                                    ": expected 0 <= K < N");
}

}  // namespace

RunReport run_pipeline(const Project& project, const std::vector<const Stage*>& stages, const RunOptions& options,
                       const ProgressSink* progress, const CancelToken* cancel, const RunnerEventSink& events) {
  check_project(project, stages);
  const Workspace ws(project.workspace);
  int first = 0;
  int last = static_cast<int>(stages.size()) - 1;
  if (!options.only.empty()) {
    if (!options.from.empty() || !options.until.empty())
      throw UsageError("--only", "cannot be combined with --from or --until");
    first = last = stage_index(stages, options.only, "--only");
  }
  if (!options.from.empty()) first = stage_index(stages, options.from, "--from");
  if (!options.until.empty()) last = stage_index(stages, options.until, "--until");
  if (first > last)
    throw UsageError("--from", "stage " + options.from + " comes after --until " + options.until);

  // Held until the run returns: a second writer is refused at once, naming this process.
  const WorkspaceLock lock(ws.root(), WorkspaceLock::Mode::kExclusive);
  Manifest manifest = open_for_writing(project, ws, events);
  if (!options.only.empty())
    require_done_before(project, stages, manifest, first, "alone", "; run without --only, or with --until ");

  fs::create_directories(ws.root());
  const int removed = remove_temporaries(ws.root());
  if (removed > 0 && events) {
    events({RunnerEvent::kNote, "", "removed " + std::to_string(removed) + " temporary file(s) left by an interrupted run"});
  }

  RunReport report;
  const int threads = resolve_threads(project, options.threads);
  for (int i = first; i <= last; ++i) {
    const Stage& stage = *stages[i];
    const StageRecord* old = manifest.find(stage.name());
    std::string reason = stale_reason(project, ws, stage, old);
    const bool forced = options.force || !options.only.empty() || (!options.from.empty() && i >= first);
    if (reason.empty() && !forced) {
      ++report.skipped;
      if (events) events({RunnerEvent::kSkip, stage.name(), "up to date", old});
      continue;
    }
    if (reason.empty()) reason = "forced";
    const bool done = execute_stage(project, ws, stage, manifest, reason, threads, progress, cancel, events,
                                    [&](StageContext& ctx) { stage.run(ctx); });
    if (!done) {
      report.failed = true;
      report.cancelled = cancel != nullptr && cancel->requested();
      return report;
    }
    ++report.ran;
  }
  return report;
}

std::string shard_path(const Workspace& ws, const Stage& stage, int index, int count) {
  return ws.file(stage.name(), "shards/" + std::to_string(index) + "-of-" + std::to_string(count) + ".yaml");
}

void run_prepare_job(const Project& project, const std::vector<const Stage*>& stages, const std::string& name,
                     int threads, const ProgressSink* progress, const CancelToken* cancel) {
  check_project(project, stages);
  int at = 0;
  const Stage& stage = shardable_stage(stages, name, &at);
  const Workspace ws(project.workspace);
  if (stage.prepare_outputs(project, ws).empty())
    throw UsageError("STAGE", "stage " + name + " has nothing to prepare: run its shards");
  const WorkspaceLock lock(ws.root(), WorkspaceLock::Mode::kShared, WorkspaceLock::Wait::kYes);
  const Manifest manifest = read_manifest(ws.manifest());
  require_recorded_before(stages, manifest, at, "its prepare job");
  StageContext ctx = job_context(project, ws, resolve_threads(project, threads), progress, cancel);
  stage.prepare_shards(ctx);
}

void run_shard_job(const Project& project, const std::vector<const Stage*>& stages, const std::string& name,
                   int index, int count, int threads, const ProgressSink* progress,
                   const CancelToken* cancel) {
  check_project(project, stages);
  check_shard(index, count);
  int at = 0;
  const Stage& stage = shardable_stage(stages, name, &at);
  const Workspace ws(project.workspace);
  // Shared: the shards of a stage run side by side; a `run` (exclusive) is refused meanwhile.
  const WorkspaceLock lock(ws.root(), WorkspaceLock::Mode::kShared, WorkspaceLock::Wait::kYes);
  const Manifest manifest = read_manifest(ws.manifest());
  require_recorded_before(stages, manifest, at, "as a shard");

  StageContext ctx = job_context(project, ws, resolve_threads(project, threads), progress, cancel);
  const std::string key = shard_key(project, ws, stage);
  const std::string body = stage.run_shard(ctx, index, count);
  YAML::Emitter header;
  header << YAML::BeginMap << YAML::Key << kShardKey << YAML::Value << YAML::Flow << YAML::BeginMap;
  header << YAML::Key << "stage" << YAML::Value << stage.name();
  header << YAML::Key << "index" << YAML::Value << index;
  header << YAML::Key << "count" << YAML::Value << count;
  header << YAML::Key << "key" << YAML::Value << key;
  header << YAML::EndMap << YAML::EndMap;
  const std::string path = shard_path(ws, stage, index, count);
  fs::create_directories(fs::path(path).parent_path());
  atomic_write_text(path, std::string(header.c_str()) + "\n" + body);
}

RunReport run_join_job(const Project& project, const std::vector<const Stage*>& stages,
                       const std::string& name, int count, int threads, const ProgressSink* progress,
                       const CancelToken* cancel, const RunnerEventSink& events) {
  check_project(project, stages);
  const int at = stage_index(stages, name, "STAGE");
  const Stage& stage = *stages[at];
  const bool per_scan = !stage.shardable() && !stage.scan_steps(project).empty();
  if (per_scan && count != 0)
    throw UsageError("--shards",
                     "stage " + name + " has jobs per scan, not shards: join it without --shards");
  if (!per_scan) {
    int index = 0;
    shardable_stage(stages, name, &index);
    if (count < 1)
      throw UsageError("--shards", "the join of " + name + " needs --shards N, as its shards were run");
  }
  const Workspace ws(project.workspace);
  // A workflow's jobs wait for each other's locks: the next stage's jobs per scan may still be
  // reading when this join starts.
  const WorkspaceLock lock(ws.root(), WorkspaceLock::Mode::kExclusive, WorkspaceLock::Wait::kYes);
  Manifest manifest = open_for_writing(project, ws, events);
  require_done_before(project, stages, manifest, at, "as a join");
  const std::string key = per_scan ? std::string() : shard_key(project, ws, stage);
  const auto gather = [&](StageContext& ctx) {
    if (per_scan) {
      stage.join_scans(ctx);
      return;
    }
    std::vector<YAML::Node> shards;
    for (int k = 0; k < count; ++k) {
      const std::string path = shard_path(ws, stage, k, count);
      if (!file_exists(path))
        throw IoError(path, "no such shard: run shard " + std::to_string(k) + "/" + std::to_string(count) +
                                " of " + name + " first");
      YAML::Node root;
      try {
        root = YAML::LoadFile(path);
      } catch (const YAML::Exception& e) {
        throw IoError(path, "invalid YAML: " + e.msg, e.mark.is_null() ? 0 : e.mark.line + 1);
      }
      const YAML::Node h = root.IsMap() ? root[kShardKey] : YAML::Node();
      if (!h || !h.IsMap() || h["stage"].as<std::string>("") != name || h["index"].as<int>(-1) != k ||
          h["count"].as<int>(-1) != count)
        throw IoError(path,
                      "not shard " + std::to_string(k) + " of " + std::to_string(count) + " of " + name);
      if (h["key"].as<std::string>("") != key)
        throw IoError(path,
                      "made from another config or other inputs than the workspace's now: run it again");
      shards.push_back(root);
    }
    stage.join_shards(ctx, shards);
  };
  const std::string reason = per_scan ? "join of " + std::to_string(project.scans.size()) + " scans"
                                      : "join of " + std::to_string(count) + " shards";
  RunReport report;
  if (execute_stage(project, ws, stage, manifest, reason, resolve_threads(project, threads), progress, cancel,
                    events, gather)) {
    report.ran = 1;
  } else {
    report.failed = true;
    report.cancelled = cancel != nullptr && cancel->requested();
  }
  return report;
}

// The step named `step` of a stage with jobs per scan; UsageError naming the choices otherwise.
size_t scan_step_index(const Project& project, const std::vector<const Stage*>& stages, const Stage& stage,
                       const std::string& step) {
  const auto steps = stage.scan_steps(project);
  if (steps.empty()) {
    std::string which;
    for (const auto* s : stages)
      if (!s->scan_steps(project).empty()) which += (which.empty() ? "" : ", ") + s->name();
    throw UsageError("STAGE",
                     "stage " + stage.name() + " has no jobs per scan (stages that do: " + which + ")");
  }
  std::string names;
  for (size_t i = 0; i < steps.size(); ++i) {
    if (steps[i].name == step) return i;
    names += (i > 0 ? ", " : "") + steps[i].name;
  }
  throw UsageError("--step",
                   "stage " + stage.name() + " has no step '" + step + "' (its steps: " + names + ")");
}

void run_scan_job(const Project& project, const std::vector<const Stage*>& stages, const std::string& name,
                  const std::string& step, const std::string& scan, int threads, const ProgressSink* progress,
                  const CancelToken* cancel) {
  check_project(project, stages);
  const int at = stage_index(stages, name, "STAGE");
  const Stage& stage = *stages[at];
  const size_t index = scan_step_index(project, stages, stage, step);
  const auto it = std::find_if(project.scans.begin(), project.scans.end(),
                               [&](const ScanEntry& s) { return s.name == scan; });
  if (it == project.scans.end())
    throw UsageError("--scan", "no scan named '" + scan + "' in " + project.file);
  const Workspace ws(project.workspace);
  // Shared: the jobs of a step run side by side; a `run` (exclusive) is refused meanwhile. No
  // earlier stage need be recorded done: the job reads its scan's files of it (a missing one is an
  // IoError naming it), and may run before that stage's join; the join checks.
  const WorkspaceLock lock(ws.root(), WorkspaceLock::Mode::kShared, WorkspaceLock::Wait::kYes);
  StageContext ctx = job_context(project, ws, resolve_threads(project, threads), progress, cancel);
  stage.run_scan_step(ctx, index, *it);
}

void run_gather_job(const Project& project, const std::vector<const Stage*>& stages, const std::string& name,
                    const std::string& step, int threads, const ProgressSink* progress,
                    const CancelToken* cancel) {
  check_project(project, stages);
  const int at = stage_index(stages, name, "STAGE");
  const Stage& stage = *stages[at];
  const size_t index = scan_step_index(project, stages, stage, step);
  if (stage.scan_steps(project)[index].gather.empty())
    throw UsageError("--step",
                     "step " + step + " of " + name + " reads its scan's files alone: nothing to gather");
  const Workspace ws(project.workspace);
  const WorkspaceLock lock(ws.root(), WorkspaceLock::Mode::kShared, WorkspaceLock::Wait::kYes);
  const Manifest manifest = read_manifest(ws.manifest());
  require_done_before(project, stages, manifest, at, "as a gather job");
  StageContext ctx = job_context(project, ws, resolve_threads(project, threads), progress, cancel);
  stage.gather_scan_step(ctx, index);
}

}  // namespace s2m
