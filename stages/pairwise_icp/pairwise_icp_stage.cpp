// The pairwise_icp stage adapter and refine_pairs(): ICP per accepted pair, then the overlap and
// noise-level checks that decide whether the refined pair is accepted, and its degeneracy test.
#include "stages/pairwise_icp/pairwise_icp_stage.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "config/schema.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/overlap.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/scan_io.h"
#include "stages/initial_alignment/initial_alignment_stage.h"
#include "stages/pairwise_icp/degeneracy.h"
#include "stages/pairwise_icp/icp.h"
#include "stages/preprocess/preprocess_stage.h"

namespace s2m::icp {

namespace {

// Overlapping points whose normals differ by more than this are left out of the plane RMSE (they
// pair across a fold or a thin part, not with the same surface).
constexpr double kCosNoiseCheckAngle = 0.8660254037844387;  // cos 30 degrees

std::string percent(double share) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %%", 100.0 * share);
  return buf;
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

// RMS distance of the source points within `distance` of the target (normals agreeing, target
// partner not on its boundary) to the target's tangent planes, under `transform`.
double overlap_plane_rmse(const PointCloud& source, const PointCloud& target, const KdTree& tree,
                          const std::vector<uint8_t>& boundary, const Eigen::Isometry3d& transform,
                          double distance, int threads) {
  if (!source.has_normals() || !target.has_normals()) return 0;
  const std::vector<double> d =
      overlap_plane_distances(source, target, tree, transform, distance, kCosNoiseCheckAngle, boundary, threads);
  double sum = 0;
  for (const double v : d) sum += v * v;  // in source order: the sum's order is fixed
  const size_t count = d.size();
  return count > 0 ? std::sqrt(sum / static_cast<double>(count)) : 0.0;
}

class PairwiseIcpStage : public Stage {
 public:
  const std::string& name() const override { return name_; }
  const SectionSchema& schema() const override { return icp::icp_schema(); }

  void check(const Project& project, IssueList* issues) const override {
    const YAML::Node section = project.stage_section(name_);
    const icp::IcpOptions options = icp::icp_schema().decode_or_throw(section, project.file);
    add_check_issue(section, "stages." + name_, [&] { icp::check_options(options); }, issues);
  }

  std::vector<std::string> inputs(const Project& project, const Workspace& ws) const override {
    std::vector<std::string> in = preprocess::preprocess_outputs(project, ws);
    in.push_back(align::initial_pairs_path(ws));
    return in;
  }

  std::vector<std::string> outputs(const Project&, const Workspace& ws) const override {
    return {refined_pairs_path(ws)};
  }

  void run(StageContext& ctx) const override {
    const Project& project = *ctx.project;
    const Workspace& ws = *ctx.workspace;
    const icp::IcpOptions options =
        icp::icp_schema().decode_or_throw(project.stage_section(name_), project.file);
    const double resolution = preprocess::read_preprocess_resolution(ws);
    const PairsFile initial = align::read_initial_pairs(ws);
    std::vector<std::string> names;
    for (const auto& s : project.scans) names.push_back(s.name);
    const std::vector<PointCloud> clouds = preprocess::read_preprocessed_clouds(project, ws);
    PairSetRefinement r = refine_pairs(clouds, names, initial.pairs, options, resolution, ctx.threads,
                                       ctx.cancel, ctx.progress);
    PairsFile out;
    out.stage = name_;
    out.resolution = resolution;
    out.pairs = std::move(r.pairs);
    write_pairs(refined_pairs_path(ws), out);

    const size_t refined = std::count_if(out.pairs.begin(), out.pairs.end(),
                                         [](const PairResult& p) { return p.has_information; });
    const size_t accepted =
        std::count_if(out.pairs.begin(), out.pairs.end(), [](const PairResult& p) { return p.accepted; });
    ctx.metrics["pairs"] = out.pairs.size();
    ctx.metrics["refined"] = refined;
    ctx.metrics["accepted"] = accepted;
    ctx.metrics["iterations"] = r.iterations;
    ctx.metrics["icp_seconds"] = r.seconds;
    char line[160];
    std::snprintf(line, sizeof line, "%zu pairs refined, %zu accepted; %zu ICP iterations in %.2f s", refined,
                  accepted, r.iterations, r.seconds);
    ctx.summary.push_back(line);
    // Degenerate accepted pairs, with their weak directions (target frame).
    std::string list;
    size_t degenerate = 0;
    for (const PairResult& p : out.pairs) {
      if (!p.accepted || !p.constraint.degenerate) continue;
      ++degenerate;
      std::string dirs;
      for (const WeakDirection& w : p.constraint.weak) dirs += (dirs.empty() ? "" : ", ") + icp::describe(w);
      list += (list.empty() ? ": " : "; ") + p.source + "->" + p.target + " (" + dirs + ")";
    }
    ctx.metrics["degenerate"] = degenerate;
    if (degenerate > 0) ctx.summary.push_back(std::to_string(degenerate) + " pairs degenerate" + list);
  }

 private:
  std::string name_ = icp::kStageName;
};

}  // namespace

PairSetRefinement refine_pairs(const std::vector<PointCloud>& clouds, const std::vector<std::string>& names,
                               const std::vector<PairResult>& initial, const icp::IcpOptions& options,
                               double resolution, int threads, const CancelToken* cancel,
                               const ProgressSink* progress) {
  const std::string stage = icp::kStageName;
  const icp::ResolvedIcpOptions settings = icp::resolve(options, resolution, threads);
  const double overlap_distance = options.overlap_distance.resolve(resolution);
  const auto index = [&](const std::string& name) {
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) throw StageError(stage, "a pair names a scan that is not in the project: " + name);
    return static_cast<size_t>(it - names.begin());
  };
  std::vector<std::unique_ptr<KdTree>> trees(clouds.size());
  std::vector<std::vector<uint8_t>> boundaries(clouds.size());
  std::vector<double> noise(clouds.size(), -1.0);  // -1 = not measured yet
  // Each scan's tree, boundary flags and noise, built on first use.
  const auto prepare = [&](size_t i) {
    if (trees[i]) return;
    trees[i] = std::make_unique<KdTree>(clouds[i].points);
    if (settings.options.reject_boundaries)
      boundaries[i] = icp::boundary_points(clouds[i], *trees[i], settings.boundary_radius,
                                           settings.options.boundary_angle_deg, threads);
    noise[i] = options.max_noise_ratio > 0 ? self_plane_noise(clouds[i], *trees[i], clouds[i].points, threads) : 0.0;
  };
  PairSetRefinement out;
  ProgressCounter counter(progress, stage, "pairs", initial.size());
  for (const PairResult& in : initial) {
    if (cancel) cancel->check();
    const size_t s = index(in.source);
    const size_t t = index(in.target);
    PairResult p;
    p.source = in.source;
    p.target = in.target;
    p.transform = in.transform;
    p.method = in.method;
    if (!in.accepted) {
      p.reason = "initial alignment: " + in.reason;
      out.pairs.push_back(std::move(p));
      counter.add();
      continue;
    }
    prepare(s);
    prepare(t);
    const icp::IcpResult r =
        icp::align(clouds[s], clouds[t], *trees[t], in.transform, settings, boundaries[t], cancel);
    out.iterations += r.iterations;
    out.seconds += r.seconds;
    p.method = in.method + "+icp";
    p.transform = r.transform;
    p.fitness = r.fitness;
    p.inlier_rmse = r.inlier_rmse;
    p.inliers = r.correspondences;
    p.iterations = r.iterations;
    p.converged = r.converged;
    p.termination = icp::termination_reason_name(r.termination);
    p.information = r.information;
    p.has_information = true;
    p.has_plane_information = r.has_plane_information;
    p.plane_information = r.plane_information;
    if (r.has_plane_information)
      p.constraint = icp::analyse_constraint(r.plane_information, r.information, options.degeneracy_ratio);
    for (const auto& it : r.trace) p.error_trace.push_back(std::sqrt(std::max(0.0, it.mse)));
    p.overlap = share_within(clouds[s].points, r.transform, *trees[t], overlap_distance, threads);
    if (r.termination == icp::TerminationReason::kTooFewCorrespondences) {
      p.reason = "ICP found too few correspondences";
    } else if (p.overlap < options.min_overlap) {
      p.reason = "overlap " + percent(p.overlap) + " < min_overlap " + percent(options.min_overlap);
    } else if (options.max_noise_ratio > 0) {
      const double pair_noise = std::sqrt(0.5 * (noise[s] * noise[s] + noise[t] * noise[t]));
      const double plane_rmse = overlap_plane_rmse(clouds[s], clouds[t], *trees[t], boundaries[t],
                                                   r.transform, overlap_distance, threads);
      if (plane_rmse > options.max_noise_ratio * pair_noise)
        p.reason = "plane RMSE " + number(plane_rmse) + " > max_noise_ratio " +
                   number(options.max_noise_ratio) + " x the scans' noise " + number(pair_noise);
    }
    p.accepted = p.reason.empty();
    out.pairs.push_back(std::move(p));
    counter.add();
  }
  return out;
}

std::unique_ptr<Stage> make_pairwise_icp_stage() { return std::make_unique<PairwiseIcpStage>(); }

std::string refined_pairs_path(const Workspace& ws) { return ws.file(icp::kStageName, "pairs.yaml"); }
PairsFile read_refined_pairs(const Workspace& ws) { return read_pairs(refined_pairs_path(ws)); }

}  // namespace s2m::icp
