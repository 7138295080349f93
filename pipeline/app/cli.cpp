#include "pipeline/app/cli.h"

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "config/project.h"
#include "pipeline/app/evaluate.h"
#include "pipeline/app/registry.h"
#include "pipeline/app/runner.h"
#include "pipeline/app/workflow.h"
#include "pipeline/app/workspace_lock.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/coordinate_offset.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/readable.h"
#include "pipeline/core/scan_io.h"
#include "pipeline/core/text.h"
#include "pipeline/core/units.h"
#include "pipeline/report/report_data.h"
#include "pipeline/report/report_html.h"
#include "scan2mesh/version.h"
#include "stages/export/export_stage.h"
#include "stages/global_relaxation/global_relaxation_stage.h"
#include "stages/global_relaxation/pose_graph.h"
#include "stages/initial_alignment/initial_alignment_stage.h"
#include "stages/pairwise_icp/pairwise_icp_stage.h"
#include "stages/preprocess/preprocess_stage.h"
#include "stages/surface/surface_stage.h"

namespace fs = std::filesystem;

namespace s2m {

namespace {

CancelToken g_cancel;
volatile std::sig_atomic_t g_interrupts = 0;
volatile std::sig_atomic_t g_signal = SIGINT;  // the last stopping signal: exit status 128 + it

// SIGINT, SIGTERM and SIGHUP all stop the run at its next safe point; a second one aborts.
extern "C" void on_stop_signal(int sig) {
  g_signal = sig;
  g_interrupts = g_interrupts + 1;
  if (g_interrupts > 1) _exit(128 + sig);
  g_cancel.request();
  const char msg[] = "\nscan2mesh: stopping at the next safe point (Ctrl-C again to abort now)\n";
  ssize_t ignored = write(STDERR_FILENO, msg, sizeof msg - 1);
  (void)ignored;
}

constexpr int kStopSignals[] = {SIGINT, SIGTERM, SIGHUP};

std::vector<const Stage*> stages_in_order() {
  std::vector<const Stage*> out;
  for (const auto& s : stage_registry()) out.push_back(s.get());
  return out;
}

// Renders progress: a redrawn bar on a terminal, a plain line at most once a second otherwise.
class ProgressRenderer {
 public:
  explicit ProgressRenderer(bool quiet) : quiet_(quiet), tty_(isatty(STDERR_FILENO) != 0) {}

  void operator()(const ProgressEvent& e) {
    if (quiet_) return;
    const auto now = std::chrono::steady_clock::now();
    const bool finished = e.total > 0 && e.done >= e.total;
    const double since = std::chrono::duration<double>(now - last_).count();
    if (tty_) {
      if (since < 0.1 && !finished) return;
      last_ = now;
      std::string bar;
      if (e.total > 0) {
        const int width = 30;
        const int filled = static_cast<int>(width * static_cast<double>(e.done) / static_cast<double>(e.total));
        bar = "[" + std::string(filled, '#') + std::string(width - filled, '.') + "] ";
      }
      std::fprintf(stderr, "\r  %-18s %s%zu/%zu %-24.24s", e.stage.c_str(), bar.c_str(), e.done, e.total, e.task.c_str());
      std::fflush(stderr);
      drawn_ = true;
    } else {
      if (since < 1.0 && !finished) return;
      last_ = now;
      std::fprintf(stderr, "  %s: %zu/%zu %s\n", e.stage.c_str(), e.done, e.total, e.task.c_str());
    }
  }

  // Ends a drawn bar line before other output.
  void clear() {
    if (tty_ && drawn_) std::fprintf(stderr, "\r%-80s\r", "");
    drawn_ = false;
  }

 private:
  bool quiet_;
  bool tty_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point last_{};
};

std::string g_workspace_override;

// Loads and validates the project; --workspace replaces its workspace folder.
Project load(const std::string& path) {
  Project p = load_project(path, stage_schemas());
  check_project(p, stages_in_order());
  if (!g_workspace_override.empty()) p.workspace = fs::absolute(g_workspace_override).lexically_normal().string();
  return p;
}

int cmd_validate(const std::string& path) {
  const Project p = load(path);
  std::printf("%s: valid: project '%s', %zu scans, workspace %s\n", path.c_str(), p.name.c_str(), p.scans.size(),
              p.workspace.c_str());
  return kExitOk;
}

int cmd_status(const std::string& path) {
  const Project p = load(path);
  // A run renames each file into place, so its manifest reads whole while it writes.
  bool writer = false;
  const long holder = WorkspaceLock::holder(p.workspace, WorkspaceLock::Mode::kShared, &writer);
  const Manifest m = read_manifest(Workspace(p.workspace).manifest());
  std::printf("project %s: %zu scans, workspace %s\n", p.name.c_str(), p.scans.size(), p.workspace.c_str());
  if (!m.damaged.empty()) {
    std::printf("  warning: the manifest is damaged (%s): every stage will run again\n", m.damaged.c_str());
  }
  if (holder > 0 && writer) {
    const std::string command = process_command_line(holder);
    std::printf("  being written by process %ld%s\n", holder, command.empty() ? "" : (" (" + command + ")").c_str());
  }
  for (const auto& s : stage_statuses(p, stages_in_order(), m)) {
    std::string state = state_name(s.state);
    if (s.state == StageState::kRunning && holder > 0 && writer) {
      state = "running";
    } else if (s.state == StageState::kFailed) {
      state += " (" + s.record->message + ")";
    } else if (s.state != StageState::kDone && s.state != StageState::kNotRun) {
      state += " (" + s.reason + ")";
    }
    std::string time = s.record && s.record->status != RecordStatus::kRunning
                           ? readable_duration(s.record->wall_seconds)
                           : "";
    std::printf("  %-18s %-12s %s\n", s.stage->name().c_str(), time.c_str(), state.c_str());
    if (s.record && (s.state == StageState::kDone || s.state == StageState::kStale || s.state == StageState::kWaiting)) {
      for (const auto& line : s.record->summary) std::printf("  %-18s %-12s   %s\n", "", "", line.c_str());
    }
  }
  return kExitOk;
}

void write_report(const Project& p, const report::ReportOptions& options, std::string output);

int cmd_run(const std::string& path, const RunOptions& options, bool quiet, bool with_report) {
  const Project p = load(path);
  std::printf("project %s: %zu scans, %d threads, workspace %s\n", p.name.c_str(), p.scans.size(),
              resolve_threads(p, options.threads), p.workspace.c_str());
  std::fflush(stdout);
  ProgressRenderer renderer(quiet);
  const ProgressSink sink = [&](const ProgressEvent& e) { renderer(e); };
  const auto events = [&](const RunnerEvent& e) {
    renderer.clear();
    switch (e.kind) {
      case RunnerEvent::kSkip:
        std::printf("  %-18s skipped: %s\n", e.stage.c_str(), e.reason.c_str());
        break;
      case RunnerEvent::kStart:
        std::printf("  %-18s running: %s\n", e.stage.c_str(), e.reason.c_str());
        break;
      case RunnerEvent::kFinish:
        std::printf("  %-18s done in %s\n", e.stage.c_str(),
                    readable_duration(e.record->wall_seconds).c_str());
        for (const auto& line : e.record->summary) std::printf("  %-18s   %s\n", "", line.c_str());
        break;
      case RunnerEvent::kFail:
        std::fprintf(stderr, "scan2mesh: error: %s: %s\n", e.stage.c_str(), e.reason.c_str());
        break;
      case RunnerEvent::kNote:
        std::printf("  %s\n", e.reason.c_str());
        break;
    }
    std::fflush(stdout);
  };
  for (const int sig : kStopSignals) std::signal(sig, on_stop_signal);
  const RunReport report = run_pipeline(p, stages_in_order(), options, &sink, &g_cancel, events);
  for (const int sig : kStopSignals) std::signal(sig, SIG_DFL);
  if (report.cancelled) return 128 + g_signal;
  if (report.failed) return kExitFailure;
  if (report.ran == 0) std::printf("nothing to do: every stage is up to date\n");
  if (with_report) {
    report::ReportOptions report_options;
    report_options.threads = resolve_threads(p, options.threads);
    write_report(p, report_options, "");
  }
  return kExitOk;
}

// "3/8" -> (3, 8).
std::pair<int, int> parse_shard(const std::string& text) {
  const size_t slash = text.find('/');
  try {
    if (slash != std::string::npos) {
      size_t used_k = 0, used_n = 0;
      const int k = std::stoi(text.substr(0, slash), &used_k);
      const int n = std::stoi(text.substr(slash + 1), &used_n);
      if (used_k == slash && used_n == text.size() - slash - 1) return {k, n};
    }
  } catch (const std::exception&) {
  }
  throw UsageError("--shard", "'" + text + "' is not K/N (shard K of N, 0 <= K < N)");
}

int cmd_job_shard(const std::string& path, const std::string& stage, const std::string& shard, int threads,
                  bool quiet) {
  const Project p = load(path);
  const auto [k, n] = parse_shard(shard);
  ProgressRenderer renderer(quiet);
  const ProgressSink sink = [&](const ProgressEvent& e) { renderer(e); };
  for (const int sig : kStopSignals) std::signal(sig, on_stop_signal);
  run_shard_job(p, stages_in_order(), stage, k, n, threads, &sink, &g_cancel);
  renderer.clear();
  std::printf("%s: shard %d of %d written to %s\n", stage.c_str(), k, n,
              shard_path(Workspace(p.workspace), *find_stage(stage), k, n).c_str());
  return kExitOk;
}

int cmd_job_scan(const std::string& path, const std::string& stage, const std::string& step,
                 const std::string& scan, int threads, bool quiet) {
  const Project p = load(path);
  ProgressRenderer renderer(quiet);
  const ProgressSink sink = [&](const ProgressEvent& e) { renderer(e); };
  for (const int sig : kStopSignals) std::signal(sig, on_stop_signal);
  run_scan_job(p, stages_in_order(), stage, step, scan, threads, &sink, &g_cancel);
  renderer.clear();
  std::printf("%s: step %s of scan %s done\n", stage.c_str(), step.c_str(), scan.c_str());
  return kExitOk;
}

int cmd_job_gather(const std::string& path, const std::string& stage, const std::string& step, int threads,
                   bool quiet) {
  const Project p = load(path);
  ProgressRenderer renderer(quiet);
  const ProgressSink sink = [&](const ProgressEvent& e) { renderer(e); };
  for (const int sig : kStopSignals) std::signal(sig, on_stop_signal);
  run_gather_job(p, stages_in_order(), stage, step, threads, &sink, &g_cancel);
  renderer.clear();
  std::printf("%s: gathered what step %s reads of every scan\n", stage.c_str(), step.c_str());
  return kExitOk;
}

int cmd_job_prepare(const std::string& path, const std::string& stage, int threads, bool quiet) {
  const Project p = load(path);
  ProgressRenderer renderer(quiet);
  const ProgressSink sink = [&](const ProgressEvent& e) { renderer(e); };
  for (const int sig : kStopSignals) std::signal(sig, on_stop_signal);
  run_prepare_job(p, stages_in_order(), stage, threads, &sink, &g_cancel);
  renderer.clear();
  std::printf("%s: prepared for its shards\n", stage.c_str());
  return kExitOk;
}

int cmd_job_join(const std::string& path, const std::string& stage, int shards, int threads, bool quiet) {
  const Project p = load(path);
  ProgressRenderer renderer(quiet);
  const ProgressSink sink = [&](const ProgressEvent& e) { renderer(e); };
  const auto events = [&](const RunnerEvent& e) {
    renderer.clear();
    if (e.kind == RunnerEvent::kFail)
      std::fprintf(stderr, "scan2mesh: error: %s: %s\n", e.stage.c_str(), e.reason.c_str());
    if (e.kind == RunnerEvent::kNote) std::printf("  %s\n", e.reason.c_str());
    if (e.kind == RunnerEvent::kFinish) {
      std::printf("  %-18s done in %s\n", e.stage.c_str(), readable_duration(e.record->wall_seconds).c_str());
      for (const auto& line : e.record->summary) std::printf("  %-18s   %s\n", "", line.c_str());
    }
  };
  for (const int sig : kStopSignals) std::signal(sig, on_stop_signal);
  const RunReport report =
      run_join_job(p, stages_in_order(), stage, shards, threads, &sink, &g_cancel, events);
  if (report.cancelled) return 128 + g_signal;
  return report.failed ? kExitFailure : kExitOk;
}

int cmd_job_plan(const std::string& path, int shards, const std::string& stamps) {
  const Project p = load(path);
  std::fputs(workflow_plan(p, stages_in_order(), shards, stamps).c_str(), stdout);
  return kExitOk;
}

int cmd_workflow(const std::string& path, WorkflowOptions options) {
  const Project p = load(path);
  options.project = fs::absolute(path).lexically_normal().string();
  options.program = fs::read_symlink("/proc/self/exe").string();
  for (const auto& f : write_workflow(p, stages_in_order(), options)) std::printf("wrote %s\n", f.c_str());
  std::printf("run it here:      snakemake -s %s/Snakefile --profile %s/profiles/local\n",
              options.dir.c_str(), options.dir.c_str());
  std::printf(
      "or on Slurm:      snakemake -s %s/Snakefile --profile %s/profiles/slurm (set its partition first)\n",
      options.dir.c_str(), options.dir.c_str());
  return kExitOk;
}

int cmd_init(const std::string& dir, std::string output, const std::string& initial_poses, std::string name,
             bool force) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw IoError(dir, "not a folder");
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    // Point formats only: a folder of scans often holds reference meshes too (.obj, .stl).
    if (entry.is_regular_file() && is_point_format_file(entry.path().string())) files.push_back(entry.path().filename().string());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw IoError(dir, "no scan files (.ply, .xyz, .pcd, .bin, .las, .ptx, .pts) in this folder");
  if (output.empty()) output = (fs::path(dir) / "project.yaml").string();
  if (file_exists(output) && !force) throw IoError(output, "exists already (use --force to overwrite)");
  if (name.empty()) name = fs::absolute(dir).lexically_normal().filename().string();
  if (name.empty()) name = "scans";
  const fs::path out_dir = fs::absolute(output).parent_path();
  const std::string scan_dir = fs::absolute(dir).lexically_normal().lexically_relative(out_dir).string();
  std::string poses;
  if (!initial_poses.empty()) poses = fs::absolute(initial_poses).lexically_normal().lexically_relative(out_dir).string();
  atomic_write_text(output, project_template(name, scan_dir.empty() ? "." : scan_dir, files, poses, stage_schemas()));
  std::printf("wrote %s: %zu scans from %s\n", output.c_str(), files.size(), dir.c_str());
  return kExitOk;
}

// The most worker threads -j accepts (as the project's `threads`).
constexpr int kMaxThreads = 1 << 16;

// `evaluate --tolerance auto` means this many resolutions.
constexpr double kAutoToleranceMultiple = 2.0;

// `export --decimate auto` means this many resolutions: a light copy, 4 x the surface stage's
// default bound (docs/stages/surface.md, Decimate: the bunny's accuracy unchanged at it).
constexpr double kAutoDecimateMultiple = 1.0;

// "" when `text` is a positive length (scan units, 'auto' = auto_multiple x resolution, or
// 'auto*K'), else why not: the CLI11 validator of --tolerance and --decimate.
std::string check_length_argument(const std::string& text, double auto_multiple) {
  Length length;
  std::string error;
  if (parse_length(text, auto_multiple, &length, &error) && length.value > 0 && std::isfinite(length.value)) {
    return "";
  }
  return "expected a positive length in scan units, 'auto' or 'auto*K', got '" + text + "'";
}
std::string check_tolerance(const std::string& text) {
  return check_length_argument(text, kAutoToleranceMultiple);
}
std::string check_decimate(const std::string& text) {
  return check_length_argument(text, kAutoDecimateMultiple);
}

// The mesh part of `evaluate`: a table and workspace/evaluation/mesh.yaml.
void print_comparison(const MeshComparison& c, const std::string& units) {
  const auto row = [&](const char* what, const DistanceStats& s, double within) {
    std::printf("  %-13s %12s %12s %12s %12s %10s  (%zu points)\n", what,
                readable_length(s.mean, units).c_str(), readable_length(s.median, units).c_str(),
                readable_length(s.p95, units).c_str(), readable_length(s.max, units).c_str(),
                readable_percent(within).c_str(), s.count);
  };
  std::printf("  against %s\n", c.against.c_str());
  std::printf("  %-13s %12s %12s %12s %12s %10s\n", "", "mean", "median", "p95", "max", "<= tol");
  row("accuracy", c.metrics.accuracy, c.metrics.accuracy_within);
  row("completeness", c.metrics.completeness, c.metrics.completeness_within);
}

void evaluate_workspace_mesh(const Project& p, const Workspace& ws, const MeshEvaluationOptions& options) {
  const std::string mesh_file = surface::surface_mesh_path(ws);
  if (!file_exists(mesh_file)) {
    std::printf("mesh: none in the workspace yet (run the surface stage to measure it)\n");
    return;
  }
  const TriangleMesh mesh = read_mesh(mesh_file);
  const MeshEvaluation ev = evaluate_mesh(p, ws, mesh, mesh_file, options);
  std::printf("mesh %s: %zu vertices, %zu faces; tolerance %s (%s)\n", mesh_file.c_str(), ev.vertices,
              ev.faces, readable_length(ev.tolerance, p.units).c_str(), ev.tolerance_rule.c_str());
  print_comparison(ev.scans, p.units);
  print_comparison(ev.registered_scans, p.units);
  if (ev.reference_mesh) print_comparison(*ev.reference_mesh, p.units);
  const std::string out = ws.file("evaluation", "mesh.yaml");
  atomic_write_text(out, mesh_evaluation_to_yaml(ev));
  std::printf("  written to %s\n", out.c_str());
}

int cmd_evaluate(const std::string& path, MeshEvaluationOptions mesh_options, const std::string& tolerance) {
  const Project p = load(path);
  const Workspace ws(p.workspace);
  const WorkspaceLock lock(ws.root(), WorkspaceLock::Mode::kShared);
  if (!tolerance.empty()) {
    // A number in scan units, or auto*K: K x the preprocess resolution (checked by the parser).
    Length length;
    std::string error;
    parse_length(tolerance, kAutoToleranceMultiple, &length, &error);
    mesh_options.tolerance =
        length.automatic ? length.resolve(preprocess::read_preprocess_resolution(ws)) : length.value;
  }
  mesh_options.seed = p.seed;
  mesh_options.threads = resolve_threads(p, 0);
  const RegistrationEvaluation ev = evaluate_registration(p, ws);
  const double res = ev.resolution > 0 ? ev.resolution : 1.0;
  std::printf("registration against %s\n  poses: %s\n", p.ground_truth_file.c_str(), ev.poses_from.c_str());
  const auto length = [&](double v) { return readable_length(v, p.units); };
  // Degrees and lengths as people read them (registration.yaml keeps every digit).
  std::printf("  %-20s %12s %14s %10s\n", "scan", "rotation", "translation", "x res");
  for (const auto& s : ev.scans) {
    if (!s.registered) {
      std::printf("  %-20s %12s\n", s.scan.c_str(), "not registered");
    } else {
      std::printf("  %-20s %12s %14s %10.3f\n", s.scan.c_str(), readable_angle(s.rotation_deg).c_str(),
                  length(s.translation).c_str(), s.translation / res);
    }
  }
  std::printf("  scans: median %s / %s, max %s / %s (%zu scans after the first)\n",
              readable_angle(ev.scan_rotation.median).c_str(), length(ev.scan_translation.median).c_str(),
              readable_angle(ev.scan_rotation.max).c_str(), length(ev.scan_translation.max).c_str(),
              ev.scan_rotation.count);
  std::printf("  %-22s %8s %8s %12s %14s\n", "pair (source->target)", "accepted", "overlap", "rotation",
              "translation");
  for (const auto& q : ev.pairs) {
    const std::string overlap = q.true_overlap >= 0 ? readable_percent(q.true_overlap) : "-";
    std::printf("  %-22s %8s %8s %12s %14s\n", (q.source + "->" + q.target).c_str(),
                q.accepted ? "yes" : "no", overlap.c_str(), readable_angle(q.rotation_deg).c_str(),
                length(q.translation).c_str());
  }
  std::printf("  pairs (%s): %zu accepted of %zu; median %s / %s, max %s / %s\n", ev.pairs_from.c_str(),
              ev.pair_rotation.count, ev.pairs.size(), readable_angle(ev.pair_rotation.median).c_str(),
              length(ev.pair_translation.median).c_str(), readable_angle(ev.pair_rotation.max).c_str(),
              length(ev.pair_translation.max).c_str());
  if (ev.spread.pairs > 0) {
    std::printf(
        "  overlap spread (1.4826 x median point-to-plane distance, %zu pairs overlapping >= %.0f %%): "
        "sum %s under these poses, %s under the ground truth; these poses lower in %zu of %zu\n",
        ev.spread.pairs, 100 * kSpreadMinOverlap, length(ev.spread.estimate_sum).c_str(),
        length(ev.spread.truth_sum).c_str(), ev.spread.estimate_lower, ev.spread.pairs);
  }
  const std::string out = ws.file("evaluation", "registration.yaml");
  atomic_write_text(out, evaluation_to_yaml(ev));
  std::printf("  written to %s\n", out.c_str());
  std::fflush(stdout);
  evaluate_workspace_mesh(p, ws, mesh_options);
  return kExitOk;
}

// workspace/report.html unless -o says otherwise.
std::string default_report_path(const Project& p) { return Workspace(p.workspace).root() + "/report.html"; }

void write_report(const Project& p, const report::ReportOptions& options, std::string output) {
  if (output.empty()) output = default_report_path(p);
  const Workspace ws(p.workspace);
  const WorkspaceLock lock(ws.root(), WorkspaceLock::Mode::kShared);
  const report::ReportData data = report::collect_report(p, ws, stages_in_order(), options);
  const std::string html = report::render_report_html(data, report::viewer_script());
  atomic_write_text(output, html);
  std::printf("wrote %s (%s)\n", output.c_str(),
              readable_memory(static_cast<double>(html.size()) / (1 << 20)).c_str());
}

int cmd_report(const std::string& path, report::ReportOptions options, const std::string& output) {
  const Project p = load(path);
  options.threads = resolve_threads(p, options.threads);
  write_report(p, options, output);
  return kExitOk;
}

struct ExportRequest {
  std::string pairs;   // --pairs FILE.yaml
  std::string poses;   // --poses FILE.conf
  std::string mesh;    // --mesh FILE.{ply,obj,off,stl}
  bool ascii = false;  // --ascii: PLY as text
  std::string cloud;   // --cloud FILE.ply
  bool color_by_scan = false;
  bool allow_stale = false;  // --allow-stale: export files of a stage that is not done, saying so
  std::string units;         // --units UNIT: mesh and cloud converted from the project's units
  double scale = 0;          // --scale FACTOR: mesh and cloud multiplied by it (0 = not given)
  std::string decimate;      // --decimate LEN: the mesh decimated within LEN ("" = not)
};

// The factor --units or --scale asks for, and the words that say so ("" for none). Throws
// UsageError when it cannot apply.
double export_scale(const Project& p, const ExportRequest& request, std::string* said) {
  if (request.units.empty() && request.scale == 0) return 1.0;
  if (request.mesh.empty() && request.cloud.empty())
    throw UsageError(request.units.empty() ? "--scale" : "--units", "applies to --mesh and --cloud only");
  if (!request.units.empty()) {
    if (!metres_per_unit(request.units))
      throw UsageError("--units",
                       "unknown unit '" + request.units + "' (known: " + known_length_units() + ")");
    const std::optional<double> factor = unit_scale(p.units, request.units);
    if (!factor)
      throw UsageError("--units", "the project's units '" + p.units + "' are not a known length unit (" +
                                      known_length_units() + "): give --scale instead");
    *said = "in " + request.units + " (x " + format_number(*factor) + " from " + p.units + ")";
    return *factor;
  }
  if (!(request.scale > 0) || !std::isfinite(request.scale))
    throw UsageError("--scale", "must be positive and finite, got " + format_number(request.scale));
  *said = "scaled by " + format_number(request.scale);
  return request.scale;
}

int cmd_export(const std::string& path, const ExportRequest& request) {
  const Project p = load(path);
  const Workspace ws(p.workspace);
  const WorkspaceLock lock(ws.root(), WorkspaceLock::Mode::kShared);
  const auto statuses = stage_statuses(p, stages_in_order(), read_manifest(ws.manifest()));
  const auto status_of = [&](const std::string& stage) -> const StageStatus& {
    for (const auto& s : statuses)
      if (s.stage->name() == stage) return s;
    throw StageError(exporter::kExportStageName, "no stage " + stage);
  };
  // Files of a stage that is not done are not this project's current result.
  const auto require_done = [&](const std::string& stage) {
    const StageStatus& s = status_of(stage);
    if (s.state == StageState::kDone) return;
    std::string what = stage + " is " + state_name(s.state);
    if (!s.reason.empty() && s.reason != state_name(s.state)) what += " (" + s.reason + ")";
    if (!request.allow_stale) {
      throw StageError("export", what + ": run the project first, or give --allow-stale to export its last files");
    }
    std::fprintf(stderr, "scan2mesh: warning: %s; exporting its last files as --allow-stale asks\n", what.c_str());
  };
  const std::string& pairs_out = request.pairs;
  const std::string& poses_out = request.poses;
  if (pairs_out.empty() && poses_out.empty() && request.mesh.empty() && request.cloud.empty()) {
    throw UsageError("export", "nothing to export: give --mesh FILE, --cloud FILE.ply, --pairs FILE.yaml or "
                               "--poses FILE.conf");
  }
  std::string scale_said;
  const double scale = export_scale(p, request, &scale_said);
  const std::string scale_note = scale_said.empty() ? "" : ", " + scale_said;
  // Check both names before any work, so a typo does not fail after a long write.
  if (!request.mesh.empty()) {
    try {
      mesh_format_for(request.mesh);
    } catch (const IoError& e) {
      throw UsageError("--mesh", e.what());
    }
  }
  if (!request.cloud.empty() && lower_extension(request.cloud) != ".ply") {
    throw UsageError("--cloud", request.cloud + ": the cloud is written as PLY: use a .ply file name");
  }
  double decimate_error = 0;
  if (!request.decimate.empty()) {
    if (request.mesh.empty()) throw UsageError("--decimate", "applies to --mesh only");
    Length length;
    std::string error;
    parse_length(request.decimate, kAutoDecimateMultiple, &length, &error);
    decimate_error =
        length.automatic ? length.resolve(preprocess::read_preprocess_resolution(ws)) : length.value;
  }
  if (!request.mesh.empty() || !request.cloud.empty()) require_done(surface::kSurfaceStageName);
  if (!request.mesh.empty()) {
    bool local_frame = false;
    size_t faces_before = 0;
    const MeshReport report = exporter::export_mesh_file(ws, request.mesh, !request.ascii, &local_frame,
                                                         scale, decimate_error, &faces_before);
    char decimated[96] = "";
    if (decimate_error > 0)
      std::snprintf(decimated, sizeof decimated, ", decimated from %zu faces within %.3g", faces_before,
                    decimate_error);
    std::printf("wrote %s (from %s): %s%s%s\n", request.mesh.c_str(), surface::surface_mesh_path(ws).c_str(),
                exporter::mesh_report_brief(report).c_str(), decimated, scale_note.c_str());
    if (local_frame)
      std::printf("note: %s\n",
                  exporter::stl_local_frame_note(preprocess::read_preprocess_offset(ws)).c_str());
  }
  if (!request.cloud.empty()) {
    const size_t n = exporter::export_cloud_file(ws, request.cloud, request.color_by_scan, scale);
    std::printf("wrote %s (from %s): %zu points%s%s\n", request.cloud.c_str(),
                surface::surface_cloud_path(ws).c_str(), n, request.color_by_scan ? ", coloured by scan" : "",
                scale_note.c_str());
  }
  if (!pairs_out.empty()) {
    // The refined pairs, or the initial ones while pairwise_icp has never run.
    std::string from, stage;
    const std::pair<const char*, std::string> candidates[] = {
        {icp::kStageName, icp::refined_pairs_path(ws)},
        {align::kInitialAlignmentStageName, align::initial_pairs_path(ws)}};
    for (const auto& [candidate, path] : candidates) {
      if (file_exists(path) || status_of(candidate).record != nullptr) {
        stage = candidate;
        from = path;
        break;
      }
    }
    if (from.empty()) throw StageError("export", "no pair results in the workspace yet: run the registration stages first");
    require_done(stage);
    if (!file_exists(from)) throw StageError("export", stage + " wrote no " + from + " yet");
    write_pairs(pairs_out, read_pairs(from));
    std::printf("wrote %s (from %s)\n", pairs_out.c_str(), from.c_str());
  }
  if (!poses_out.empty()) {
    const std::string from = relax::global_poses_path(ws);
    if (!file_exists(from)) throw StageError("export", "no global poses in the workspace yet: run global_relaxation first");
    require_done(relax::kStageName);
    // The workspace's poses are between local frames; exported, they apply to the scan files as
    // written (file -> files' common frame), the offset folded into the translations.
    ConfFile conf = read_conf(from);
    const Eigen::Vector3d offset = preprocess::read_preprocess_offset(ws);
    for (auto& e : conf.entries) e.pose = pose_to_file_frame(e.pose, offset);
    write_conf(poses_out, conf);
    std::printf("wrote %s (from %s)\n", poses_out.c_str(), from.c_str());
  }
  return kExitOk;
}

}  // namespace

int run_cli(int argc, char** argv) {
  CLI::App app{"scan2mesh: overlapping 3D scans in, one clean triangle mesh out"};
  app.set_version_flag("--version", std::string("scan2mesh ") + kVersion);
  app.require_subcommand(1);

  std::string project;
  RunOptions run_options;
  bool quiet = false;
  auto* run = app.add_subcommand("run", "Run the stages that are missing or stale");
  run->add_option("project", project, "Project file (YAML)")->required();
  run->add_option("--from", run_options.from, "Run this stage and every later one, even if up to date");
  run->add_option("--until", run_options.until, "Stop after this stage");
  run->add_option("--only", run_options.only, "Run just this stage (its inputs must be up to date)");
  run->add_flag("--force", run_options.force, "Run every selected stage even if up to date");
  run->add_option("-j,--threads", run_options.threads, "Worker threads (default: the project's threads, else all cores)")
      ->check(CLI::Range(0, kMaxThreads));
  run->add_flag("-q,--quiet", quiet, "No progress output");
  bool run_report = false;
  run->add_flag("--report", run_report, "At the end, write the HTML report to workspace/report.html");

  auto* status = app.add_subcommand("status", "Show each stage: done, stale (why), not run or failed");
  status->add_option("project", project, "Project file (YAML)")->required();

  auto* validate = app.add_subcommand("validate", "Check a project file; list every problem as FILE:LINE:COL");
  validate->add_option("project", project, "Project file (YAML)")->required();

  std::string init_dir, init_output, init_poses, init_name;
  bool init_force = false;
  auto* init = app.add_subcommand("init", "Write a commented project file for the scans in a folder");
  init->add_option("dir", init_dir, "Folder holding the scans")->required();
  init->add_option("-o,--output", init_output, "Project file to write (default: DIR/project.yaml)");
  init->add_option("--initial-poses", init_poses, "Stanford .conf to use as initial poses");
  init->add_option("--name", init_name, "Project name (default: the folder's name)");
  init->add_flag("--force", init_force, "Overwrite an existing project file");

  MeshEvaluationOptions mesh_evaluation;
  std::string tolerance;
  auto* evaluate = app.add_subcommand(
      "evaluate",
      "Compare the workspace's poses and pairs with the ground truth, and its mesh with the aligned scans");
  evaluate->add_option("project", project, "Project file (YAML)")->required();
  evaluate
      ->add_option(
          "--tolerance", tolerance,
          "Mesh distance counted as reached, in scan units or auto*K (x resolution); default 1 mm for "
          "metric units (2 x the scans' noise when coarser), else 2 x resolution")
      ->check(check_tolerance);
  evaluate->add_option("--samples", mesh_evaluation.samples, "Points sampled on the mesh for accuracy")
      ->check(CLI::PositiveNumber);

  report::ReportOptions report_options;
  report_options.threads = 0;  // the project's setting
  std::string report_output;
  auto* report_cmd = app.add_subcommand(
      "report", "Write one self-contained HTML page: pair graph, plots, heat map and mesh in 3D");
  report_cmd->add_option("project", project, "Project file (YAML)")->required();
  report_cmd->add_option("-o,--output", report_output, "The page to write (default: workspace/report.html)");
  report_cmd->add_option("--max-points", report_options.max_cloud_points, "Heat-map points shown at most")
      ->check(CLI::PositiveNumber);
  report_cmd
      ->add_option("--max-faces", report_options.max_mesh_faces, "Mesh faces shown (decimated to about this)")
      ->check(CLI::PositiveNumber);
  report_cmd->add_flag("!--no-evaluation", report_options.evaluate,
                       "Leave out the comparison with the project's ground truth");
  report_cmd->add_option("-j,--threads", report_options.threads, "Worker threads (default: the project's)")
      ->check(CLI::Range(0, kMaxThreads));

  ExportRequest export_request;
  auto* exp = app.add_subcommand("export", "Write results for other tools");
  exp->add_option("project", project, "Project file (YAML)")->required();
  exp->add_option("--mesh", export_request.mesh,
                  "The surface mesh; format from the extension: .ply .obj .off .stl");
  exp->add_flag("--ascii", export_request.ascii, "With --mesh FILE.ply: ascii PLY instead of binary");
  exp->add_option("--cloud", export_request.cloud, "The merged aligned cloud as PLY");
  exp->add_flag("--color-by-scan", export_request.color_by_scan, "With --cloud: one colour per scan");
  exp->add_option("--pairs", export_request.pairs, "Pair results as YAML (see docs/formats.md)");
  exp->add_option("--poses", export_request.poses, "Global poses as a Stanford .conf");
  auto* units_opt = exp->add_option("--units", export_request.units,
                                    "With --mesh / --cloud: convert from the project's units to this one "
                                    "(um mm cm dm m km in ft)");
  exp->add_option("--scale", export_request.scale,
                  "With --mesh / --cloud: multiply coordinates by this factor")
      ->excludes(units_opt);
  exp->add_option("--decimate", export_request.decimate,
                  "With --mesh: decimate it within this distance of its vertices (scan units, or auto*K: "
                  "K x resolution; auto = auto*1)")
      ->check(check_decimate);
  exp->add_flag("--allow-stale", export_request.allow_stale,
                "Export the last files of a stage that is stale, failed or interrupted (with a warning)");

  WorkflowOptions workflow_options;
  auto* workflow = app.add_subcommand(
      "workflow",
      "Write a Snakefile that runs the project as jobs (local cores or Slurm; docs/scale-out.md)");
  workflow->add_option("project", project, "Project file (YAML)")->required();
  workflow
      ->add_option("-o,--output", workflow_options.dir, "Folder for the Snakefile, its config and profiles")
      ->required();
  workflow
      ->add_option("--shards", workflow_options.shards,
                   "Jobs per shardable stage (default: one per ten scans, 1 to 64)")
      ->check(CLI::Range(1, 100000));
  workflow->add_flag("--force", workflow_options.force, "Overwrite an existing Snakefile");

  std::string job_stage, job_shard, job_stamps;
  int job_shards = 0, job_threads = 0;
  bool job_quiet = false;
  auto* job = app.add_subcommand("job", "One job of a workflow (what the Snakefile's rules call)");
  job->require_subcommand(1);
  auto* job_shard_cmd = job->add_subcommand("shard", "Compute one shard of a stage's pairs");
  job_shard_cmd->add_option("stage", job_stage, "The stage")->required();
  job_shard_cmd->add_option("project", project, "Project file (YAML)")->required();
  job_shard_cmd->add_option("--shard", job_shard, "K/N: shard K (from 0) of N")->required();
  auto* job_prepare_cmd =
      job->add_subcommand("prepare", "Write what a stage's shards read (its candidate pairs, features)");
  job_prepare_cmd->add_option("stage", job_stage, "The stage")->required();
  job_prepare_cmd->add_option("project", project, "Project file (YAML)")->required();
  std::string job_step, job_scan;
  auto* job_scan_cmd = job->add_subcommand("scan", "Run one step of a stage for one scan (preprocess)");
  job_scan_cmd->add_option("stage", job_stage, "The stage")->required();
  job_scan_cmd->add_option("project", project, "Project file (YAML)")->required();
  job_scan_cmd->add_option("--step", job_step, "The step (preprocess: survey, at_spacing, at_resolution)")
      ->required();
  job_scan_cmd->add_option("--scan", job_scan, "The scan's name")->required();
  auto* job_gather_cmd = job->add_subcommand(
      "gather",
      "Write the file a step's jobs per scan read of every scan (preprocess: the spacing, the resolution)");
  job_gather_cmd->add_option("stage", job_stage, "The stage")->required();
  job_gather_cmd->add_option("project", project, "Project file (YAML)")->required();
  job_gather_cmd
      ->add_option("--step", job_step, "The step whose jobs read it (preprocess: at_spacing, at_resolution)")
      ->required();
  auto* job_join_cmd =
      job->add_subcommand("join", "Gather a stage's shards or per-scan files into its files and record it");
  job_join_cmd->add_option("stage", job_stage, "The stage")->required();
  job_join_cmd->add_option("project", project, "Project file (YAML)")->required();
  job_join_cmd
      ->add_option("--shards", job_shards,
                   "N: how many shards were computed (not for a stage with jobs per scan)")
      ->check(CLI::PositiveNumber);
  for (CLI::App* sub : {job_prepare_cmd, job_shard_cmd, job_scan_cmd, job_gather_cmd, job_join_cmd}) {
    sub->add_option("-j,--threads", job_threads,
                    "Worker threads (default: the project's threads, else all cores)")
        ->check(CLI::Range(0, kMaxThreads));
    sub->add_flag("-q,--quiet", job_quiet, "No progress output");
  }
  auto* job_plan_cmd =
      job->add_subcommand("plan", "Print each job's files and needs (YAML) and update the stamps");
  job_plan_cmd->add_option("project", project, "Project file (YAML)")->required();
  job_plan_cmd->add_option("--shards", job_shards, "Shards per shardable stage (default: one per ten scans)");
  job_plan_cmd->add_option("--stamps", job_stamps, "Folder of the stages' config stamps")->required();

  for (CLI::App* sub : {run, status, evaluate, report_cmd, exp, workflow, job_prepare_cmd, job_shard_cmd,
                        job_scan_cmd, job_gather_cmd, job_join_cmd, job_plan_cmd}) {
    sub->add_option("--workspace", g_workspace_override, "Use this workspace folder instead of the project's");
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // One line, as every other argument error (CLI11 would add a second "Run with --help").
    std::fprintf(stderr, "scan2mesh: %s (see scan2mesh --help)\n", e.what());
    return kExitInvalid;
  }

  try {
    if (*run) return cmd_run(project, run_options, quiet, run_report);
    if (*report_cmd) return cmd_report(project, report_options, report_output);
    if (*status) return cmd_status(project);
    if (*validate) return cmd_validate(project);
    if (*evaluate) return cmd_evaluate(project, mesh_evaluation, tolerance);
    if (*exp) return cmd_export(project, export_request);
    if (*workflow) return cmd_workflow(project, workflow_options);
    if (*job_prepare_cmd) return cmd_job_prepare(project, job_stage, job_threads, job_quiet);
    if (*job_shard_cmd) return cmd_job_shard(project, job_stage, job_shard, job_threads, job_quiet);
    if (*job_scan_cmd) return cmd_job_scan(project, job_stage, job_step, job_scan, job_threads, job_quiet);
    if (*job_gather_cmd) return cmd_job_gather(project, job_stage, job_step, job_threads, job_quiet);
    if (*job_join_cmd) return cmd_job_join(project, job_stage, job_shards, job_threads, job_quiet);
    if (*job_plan_cmd) return cmd_job_plan(project, job_shards, job_stamps);
    if (*init) return cmd_init(init_dir, init_output, init_poses, init_name, init_force);
  } catch (const ConfigError& e) {
    for (const auto& issue : e.issues()) std::fprintf(stderr, "%s\n", issue.format().c_str());
    std::fprintf(stderr, "scan2mesh: %zu problem(s) in the project; nothing was run\n", e.issues().size());
    return kExitInvalid;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "scan2mesh: %s\n", e.what());
    return kExitInvalid;
  } catch (const Cancelled&) {
    std::fprintf(stderr, "scan2mesh: interrupted\n");
    return 128 + g_signal;
  } catch (const Error& e) {
    std::fprintf(stderr, "scan2mesh: error: %s\n", e.what());
    return kExitFailure;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scan2mesh: internal error: %s\n", e.what());
    return kExitFailure;
  }
  return kExitInvalid;
}

}  // namespace s2m
