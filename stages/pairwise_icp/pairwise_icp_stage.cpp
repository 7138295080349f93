// The pairwise_icp stage adapter and refine_pairs(): ICP per accepted pair, then the overlap and
// noise-level checks that decide whether the refined pair is accepted, and its degeneracy test.
#include "stages/pairwise_icp/pairwise_icp_stage.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>

#include "config/schema.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/overlap.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/scan_io.h"
#include "scan2mesh/version.h"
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
    return {scan_noise_path(ws), refined_pairs_path(ws), pair_keys_path(ws)};
  }

  // A run reuses the refined pairs of the run before whose inputs did not change (pair_keys).
  // The clouds the noise is measured on are kept for the pairs, so each is read once.
  void run(StageContext& ctx) const override {
    std::map<std::string, PointCloud> clouds;
    measure_noise(ctx, &clouds);
    const Refined r = refine(ctx, 0, 1, true, &clouds);
    finish(ctx, r.pairs, r.keys, r.iterations, r.seconds);
  }

  // Shards are contiguous runs of the initial pairs (ordered by target), so each reads few scans.
  bool shardable() const override { return true; }

  // What the shards share: each scan's own noise (noise.yaml), measured once instead of by every
  // shard whose pairs name the scan.
  std::vector<std::string> prepare_outputs(const Project&, const Workspace& ws) const override {
    return {scan_noise_path(ws)};
  }

  void prepare_shards(StageContext& ctx) const override { measure_noise(ctx, nullptr); }

  // noise.yaml: the own noise of each scan of an accepted pair, its cloud read once; with `keep`
  // the clouds are handed over for the pairs.
  void measure_noise(StageContext& ctx, std::map<std::string, PointCloud>* keep) const {
    const Project& project = *ctx.project;
    const Workspace& ws = *ctx.workspace;
    const icp::IcpOptions options =
        icp::icp_schema().decode_or_throw(project.stage_section(name_), project.file);
    const PairsFile initial = align::read_initial_pairs(ws);
    YAML::Emitter out;
    out << YAML::BeginMap << YAML::Key << "noise" << YAML::Value << YAML::BeginSeq;
    std::vector<std::string> used;
    for (const auto& scan : project.scans)
      if (std::any_of(initial.pairs.begin(), initial.pairs.end(), [&](const PairResult& p) {
            return p.accepted && (p.source == scan.name || p.target == scan.name);
          }))
        used.push_back(scan.name);
    ProgressCounter counter(ctx.progress, name_, "scan noise", used.size());
    for (const std::string& scan : used) {
      if (ctx.cancel) ctx.cancel->check();
      PointCloud cloud = read_point_cloud(preprocess::preprocessed_cloud_path(ws, scan));
      out << YAML::Flow << YAML::BeginMap << YAML::Key << "scan" << YAML::Value << scan << YAML::Key
          << "noise" << YAML::Value << exact_number(scan_noise(cloud, options, ctx.threads)) << YAML::EndMap;
      if (keep != nullptr) keep->emplace(scan, std::move(cloud));
      counter.add();
    }
    out << YAML::EndSeq << YAML::EndMap;
    atomic_write_text(scan_noise_path(ws), std::string(out.c_str()) + "\n");
  }

  std::string run_shard(StageContext& ctx, int index, int count) const override {
    // The refined pairs of the run before are still in the workspace while the shards run
    // (Snakemake removes a job's outputs when that job starts: the join's, after the shards).
    const Refined r = refine(ctx, index, count, true, nullptr);
    YAML::Emitter figures;
    figures << YAML::BeginMap << YAML::Key << "iterations" << YAML::Value << r.iterations;
    figures << YAML::Key << "icp_seconds" << YAML::Value << r.seconds;
    figures << YAML::Key << "keys" << YAML::Value << YAML::BeginSeq;
    for (const auto& k : r.keys) figures << k;
    figures << YAML::EndSeq << YAML::EndMap;
    return std::string(figures.c_str()) + "\n" + pairs_to_yaml(r.pairs);
  }

  void join_shards(StageContext& ctx, const std::vector<YAML::Node>& shards) const override {
    PairsFile all;
    std::vector<std::string> keys;
    size_t iterations = 0;
    double seconds = 0;
    const std::string where = refined_pairs_path(*ctx.workspace) + " (shards)";
    for (const YAML::Node& shard : shards) {
      PairsFile part = pairs_from_yaml(shard, where);
      all.stage = part.stage;
      all.resolution = part.resolution;
      for (PairResult& p : part.pairs) all.pairs.push_back(std::move(p));
      for (const YAML::Node& k : shard["keys"]) keys.push_back(k.as<std::string>());
      iterations += shard["iterations"].as<size_t>(0);
      seconds += shard["icp_seconds"].as<double>(0.0);
    }
    if (all.pairs.size() != align::read_initial_pairs(*ctx.workspace).pairs.size() ||
        keys.size() != all.pairs.size())
      throw StageError(name_, "the shards hold " + std::to_string(all.pairs.size()) +
                                  " pairs, not the initial alignment's");
    finish(ctx, all, keys, iterations, seconds);
  }

 private:
  struct Refined {
    PairsFile pairs;
    std::vector<std::string> keys;  // per pair, pair_keys
    size_t iterations = 0;
    double seconds = 0;
  };

  // What a refined pair is computed from: the program version, the stage's options, the
  // resolution, both scans' preprocessed clouds and the pair's initial alignment entry.
  std::vector<std::string> pair_keys(const Project& project, const Workspace& ws, double resolution,
                                     const std::vector<PairResult>& pairs) const {
    const std::string common = std::string("version=") + kVersion +
                               "\nresolution=" + exact_number(resolution) + "\n" +
                               icp::icp_schema().canonical(project.stage_section(name_));
    std::map<std::string, std::string> cloud;
    for (const PairResult& p : pairs)
      for (const std::string& scan : {p.source, p.target})
        if (!cloud.count(scan)) cloud[scan] = sha256_file(preprocess::preprocessed_cloud_path(ws, scan));
    std::vector<std::string> keys;
    for (const PairResult& p : pairs) {
      PairsFile one;
      one.pairs = {p};
      keys.push_back(sha256_text(common + "\nsource=" + cloud[p.source] + "\ntarget=" + cloud[p.target] +
                                 "\n" + pairs_to_yaml(one)));
    }
    return keys;
  }

  // noise.yaml as a value per scan of `names` (-1 for a scan it does not list: one in no accepted
  // pair). Throws IoError for an unreadable file.
  static std::vector<double> read_scan_noise(const Workspace& ws, const std::vector<std::string>& names) {
    const std::string path = scan_noise_path(ws);
    std::vector<double> out(names.size(), -1.0);
    try {
      for (const YAML::Node& n : YAML::LoadFile(path)["noise"]) {
        const auto it = std::find(names.begin(), names.end(), n["scan"].as<std::string>());
        if (it != names.end()) out[static_cast<size_t>(it - names.begin())] = n["noise"].as<double>();
      }
    } catch (const YAML::Exception& e) {
      throw IoError(path, "unreadable scan noise: " + e.msg, e.mark.is_null() ? 0 : e.mark.line + 1);
    }
    return out;
  }

  // The refined pairs of the run before, by key; empty when its files are missing or unreadable.
  std::map<std::string, PairResult> previous_pairs(const Workspace& ws) const {
    std::map<std::string, PairResult> out;
    try {
      if (!file_exists(refined_pairs_path(ws)) || !file_exists(pair_keys_path(ws))) return out;
      const PairsFile before = read_refined_pairs(ws);
      const YAML::Node keys = YAML::LoadFile(pair_keys_path(ws))["keys"];
      if (!keys || !keys.IsSequence() || keys.size() != before.pairs.size()) return out;
      for (size_t k = 0; k < before.pairs.size(); ++k)
        out.emplace(keys[k]["key"].as<std::string>(), before.pairs[k]);
    } catch (const std::exception&) {
      out.clear();  // nothing to reuse: every pair is refined again
    }
    return out;
  }

  // Shard `index` of `count` of the initial pairs refined; only the scans they name are read.
  // With `reuse`, a pair whose key matches one of the run before is taken from it.
  // `loaded`: clouds read already, taken over instead of read again.
  Refined refine(StageContext& ctx, int index, int count, bool reuse,
                 std::map<std::string, PointCloud>* loaded) const {
    const Project& project = *ctx.project;
    const Workspace& ws = *ctx.workspace;
    const icp::IcpOptions options =
        icp::icp_schema().decode_or_throw(project.stage_section(name_), project.file);
    const double resolution = preprocess::read_preprocess_resolution(ws);
    const PairsFile initial = align::read_initial_pairs(ws);
    const size_t total = initial.pairs.size();
    const size_t begin = total * static_cast<size_t>(index) / static_cast<size_t>(count);
    const size_t end = total * static_cast<size_t>(index + 1) / static_cast<size_t>(count);
    const std::vector<PairResult> part(initial.pairs.begin() + begin, initial.pairs.begin() + end);
    Refined out;
    out.keys = pair_keys(project, ws, resolution, part);
    const std::map<std::string, PairResult> before =
        reuse ? previous_pairs(ws) : std::map<std::string, PairResult>();
    std::vector<PairResult> todo;
    for (size_t k = 0; k < part.size(); ++k)
      if (!before.count(out.keys[k])) todo.push_back(part[k]);
    ProgressCounter kept(ctx.progress, name_, "pairs reused from the last run", part.size() - todo.size());
    for (size_t k = 0; k < part.size() - todo.size(); ++k) kept.add();
    std::vector<std::string> names;
    for (const auto& s : project.scans) names.push_back(s.name);
    std::vector<PointCloud> clouds(names.size());
    for (size_t i = 0; i < names.size(); ++i) {
      const bool used = std::any_of(todo.begin(), todo.end(), [&](const PairResult& p) {
        return p.accepted && (p.source == names[i] || p.target == names[i]);
      });
      if (!used) continue;
      if (loaded != nullptr && loaded->count(names[i])) {
        clouds[i] = std::move(loaded->at(names[i]));
      } else {
        clouds[i] = read_point_cloud(preprocess::preprocessed_cloud_path(ws, names[i]));
      }
    }
    if (loaded != nullptr) loaded->clear();  // the scans of reused pairs only: not held through the pairs
    const std::vector<double> noise = read_scan_noise(ws, names);
    PairSetRefinement r =
        refine_pairs(clouds, names, todo, options, resolution, ctx.threads, ctx.cancel, ctx.progress, &noise);
    out.pairs.stage = name_;
    out.pairs.resolution = resolution;
    out.iterations = r.iterations;
    out.seconds = r.seconds;
    size_t next = 0;
    for (size_t k = 0; k < part.size(); ++k) {
      const auto it = before.find(out.keys[k]);
      if (it == before.end()) {
        out.pairs.pairs.push_back(std::move(r.pairs[next++]));
      } else {
        out.pairs.pairs.push_back(it->second);
        out.iterations += static_cast<size_t>(it->second.iterations);
      }
    }
    return out;
  }

  // The refined pairs written and the stage's figures, the same from run() as from a join.
  void finish(StageContext& ctx, const PairsFile& out, const std::vector<std::string>& keys,
              size_t iterations, double seconds) const {
    write_pairs(refined_pairs_path(*ctx.workspace), out);
    YAML::Emitter k;
    k << YAML::BeginMap << YAML::Key << "keys" << YAML::Value << YAML::BeginSeq;
    for (size_t i = 0; i < out.pairs.size(); ++i)
      k << YAML::Flow << YAML::BeginMap << YAML::Key << "source" << YAML::Value << out.pairs[i].source
        << YAML::Key << "target" << YAML::Value << out.pairs[i].target << YAML::Key << "key" << YAML::Value
        << keys[i] << YAML::EndMap;
    k << YAML::EndSeq << YAML::EndMap;
    atomic_write_text(pair_keys_path(*ctx.workspace), std::string(k.c_str()) + "\n");
    const size_t refined = std::count_if(out.pairs.begin(), out.pairs.end(),
                                         [](const PairResult& p) { return p.has_information; });
    const size_t accepted =
        std::count_if(out.pairs.begin(), out.pairs.end(), [](const PairResult& p) { return p.accepted; });
    ctx.metrics["pairs"] = out.pairs.size();
    ctx.metrics["refined"] = refined;
    ctx.metrics["accepted"] = accepted;
    ctx.metrics["iterations"] = iterations;
    ctx.metrics["icp_seconds"] = seconds;
    char line[160];
    std::snprintf(line, sizeof line, "%zu pairs refined, %zu accepted; %zu ICP iterations in %.2f s", refined,
                  accepted, iterations, seconds);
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

  std::string name_ = icp::kStageName;
};

}  // namespace

double scan_noise(const PointCloud& cloud, const icp::IcpOptions& options, int threads) {
  return options.max_noise_ratio > 0 ? self_plane_noise(cloud, KdTree(cloud.points), cloud.points, threads)
                                     : 0.0;
}

PairSetRefinement refine_pairs(const std::vector<PointCloud>& clouds, const std::vector<std::string>& names,
                               const std::vector<PairResult>& initial, const icp::IcpOptions& options,
                               double resolution, int threads, const CancelToken* cancel,
                               const ProgressSink* progress, const std::vector<double>* noise_given) {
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
    noise[i] = noise_given != nullptr ? (*noise_given)[i]
               : options.max_noise_ratio > 0
                   ? self_plane_noise(clouds[i], *trees[i], clouds[i].points, threads)
                   : 0.0;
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
    // With the noise given, the source needs nothing built: only its points are read.
    if (noise_given != nullptr) {
      noise[s] = (*noise_given)[s];
    } else {
      prepare(s);
    }
    prepare(t);
    if (settings.options.association == icp::Association::kProjective && !clouds[t].projection)
      throw StageError(stage, "association projective: scan '" + in.target +
                                  "' has no sensor projection (neither a range grid nor LiDAR rings fit "
                                  "one: see `projection` in preprocess/scans/" +
                                  in.target + ".yaml)");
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
std::string pair_keys_path(const Workspace& ws) { return ws.file(icp::kStageName, "keys.yaml"); }
std::string scan_noise_path(const Workspace& ws) { return ws.file(icp::kStageName, "noise.yaml"); }
PairsFile read_refined_pairs(const Workspace& ws) { return read_pairs(refined_pairs_path(ws)); }

}  // namespace s2m::icp
