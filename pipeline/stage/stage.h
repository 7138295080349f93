// The stage contract: a stage names its config section, the files it reads and writes, and runs
// over them. The runner (pipeline/app) decides when to run it and records it in the manifest.
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

#include "config/project.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/progress.h"

namespace s2m {

// The workspace layout: one folder per stage under the project's workspace.
class Workspace {
 public:
  explicit Workspace(std::string root) : root_(std::move(root)) {}
  const std::string& root() const { return root_; }
  std::string stage_dir(const std::string& stage) const { return root_ + "/" + stage; }
  std::string file(const std::string& stage, const std::string& name) const { return stage_dir(stage) + "/" + name; }
  std::string manifest() const { return root_ + "/manifest.yaml"; }

 private:
  std::string root_;
};

struct StageContext {
  const Project* project = nullptr;
  const Workspace* workspace = nullptr;
  int threads = 1;                       // resolved worker count (>= 1)
  const ProgressSink* progress = nullptr;
  const CancelToken* cancel = nullptr;
  YAML::Node metrics;                    // the stage fills in its key figures (recorded in the manifest)
  std::vector<std::string> summary;      // one-line key figures for `status`, e.g. "10 scans, 412k -> 98k points"
};

class Stage {
 public:
  virtual ~Stage() = default;
  virtual const std::string& name() const = 0;
  virtual const SectionSchema& schema() const = 0;
  // Files the stage reads (absolute): scan files, or outputs of earlier stages. Their content
  // digests decide staleness. May depend on the project only, not on running anything.
  virtual std::vector<std::string> inputs(const Project& project, const Workspace& ws) const = 0;
  // Files the stage writes (absolute); all must exist after run().
  virtual std::vector<std::string> outputs(const Project& project, const Workspace& ws) const = 0;
  // True for a stage that reads the scans' prior poses (initial_poses, per-scan poses): a changed
  // prior then reruns it, as a changed option does.
  virtual bool uses_prior_poses() const { return false; }
  // Every check of the stage's options that needs no data: cross-field rules and names of
  // scans, appended as located issues. `validate` and `run` call it before any stage runs.
  virtual void check(const Project& project, IssueList* issues) const = 0;
  // Reads inputs, runs, writes every output atomically. Throws StageError/IoError/Cancelled.
  virtual void run(StageContext& context) const = 0;

  // Scale-out (docs/scale-out.md): a stage whose work splits into independent shards. Shard
  // `index` of `count` returns its part as the keys of a YAML map (text); join_shards reads the
  // `count` parts, in order, and writes the stage's outputs and figures exactly as run() does.
  virtual bool shardable() const { return false; }
  // A shardable stage's files that a prepare job writes before the shards run (part of
  // outputs()); none when its shards need nothing prepared.
  virtual std::vector<std::string> prepare_outputs(const Project&, const Workspace&) const { return {}; }
  virtual void prepare_shards(StageContext& context) const;
  virtual std::string run_shard(StageContext& context, int index, int count) const;
  virtual void join_shards(StageContext& context, const std::vector<YAML::Node>& shards) const;

  // Scale-out per scan: a stage whose work is a few steps of one job per scan, then a join that
  // writes the stage's own files and figures exactly as run() does. The job of a step for one
  // scan reads its scan's files of the step before, and for a step that needs every scan's, the
  // `gather` file that one job (gather_scan_step) writes from them: one file between the steps
  // instead of every scan's files before every job.
  struct ScanStep {
    std::string name;
    std::vector<std::string> files;  // under the stage's folder; "{scan}" stands for the scan's name
    bool temporary = false;          // read by the next step only: not among outputs(), run() skips them
    std::string gather;              // under the stage's folder; "" when no job of the step needs it
    bool reads_every_scan = false;   // this project's jobs of the step read `gather`
  };
  virtual std::vector<ScanStep> scan_steps(const Project&) const { return {}; }
  // The files a scan's jobs read besides the steps' own (its scan file, by default).
  virtual std::vector<std::string> scan_step_inputs(const Project&, const Workspace&,
                                                    const ScanEntry& scan) const {
    return {scan.path};
  }
  // What the jobs per scan depend on beyond the stage's options and the project's settings, as
  // text: their stamp leaves the other scans out, so that an added scan reruns only its own jobs.
  virtual std::string scan_step_config(const Project&) const { return ""; }
  virtual void run_scan_step(StageContext& context, size_t step, const ScanEntry& scan) const;
  virtual void gather_scan_step(StageContext& context, size_t step) const;
  virtual void join_scans(StageContext& context) const;
};

inline void Stage::prepare_shards(StageContext&) const {
  throw StageError(name(), "has nothing to prepare for its shards");
}

inline std::string Stage::run_shard(StageContext&, int, int) const {
  throw StageError(name(), "does not split into shards");
}

inline void Stage::join_shards(StageContext&, const std::vector<YAML::Node>&) const {
  throw StageError(name(), "does not split into shards");
}

inline void Stage::run_scan_step(StageContext&, size_t, const ScanEntry&) const {
  throw StageError(name(), "has no jobs per scan");
}

inline void Stage::join_scans(StageContext&) const { throw StageError(name(), "has no jobs per scan"); }

inline void Stage::gather_scan_step(StageContext&, size_t) const {
  throw StageError(name(), "has no step that gathers every scan's files");
}

}  // namespace s2m
