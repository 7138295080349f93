// Decides which stages are up to date, runs the rest in order and records each in the manifest.
// Make-like: a stage is stale when it never ran or failed, when its config section, an input's
// content, an output's content or the program version differs from what the manifest recorded.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "pipeline/app/manifest.h"
#include "pipeline/stage/stage.h"

namespace s2m {

// kWaiting: the stage's own record matches, but an earlier stage must run first; `run` redoes it
// only when that stage's new outputs differ from the ones it was run on.
enum class StageState { kDone, kStale, kWaiting, kNotRun, kFailed, kRunning };
const char* state_name(StageState state);

struct StageStatus {
  const Stage* stage = nullptr;
  StageState state = StageState::kNotRun;
  std::string reason;                  // why not done, e.g. "config changed"
  const StageRecord* record = nullptr;  // the manifest's record, if any
};

// The state of every stage against the workspace as it is now. A stage whose own record matches
// but comes after one that is not done is kWaiting ("on <stage>: ...").
std::vector<StageStatus> stage_statuses(const Project& project, const std::vector<const Stage*>& stages,
                                        const Manifest& manifest);

struct RunOptions {
  std::string from;   // run this stage and every later one, even if up to date
  std::string until;  // stop after this stage
  std::string only;   // run just this stage (its inputs must be up to date)
  bool force = false;  // run every selected stage even if up to date
  int threads = 0;    // 0 = the project's setting, else all cores
};

struct RunnerEvent {
  enum Kind { kSkip, kStart, kFinish, kFail, kNote } kind;
  std::string stage;
  std::string reason;                 // kSkip: why; kStart: why it runs; kFail: the error
  const StageRecord* record = nullptr;  // kFinish
};
using RunnerEventSink = std::function<void(const RunnerEvent&)>;

struct RunReport {
  int ran = 0;
  int skipped = 0;
  bool failed = false;
  bool cancelled = false;
};

// Runs the selected stages in order, holding the workspace's exclusive lock (WorkspaceBusy when
// another process holds it). Throws UsageError for impossible selections (unknown stage,
// --only with --from) and StageError for --only with a stale input, before touching anything. A stage that throws (including Cancelled)
// is recorded in the manifest as failed with its message, reported through a kFail event, and
// ends the run: the report says failed (and cancelled when the token was set).
RunReport run_pipeline(const Project& project, const std::vector<const Stage*>& stages, const RunOptions& options,
                       const ProgressSink* progress, const CancelToken* cancel, const RunnerEventSink& events);

// Scale-out jobs (docs/scale-out.md). run_shard_job computes shard `index` of `count` of a
// shardable stage and writes it to shard_path(), stamped with the stage's config and inputs; it
// holds a shared lock, so shards run side by side, and throws StageError when an earlier stage
// has no done record (the join checks that none is stale). run_join_job gathers the `count` shards (IoError
// for a missing one, or one made from another config or other inputs) into the stage's outputs and records
// the stage in the manifest, the same files and figures as `run`. run_prepare_job writes a shardable stage's
// prepare_outputs() (what its shards read), under a shared lock, when the stage has any.
std::string shard_path(const Workspace& ws, const Stage& stage, int index, int count);
void run_prepare_job(const Project& project, const std::vector<const Stage*>& stages,
                     const std::string& stage, int threads, const ProgressSink* progress,
                     const CancelToken* cancel);
void run_shard_job(const Project& project, const std::vector<const Stage*>& stages, const std::string& stage,
                   int index, int count, int threads, const ProgressSink* progress,
                   const CancelToken* cancel);
RunReport run_join_job(const Project& project, const std::vector<const Stage*>& stages,
                       const std::string& stage, int count, int threads, const ProgressSink* progress,
                       const CancelToken* cancel, const RunnerEventSink& events);
// A stage with jobs per scan (Stage::scan_steps): run_scan_job runs step `step` for the scan
// `scan`, under a shared lock, from that scan's files (the earlier stage's join need not have
// run); UsageError for an unknown step or scan. Its join is
// run_join_job with `count` 0: it reads the last step's files of every scan.
void run_scan_job(const Project& project, const std::vector<const Stage*>& stages, const std::string& stage,
                  const std::string& step, const std::string& scan, int threads, const ProgressSink* progress,
                  const CancelToken* cancel);
// Writes the gather file that the jobs of `step` read (ScanStep::gather), under a shared lock;
// UsageError for a step without one.
void run_gather_job(const Project& project, const std::vector<const Stage*>& stages, const std::string& stage,
                    const std::string& step, int threads, const ProgressSink* progress,
                    const CancelToken* cancel);

// Every check of every stage that needs no data (Stage::check). Throws ConfigError listing every
// issue, located in the project file. run_pipeline calls it first.
void check_project(const Project& project, const std::vector<const Stage*>& stages);

// The config digest of a stage: its canonical options plus the project settings every stage
// depends on (seed, units, scan names), and the scans' prior poses for a stage that uses them.
std::string stage_config_digest(const Project& project, const Stage& stage);

// The number of worker threads for a run: options.threads, else the project's, else all cores.
int resolve_threads(const Project& project, int requested);

}  // namespace s2m
