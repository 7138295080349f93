#include "pipeline/app/workflow.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include "pipeline/app/manifest.h"
#include "pipeline/app/runner.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "scan2mesh/version.h"

namespace fs = std::filesystem;

namespace s2m {

namespace {

// Without a record of an earlier run: memory from the scans' size on disk (preprocess holds
// every raw scan at once, the later stages their preprocessed copies), an hour of run time.
constexpr double kDefaultMemoryPerScanByte = 3.0;
constexpr int kMinimumMemoryMb = 2000;
constexpr int kDefaultRuntimeMinutes = 60;
// With a record: this much head room over its peak memory and its wall time.
constexpr double kMemoryHeadroom = 1.5;
constexpr double kRuntimeHeadroom = 3.0;
constexpr int kMinimumRuntimeMinutes = 10;

double scans_megabytes(const Project& project) {
  double bytes = 0;
  for (const auto& s : project.scans) {
    std::error_code ec;
    const auto size = fs::file_size(s.path, ec);
    if (!ec) bytes += static_cast<double>(size);
  }
  return bytes / (1024.0 * 1024.0);
}

void write_stamp(const std::string& path, const std::string& text) {
  // Rewritten only when it changes: its modification time is what Snakemake compares.
  if (file_exists(path) && read_text_file(path) == text) return;
  atomic_write_text(path, text);
}

void emit_list(YAML::Emitter& out, const char* key, const std::vector<std::string>& list) {
  out << YAML::Key << key << YAML::Value << YAML::BeginSeq;
  for (const auto& s : list) out << s;
  out << YAML::EndSeq;
}

// The Snakefile's fixed part: settings, the plan, the helpers the rules use.
constexpr const char* kSnakefileHead =
    R"(# Each rule is a scan2mesh job over the workspace's files (docs/scale-out.md). The file lists
# come from `scan2mesh job plan` whenever Snakemake reads this file, so they follow the project;
# write it again only for a new scan2mesh or a new number of shards (config.yaml).
import os, re, subprocess, yaml

configfile: os.path.join(workflow.basedir, "config.yaml")

S2M = config["scan2mesh"]
PROJECT = config["project"]
WS = config["workspace"]
LOGS = os.path.join(workflow.basedir, "logs")
_plan = subprocess.run([S2M, "job", "plan", PROJECT, "--workspace", WS, "--shards", str(config["shards"]),
                        "--stamps", os.path.join(workflow.basedir, "stamps")],
                       capture_output=True, text=True)
if _plan.returncode != 0:
    raise WorkflowError("scan2mesh job plan failed: " + _plan.stderr.strip())
STAGE = {st["name"]: st for st in yaml.safe_load(_plan.stdout)["stages"]}

# A stage job's threads: the project's, else the cores Snakemake runs with here (--cores), else
# (on Slurm, where there is no --cores) config.yaml's cluster_threads.
def threads_of(name):
    if STAGE[name]["threads"] > 0:
        return STAGE[name]["threads"]
    try:
        return workflow.cores
    except WorkflowError:
        return config["cluster_threads"]

# A stage with jobs per scan: the files of step k (temporary ones marked for Snakemake), and those
# files of every scan, what the next step's jobs read.
def step_files(name, k):
    st = STAGE[name]["scan_steps"][k]
    return [temp(f) if st["temporary"] else f for f in st["files"]]

def step_all(name, k):
    return expand(STAGE[name]["scan_steps"][k]["files"], scan=list(STAGE[name]["scan_inputs"]))

# What a job of step k reads of step k - 1: its scan's files, and the file gathered from every
# scan's when the step needs it (one file between the steps, not every scan's before every job).
def step_before(name, k):
    return lambda w: expand(STAGE[name]["scan_steps"][k - 1]["files"], scan=w.scan)

def gathered(name, k):
    st = STAGE[name]["scan_steps"][k]
    return [st["gather"]] if st["reads_every_scan"] else []

_names = [n for st in STAGE.values() for n in st.get("scan_inputs", {})]

wildcard_constraints:
    k="[0-9]+",
    n="[0-9]+",
    scan="|".join(re.escape(n) for n in _names) if _names else "[^/]+"

)";

// The Snakefile: one rule per stage; for a shardable stage a rule for its shards, one for their
// join and, when it has any, one for what the shards read (prepare).
std::string snakefile(const Project& project, const std::vector<const Stage*>& stages) {
  std::string s = "# Written by `scan2mesh workflow` for the project '" + project.name + "' (scan2mesh " +
                  kVersion + ").\n" + kSnakefileHead;
  s += "rule all:\n    input: [o for st in STAGE.values() for o in st[\"outputs\"]]\n\n";
  // One rule; `command` is the scan2mesh command line after the program, `params` beyond the
  // program, project and workspace that every rule passes.
  const auto rule = [&](const std::string& name, const std::string& input, const std::string& output,
                        const std::string& threads, const std::string& resources, const std::string& log,
                        const std::string& command, const std::string& params = "") {
    s += "rule " + name + ":\n";
    s += "    input: " + input + "\n    output: " + output + "\n    threads: " + threads + "\n";
    s += "    resources: " + resources + "\n    log: os.path.join(LOGS, " + log + ")\n";
    s += "    params: s2m=S2M, project=PROJECT, ws=WS" + params + "\n";
    s += "    shell: \"{params.s2m:q} " + command + " > {log:q} 2>&1\"\n\n";
  };
  const std::string where = "{params.project:q} --workspace {params.ws:q}";
  for (const Stage* stage : stages) {
    const std::string n = stage->name();
    const std::string S = "STAGE[\"" + n + "\"]";
    const std::string resources = "mem_mb=" + S + "[\"mem_mb\"], runtime=" + S + "[\"runtime\"]";
    const std::string inputs = S + "[\"inputs\"], " + S + "[\"stamp\"]";
    const std::string threads = "threads_of(\"" + n + "\")";
    // A stage with jobs per scan: one rule per step (and for a step that reads every scan's files,
    // one for its gather job), then its join, or its prepare job, shards and join.
    std::string steps_input;
    if (const auto steps = stage->scan_steps(project); !steps.empty()) {
      steps_input = "step_all(\"" + n + "\", " + std::to_string(steps.size() - 1) + "), ";
      const std::string own = "lambda w: " + S + "[\"scan_inputs\"][w.scan]";
      for (size_t k = 0; k < steps.size(); ++k) {
        const std::string K = std::to_string(k);
        if (k > 0 && !steps[k].gather.empty())
          rule(n + "_" + steps[k].name + "_gather",
               "step_all(\"" + n + "\", " + std::to_string(k - 1) + "), " + inputs,
               "temp(" + S + "[\"scan_steps\"][" + K + "][\"gather\"])", "1", resources,
               "\"" + n + "\", \"" + steps[k].name + "_gather.log\"",
               "job gather " + n + " " + where + " --step " + steps[k].name);
        const std::string earlier =
            k == 0 ? "" : ", step_before(\"" + n + "\", " + K + "), gathered(\"" + n + "\", " + K + ")";
        rule(n + "_" + steps[k].name, own + ", " + S + "[\"scan_stamp\"]" + earlier,
             "step_files(\"" + n + "\", " + std::to_string(k) + ")", "config[\"shard_threads\"]", resources,
             "\"" + n + "\", \"" + steps[k].name + "\", \"{scan}.log\"",
             "job scan " + n + " " + where + " --step " + steps[k].name +
                 " --scan {wildcards.scan:q} -j {threads}");
      }
      if (!stage->shardable()) {
        rule(n, steps_input + inputs, S + "[\"join_outputs\"]", "1", resources, "\"" + n + ".log\"",
             "job join " + n + " " + where);
        continue;
      }
    }
    if (!stage->shardable()) {
      rule(n, inputs, S + "[\"outputs\"]", threads, resources, "\"" + n + ".log\"",
           "run " + where + " --only " + n + " -j {threads}");
      continue;
    }
    const bool prepared = !stage->prepare_outputs(project, Workspace(project.workspace)).empty();
    const std::string prepare_input = steps_input + (prepared ? S + "[\"prepare_outputs\"], " : "");
    if (prepared)
      rule(n + "_prepare", steps_input + inputs, S + "[\"prepare_outputs\"]", threads, resources,
           "\"" + n + "_prepare.log\"", "job prepare " + n + " " + where + " -j {threads}");
    rule(n + "_shard", prepare_input + inputs,
         "temp(os.path.join(WS, \"" + n + "\", \"shards\", \"{k}-of-{n}.yaml\"))",
         "config[\"shard_threads\"]", resources, "\"" + n + "\", \"{k}-of-{n}.log\"",
         "job shard " + n + " " + where + " --shard {wildcards.k}/{wildcards.n} -j {threads}");
    rule(n, S + "[\"shard_outputs\"], " + prepare_input + inputs, S + "[\"join_outputs\"]", "1", resources,
         "\"" + n + ".log\"", "job join " + n + " " + where + " --shards {params.shards}",
         ", shards=" + S + "[\"shards\"]");
  }
  return s;
}

}  // namespace

int default_shards(const Project& project) {
  const int scans = static_cast<int>(project.scans.size());
  return std::clamp((scans + 9) / 10, 1, 64);
}

std::string workflow_plan(const Project& project, const std::vector<const Stage*>& stages, int shards,
                          const std::string& stamps_dir) {
  if (shards <= 0) shards = default_shards(project);
  const Workspace ws(project.workspace);
  const Manifest manifest = read_manifest(ws.manifest());
  const double scan_mb = scans_megabytes(project);
  fs::create_directories(stamps_dir);
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "workspace" << YAML::Value << ws.root();
  out << YAML::Key << "stages" << YAML::Value << YAML::BeginSeq;
  for (const Stage* stage : stages) {
    const std::string stamp =
        (fs::absolute(stamps_dir) / (stage->name() + ".digest")).lexically_normal().string();
    write_stamp(stamp, stage_config_digest(project, *stage) + "\n" + kVersion + "\n");
    // A job per scan does not depend on the other scans' names: its stamp leaves them out, so a
    // scan added to the project does not rerun the others' jobs.
    const std::string scan_stamp =
        (fs::absolute(stamps_dir) / (stage->name() + ".scan.digest")).lexically_normal().string();
    Project alone = project;
    alone.scans.clear();
    if (!stage->scan_steps(project).empty())
      write_stamp(scan_stamp, stage_config_digest(alone, *stage) + "\n" +
                                  sha256_text(stage->scan_step_config(project)) + "\n" + kVersion + "\n");
    int mem_mb = std::max(kMinimumMemoryMb, static_cast<int>(std::ceil(kDefaultMemoryPerScanByte * scan_mb)));
    int runtime = kDefaultRuntimeMinutes;
    if (const StageRecord* r = manifest.find(stage->name());
        r != nullptr && r->status == RecordStatus::kDone) {
      mem_mb = std::max(kMinimumMemoryMb, static_cast<int>(std::ceil(kMemoryHeadroom * r->peak_rss_mb)));
      runtime = std::max(kMinimumRuntimeMinutes,
                         static_cast<int>(std::ceil(kRuntimeHeadroom * r->wall_seconds / 60)));
    }
    out << YAML::BeginMap;
    out << YAML::Key << "name" << YAML::Value << stage->name();
    emit_list(out, "inputs", stage->inputs(project, ws));
    emit_list(out, "outputs", stage->outputs(project, ws));
    out << YAML::Key << "stamp" << YAML::Value << stamp;
    out << YAML::Key << "threads" << YAML::Value << std::max(0, project.threads);
    out << YAML::Key << "mem_mb" << YAML::Value << mem_mb;
    out << YAML::Key << "runtime" << YAML::Value << runtime;
    out << YAML::Key << "shards" << YAML::Value << (stage->shardable() ? shards : 0);
    // The files the join writes: the stage's outputs but those of its jobs per scan and prepare job.
    std::set<std::string> not_joined;
    if (const auto steps = stage->scan_steps(project); !steps.empty()) {
      // What each scan's jobs read of earlier stages (or of the scan files).
      out << YAML::Key << "scan_inputs" << YAML::Value << YAML::BeginMap;
      for (const auto& scan : project.scans)
        emit_list(out, scan.name.c_str(), stage->scan_step_inputs(project, ws, scan));
      out << YAML::EndMap;
      out << YAML::Key << "scan_stamp" << YAML::Value << scan_stamp;
      out << YAML::Key << "scan_steps" << YAML::Value << YAML::BeginSeq;
      for (const auto& step : steps) {
        out << YAML::BeginMap << YAML::Key << "name" << YAML::Value << step.name;
        out << YAML::Key << "temporary" << YAML::Value << step.temporary;
        out << YAML::Key << "gather" << YAML::Value
            << (step.gather.empty() ? std::string() : ws.file(stage->name(), step.gather));
        out << YAML::Key << "reads_every_scan" << YAML::Value << step.reads_every_scan;
        std::vector<std::string> patterns;
        for (const auto& f : step.files) patterns.push_back(ws.file(stage->name(), f));
        emit_list(out, "files", patterns);
        out << YAML::EndMap;
        for (const auto& scan : project.scans)
          for (const auto& f : step.files) {
            std::string file = f;
            file.replace(file.find("{scan}"), 6, scan.name);
            not_joined.insert(ws.file(stage->name(), file));
          }
      }
      out << YAML::EndSeq;
    }
    if (stage->shardable()) {
      std::vector<std::string> parts;
      for (int k = 0; k < shards; ++k) parts.push_back(shard_path(ws, *stage, k, shards));
      emit_list(out, "shard_outputs", parts);
      const std::vector<std::string> prepared = stage->prepare_outputs(project, ws);
      not_joined.insert(prepared.begin(), prepared.end());
      emit_list(out, "prepare_outputs", prepared);
    }
    if (stage->shardable() || !stage->scan_steps(project).empty()) {
      std::vector<std::string> joined;
      for (const auto& o : stage->outputs(project, ws))
        if (!not_joined.count(o)) joined.push_back(o);
      emit_list(out, "join_outputs", joined);
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

std::vector<std::string> write_workflow(const Project& project, const std::vector<const Stage*>& stages,
                                        const WorkflowOptions& options) {
  const fs::path dir = fs::absolute(options.dir).lexically_normal();
  const std::string snake = (dir / "Snakefile").string();
  if (file_exists(snake) && !options.force)
    throw UsageError("-o", snake + " exists; pass --force to write it again");
  fs::create_directories(dir / "profiles" / "local");
  fs::create_directories(dir / "profiles" / "slurm");
  const int shards = options.shards > 0 ? options.shards : default_shards(project);

  YAML::Emitter config;
  config << YAML::BeginMap;
  config << YAML::Key << "scan2mesh" << YAML::Value << options.program;
  config << YAML::Key << "project" << YAML::Value << options.project;
  config << YAML::Key << "workspace" << YAML::Value << project.workspace;
  config << YAML::Key << "shards" << YAML::Value << shards;
  config << YAML::Key << "shard_threads" << YAML::Value << 1;
  config << YAML::Key << "cluster_threads" << YAML::Value << 4;
  config << YAML::EndMap;
  const std::string config_text =
      "# The Snakefile's settings. shards: how many jobs each shardable stage's pairs are split into;\n"
      "# shard_threads: threads per shard job. The other jobs use the project's `threads`, else the\n"
      "# cores Snakemake runs with (--cores), else (on Slurm) cluster_threads.\n" +
      std::string(config.c_str()) + "\n";

  const std::string local =
      "# snakemake --profile profiles/local: every job on this machine.\n"
      "cores: all\n"
      "# Snakemake's default ILP scheduler solves a problem per scheduling round; with hundreds of\n"
      "# per-scan jobs and their temporary files it took 2.5 x the greedy one's time (docs/scale-out.md).\n"
      "scheduler: greedy\n"
      "rerun-incomplete: true\n"
      "printshellcmds: true\n";
  const std::string slurm =
      "# snakemake --profile profiles/slurm: every job submitted to Slurm (Snakemake's own executor).\n"
      "# Set the partition and account of your cluster; memory (mem_mb) and run time (runtime,\n"
      "# minutes) per job come from the plan: the last run's measured figures, else estimates.\n"
      "slurm: true\n"
      "jobs: 100\n"
      "scheduler: greedy\n"
      "rerun-incomplete: true\n"
      "latency-wait: 30\n"
      "# Snakemake 7.21 asks Slurm for one job's state per check; its default of 0.03 checks a second\n"
      "# leaves each job waiting about 33 s after it ends (docs/scale-out.md).\n"
      "max-status-checks-per-second: 1\n"
      "default-resources:\n"
      "  - slurm_partition=main\n"
      "  # - slurm_account=my_account\n";

  std::vector<std::string> written;
  const auto put = [&](const fs::path& path, const std::string& text) {
    atomic_write_text(path.string(), text);
    written.push_back(path.string());
  };
  put(dir / "Snakefile", snakefile(project, stages));
  put(dir / "config.yaml", config_text);
  put(dir / "profiles" / "local" / "config.yaml", local);
  put(dir / "profiles" / "slurm" / "config.yaml", slurm);
  return written;
}

}  // namespace s2m
