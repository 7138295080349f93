#include "stages/pairwise_icp/pairwise_icp_stage.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>

#include "pipeline/core/errors.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/scan_io.h"
#include "stages/pairwise_icp/icp.h"
#include "stages/preprocess/preprocess_stage.h"

namespace s2m {

namespace {

constexpr const char* kInitialStage = "initial_alignment";

std::string percent(double share) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %%", 100.0 * share);
  return buf;
}

// Share of source points within `distance` of the target under `transform`.
double overlap_share(const PointCloud& source, const KdTree& target_tree, const Eigen::Isometry3d& transform,
                     double distance, int threads) {
  if (source.empty()) return 0.0;
  std::vector<Eigen::Vector3f> moved(source.size());
  const Eigen::Isometry3f t = transform.cast<float>();
  for (size_t i = 0; i < source.size(); ++i) moved[i] = t * source.points[i];
  std::vector<int> idx;
  std::vector<float> d2;
  target_tree.knn(moved.data(), moved.size(), 1, &idx, &d2, threads);
  const float limit = static_cast<float>(distance * distance);
  const size_t inside = std::count_if(d2.begin(), d2.end(), [&](float d) { return d <= limit; });
  return static_cast<double>(inside) / static_cast<double>(source.size());
}

class PairwiseIcpStage : public Stage {
 public:
  const std::string& name() const override { return name_; }
  const SectionSchema& schema() const override { return icp::icp_schema(); }

  std::vector<std::string> inputs(const Project& project, const Workspace& ws) const override {
    std::vector<std::string> in;
    for (const auto& s : project.scans) in.push_back(preprocessed_cloud_path(ws, s.name));
    in.push_back(preprocess_summary_path(ws));
    in.push_back(ws.file(kInitialStage, "pairs.yaml"));
    return in;
  }

  std::vector<std::string> outputs(const Project&, const Workspace& ws) const override {
    return {ws.file(name_, "pairs.yaml")};
  }

  void run(StageContext& ctx) const override {
    const Project& project = *ctx.project;
    const Workspace& ws = *ctx.workspace;
    const icp::IcpOptions options = icp::icp_schema().decode_or_throw(project.stage_section(name_), project.file);
    const double resolution = read_preprocess_resolution(ws);
    const icp::IcpSettings settings = icp::resolve(options, resolution, ctx.threads);
    const double overlap_distance = options.overlap_distance.resolve(resolution);
    const PairsFile initial = read_pairs(ws.file(kInitialStage, "pairs.yaml"));

    std::map<std::string, PointCloud> clouds;
    for (const auto& s : project.scans) clouds[s.name] = read_point_cloud(preprocessed_cloud_path(ws, s.name));
    // One KD-tree per target scan, built when first needed and kept for every later pair.
    std::map<std::string, std::unique_ptr<KdTree>> trees;

    PairsFile out;
    out.stage = name_;
    out.resolution = resolution;
    ProgressCounter progress(ctx.progress, name_, "pairs", initial.pairs.size());
    size_t accepted = 0, refined = 0, iterations = 0;
    double seconds = 0;
    YAML::Node per_pair(YAML::NodeType::Sequence);
    for (const PairResult& in : initial.pairs) {
      ctx.cancel->check();
      PairResult p;
      p.source = in.source;
      p.target = in.target;
      p.transform = in.transform;
      p.method = in.method;
      if (!clouds.count(in.source) || !clouds.count(in.target)) {
        throw StageError(name_, "initial alignment names a scan that is not in the project: " + in.source + " / " +
                                    in.target);
      }
      if (!in.accepted) {
        p.accepted = false;
        p.reason = "initial alignment: " + in.reason;
        out.pairs.push_back(p);
        progress.add();
        continue;
      }
      const PointCloud& source = clouds[in.source];
      const PointCloud& target = clouds[in.target];
      auto& tree = trees[in.target];
      if (!tree) tree = std::make_unique<KdTree>(target.points);

      const icp::IcpResult r = icp::align(source, target, *tree, in.transform, settings, ctx.cancel);
      ++refined;
      iterations += r.iterations;
      seconds += r.seconds;
      p.method = std::string(in.method) + "+icp";
      p.transform = r.transform;
      p.fitness = r.fitness;
      p.inlier_rmse = r.inlier_rmse;
      p.inliers = r.correspondences;
      p.iterations = r.iterations;
      p.converged = r.converged;
      p.termination = icp::termination_reason_name(r.termination);
      p.information = r.information;
      p.has_information = true;
      for (const auto& it : r.trace) p.error_trace.push_back(std::sqrt(std::max(0.0, it.mse)));
      p.overlap = overlap_share(source, *tree, r.transform, overlap_distance, ctx.threads);
      if (r.termination == icp::TerminationReason::kTooFewCorrespondences) {
        p.reason = "ICP found too few correspondences";
      } else if (p.overlap < options.min_overlap) {
        p.reason = "overlap " + percent(p.overlap) + " < min_overlap " + percent(options.min_overlap);
      }
      p.accepted = p.reason.empty();
      accepted += p.accepted ? 1 : 0;
      YAML::Node m;
      m["pair"] = p.source + "->" + p.target;
      m["iterations"] = r.iterations;
      m["seconds"] = r.seconds;
      per_pair.push_back(m);
      out.pairs.push_back(std::move(p));
      progress.add();
    }
    write_pairs(ws.file(name_, "pairs.yaml"), out);

    ctx.metrics["pairs"] = out.pairs.size();
    ctx.metrics["refined"] = refined;
    ctx.metrics["accepted"] = accepted;
    ctx.metrics["iterations"] = iterations;
    ctx.metrics["icp_seconds"] = seconds;
    ctx.metrics["per_pair"] = per_pair;
    char line[160];
    std::snprintf(line, sizeof line, "%zu pairs refined, %zu accepted; %zu ICP iterations in %.2f s", refined,
                  accepted, iterations, seconds);
    ctx.summary.push_back(line);
  }

 private:
  std::string name_ = icp::kStageName;
};

}  // namespace

std::unique_ptr<Stage> make_pairwise_icp_stage() { return std::make_unique<PairwiseIcpStage>(); }

}  // namespace s2m
