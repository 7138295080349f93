#include "stages/initial_alignment/initial_alignment_stage.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <set>

#include "pipeline/core/errors.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/scan_io.h"
#include "stages/initial_alignment/matching.h"
#include "stages/preprocess/preprocess_stage.h"

namespace s2m {

namespace {

constexpr const char* kName = "initial_alignment";

// At most this many descriptors per scan take part in the retrieval score: every k-th one, so
// scoring all pairs stays cheap with hundreds of scans.
constexpr size_t kRetrievalDescriptors = 600;

std::vector<FpfhDescriptor> retrieval_sample(const ScanFeatures& f) {
  const size_t n = f.descriptors.size();
  const size_t step = std::max<size_t>(1, (n + kRetrievalDescriptors - 1) / kRetrievalDescriptors);
  std::vector<FpfhDescriptor> out;
  for (size_t i = 0; i < n; i += step) out.push_back(f.descriptors[i]);
  return out;
}

// How alike two scans' local surfaces are: mutual nearest-neighbour descriptor matches between
// their samples, as a share of the smaller sample. A shared surface patch gives many mutual
// matches; a mean descriptor averages the overlap away. On the simulated blob ring with 4
// neighbours per scan: 14 of 21 overlapping pairs found (mean descriptor: 13; a ratio test 0.8 or
// every descriptor instead of 600: no better) -- smooth shapes have weakly distinctive FPFH.
double retrieval_score(const std::vector<FpfhDescriptor>& a, const std::vector<FpfhDescriptor>& b) {
  if (a.empty() || b.empty()) return 0;
  const auto matches = match_features(a, b, MatchOptions{true, 1.0}, 1);
  return static_cast<double>(matches.size()) / static_cast<double>(std::min(a.size(), b.size()));
}

int index_of(const std::vector<std::string>& names, const std::string& name) {
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) throw StageError(kName, "pair names an unknown scan '" + name + "'");
  return static_cast<int>(it - names.begin());
}

std::pair<int, int> ordered(int a, int b) { return a > b ? std::make_pair(a, b) : std::make_pair(b, a); }

class InitialAlignmentStage : public Stage {
 public:
  const std::string& name() const override { return name_; }
  const SectionSchema& schema() const override { return align_schema(); }

  std::vector<std::string> inputs(const Project& project, const Workspace& ws) const override {
    return preprocess_outputs(project, ws);
  }

  std::vector<std::string> outputs(const Project&, const Workspace& ws) const override {
    return {ws.file(name_, "pairs.yaml")};
  }

  void run(StageContext& ctx) const override {
    const Project& project = *ctx.project;
    const Workspace& ws = *ctx.workspace;
    const AlignOptions options = align_schema().decode_or_throw(project.stage_section(name_), project.file);
    const double resolution = read_preprocess_resolution(ws);
    std::vector<std::string> names;
    std::vector<std::optional<Eigen::Isometry3d>> initial;
    for (const auto& s : project.scans) {
      names.push_back(s.name);
      initial.push_back(s.initial_pose);
    }
    const std::vector<PointCloud> clouds = read_preprocessed_clouds(project, ws);
    PairSetAlignment result = align_all_pairs(clouds, names, initial, options, resolution, project.seed, ctx.threads,
                                              ctx.cancel, ctx.progress);
    PairsFile out;
    out.stage = name_;
    out.resolution = resolution;
    out.pairs = std::move(result.pairs);
    write_pairs(ws.file(name_, "pairs.yaml"), out);

    const size_t n = names.size();
    const size_t accepted = std::count_if(out.pairs.begin(), out.pairs.end(), [](const PairResult& p) { return p.accepted; });
    ctx.metrics["scans"] = n;
    ctx.metrics["candidate_pairs"] = out.pairs.size();
    ctx.metrics["accepted"] = accepted;
    ctx.metrics["feature_seconds"] = result.feature_seconds;
    ctx.metrics["pair_seconds"] = result.pair_seconds;
    char line[200];
    std::snprintf(line, sizeof line, "%zu of %zu candidate pairs accepted (%s; %zu possible pairs)", accepted,
                  out.pairs.size(), align_method_name(options.method), n * (n - 1) / 2);
    ctx.summary.push_back(line);
  }

 private:
  std::string name_ = kName;
};

}  // namespace

std::vector<std::pair<int, int>> candidate_pairs(const std::vector<std::string>& names,
                                                 const std::vector<ScanFeatures>& features,
                                                 const AlignOptions& options) {
  const int n = static_cast<int>(names.size());
  std::set<std::pair<int, int>> chosen;
  if (n <= options.all_pairs_up_to) {
    for (int s = 1; s < n; ++s)
      for (int t = 0; t < s; ++t) chosen.insert({s, t});
  } else {
    std::vector<std::vector<FpfhDescriptor>> sample(n);
    for (int i = 0; i < n; ++i) sample[i] = retrieval_sample(features[i]);
    // The score is symmetric: one matching per unordered pair, into a pre-sized slot.
    std::vector<double> score(static_cast<size_t>(n) * n, 0.0);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < i; ++j) score[i * n + j] = score[j * n + i] = retrieval_score(sample[i], sample[j]);
    for (int i = 0; i < n; ++i) {
      std::vector<std::pair<double, int>> by_distance;  // (-score, scan): best first, lower index on ties
      for (int j = 0; j < n; ++j)
        if (j != i) by_distance.emplace_back(-score[i * n + j], j);
      std::sort(by_distance.begin(), by_distance.end());
      const int k = std::min<int>(options.neighbors_per_scan, static_cast<int>(by_distance.size()));
      for (int m = 0; m < k; ++m) chosen.insert(ordered(i, by_distance[m].second));
    }
  }
  for (const auto& [a, b] : options.pairs) {
    const int ia = index_of(names, a), ib = index_of(names, b);
    if (ia == ib) throw StageError(kName, "pair [" + a + ", " + b + "] names one scan twice");
    chosen.insert(ordered(ia, ib));
  }
  for (const auto& [a, b] : options.exclude_pairs) chosen.erase(ordered(index_of(names, a), index_of(names, b)));
  // Order: by target, then source, so pairs of the first scans come first.
  std::vector<std::pair<int, int>> out(chosen.begin(), chosen.end());
  std::sort(out.begin(), out.end(), [](const auto& x, const auto& y) {
    return x.second != y.second ? x.second < y.second : x.first < y.first;
  });
  return out;
}

PairSetAlignment align_all_pairs(const std::vector<PointCloud>& clouds, const std::vector<std::string>& names,
                                 const std::vector<std::optional<Eigen::Isometry3d>>& initial_poses,
                                 const AlignOptions& options, double resolution, uint64_t seed, int threads,
                                 const CancelToken* cancel, const ProgressSink* progress) {
  check_options(options);
  const size_t n = clouds.size();
  if (names.size() != n) throw StageError(kName, "scan names and clouds differ in number");
  if (options.method == AlignMethod::kGiven) {
    for (size_t i = 0; i < n; ++i) {
      if (i >= initial_poses.size() || !initial_poses[i]) {
        throw StageError(kName, "method given needs an initial pose for every scan; " + names[i] + " has none");
      }
    }
  }
  PairSetAlignment result;
  std::vector<ScanFeatures> features(n);
  std::vector<std::unique_ptr<KdTree>> trees(n);
  ProgressCounter feature_progress(progress, kName, "features", n);
  for (size_t i = 0; i < n; ++i) {
    if (cancel) cancel->check();
    features[i] = compute_scan_features(clouds[i], options, resolution, threads);
    trees[i] = std::make_unique<KdTree>(clouds[i].points);
    result.feature_seconds += features[i].seconds;
    feature_progress.add();
  }
  const auto candidates = candidate_pairs(names, features, options);
  ProgressCounter pair_progress(progress, kName, "pairs", candidates.size());
  for (const auto& [s, t] : candidates) {
    if (cancel) cancel->check();
    Eigen::Isometry3d initial = Eigen::Isometry3d::Identity();
    if (options.method == AlignMethod::kGiven) initial = initial_poses[t]->inverse() * *initial_poses[s];
    // Each pair gets its own seed, so adding or removing a pair leaves the others unchanged.
    const uint64_t pair_seed = seed * 1000003ULL + static_cast<uint64_t>(s) * 1009ULL + static_cast<uint64_t>(t);
    const PairAlignment a =
        align_scans(features[s], features[t], clouds[t], *trees[t], options, resolution, pair_seed, threads, initial);
    result.pair_seconds += a.seconds;
    PairResult p;
    p.source = names[s];
    p.target = names[t];
    p.accepted = a.accepted;
    p.reason = a.reason;
    p.method = align_method_name(a.method);
    p.transform = a.transform;
    p.fitness = a.overlap;
    p.inlier_rmse = a.inlier_rmse;
    p.inliers = static_cast<size_t>(a.inliers);
    p.overlap = a.overlap;
    result.pairs.push_back(std::move(p));
    pair_progress.add();
  }
  return result;
}

std::unique_ptr<Stage> make_initial_alignment_stage() { return std::make_unique<InitialAlignmentStage>(); }

}  // namespace s2m
