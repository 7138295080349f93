#include "stages/initial_alignment/initial_alignment_stage.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <set>
#include <tuple>

#include "config/schema.h"
#include "pipeline/core/coordinate_offset.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/math.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/parallel.h"
#include "pipeline/core/scan_io.h"
#include "pipeline/core/spanning_tree.h"
#include "scan2mesh/version.h"
#include "stages/initial_alignment/feature_file.h"
#include "stages/initial_alignment/matching.h"
#include "stages/preprocess/preprocess_stage.h"

namespace s2m::align {

namespace {

constexpr const char* kName = kInitialAlignmentStageName;

// At most this many descriptors per scan take part in the retrieval: every k-th one.
constexpr size_t kRetrievalDescriptors = 600;
// Each sampled descriptor's nearest neighbours among all scans' samples that the retrieval reads
// (its own scan's included): a match that is not among them is not counted, which bounds the
// work per descriptor however many scans there are.
constexpr int kRetrievalNeighbours = 32;
// Queries searched at once: bounds the neighbour lists held.
constexpr size_t kRetrievalBatch = 1 << 16;

std::vector<FpfhDescriptor> retrieval_sample(const ScanFeatures& f) {
  if (!f.descriptors) return {};
  const std::vector<FpfhDescriptor>& all = f.descriptors->descriptors();
  const size_t n = all.size();
  const size_t step = std::max<size_t>(1, (n + kRetrievalDescriptors - 1) / kRetrievalDescriptors);
  std::vector<FpfhDescriptor> out;
  for (size_t i = 0; i < n; i += step) out.push_back(all[i]);
  return out;
}

// How alike two scans' local surfaces are, for every pair of scans that shares any: the mutual
// nearest-neighbour descriptor matches between their samples, as a share of the smaller sample.
// A shared surface patch gives many mutual matches; a mean descriptor averages the overlap away.
// One exact search over all scans' samples at once finds, for each descriptor, its nearest in
// every scan among its kRetrievalNeighbours nearest overall; only matches found that way count,
// so the cost grows with the number of scans times the search, not with the number of pairs.
// Returns per scan its (other scan, score) with score > 0, ascending by scan.
std::vector<std::vector<std::pair<int, double>>> retrieval_scores(const std::vector<ScanFeatures>& features,
                                                                  int threads) {
  const int n = static_cast<int>(features.size());
  std::vector<FpfhDescriptor> all;
  std::vector<int> owner;
  std::vector<size_t> sample_size(n, 0);
  for (int i = 0; i < n; ++i) {
    std::vector<FpfhDescriptor> s = retrieval_sample(features[i]);
    sample_size[i] = s.size();
    all.insert(all.end(), s.begin(), s.end());
    owner.insert(owner.end(), s.size(), i);
  }
  std::vector<std::vector<std::pair<int, double>>> out(n);
  if (all.size() < 2) return out;
  const DescriptorIndex index(std::move(all));
  const std::vector<FpfhDescriptor>& d = index.descriptors();
  const size_t total = d.size();
  const int k = std::min<int>(kRetrievalNeighbours, static_cast<int>(total));
  // nearest[g]: for each other scan among g's neighbours, the first (nearest) of its descriptors,
  // as (scan, descriptor), in order of distance.
  std::vector<std::vector<std::pair<int, int>>> nearest(total);
  std::vector<int> nn;
  std::vector<float> d2;
  for (size_t begin = 0; begin < total; begin += kRetrievalBatch) {
    const size_t end = std::min(total, begin + kRetrievalBatch);
    const std::vector<FpfhDescriptor> queries(d.begin() + begin, d.begin() + end);
    index.knn(queries, k, threads, &nn, &d2);
    for (size_t q = 0; q < queries.size(); ++q) {
      const size_t g = begin + q;
      auto& list = nearest[g];
      for (int c = 0; c < k; ++c) {
        const int e = nn[q * k + c];
        if (e < 0) break;
        const int j = owner[e];
        if (j == owner[g]) continue;
        if (std::none_of(list.begin(), list.end(), [&](const auto& x) { return x.first == j; }))
          list.emplace_back(j, e);
      }
    }
  }
  // A match (g, e) is mutual when e's nearest in g's scan is g; each is counted once, from the
  // lower scan.
  std::vector<std::pair<int, int>> mutual;
  for (size_t g = 0; g < total; ++g) {
    const int i = owner[g];
    for (const auto& [j, e] : nearest[g]) {
      if (j < i) continue;
      const auto& back = nearest[e];
      if (std::any_of(back.begin(), back.end(),
                      [&](const auto& x) { return x.first == i && x.second == static_cast<int>(g); }))
        mutual.emplace_back(i, j);
    }
  }
  std::sort(mutual.begin(), mutual.end());
  for (size_t a = 0; a < mutual.size();) {
    size_t b = a;
    while (b < mutual.size() && mutual[b] == mutual[a]) ++b;
    const auto [i, j] = mutual[a];
    const double score =
        static_cast<double>(b - a) / static_cast<double>(std::min(sample_size[i], sample_size[j]));
    out[i].emplace_back(j, score);
    out[j].emplace_back(i, score);
    a = b;
  }
  for (auto& row : out) std::sort(row.begin(), row.end());
  return out;
}

int index_of(const std::vector<std::string>& names, const std::string& name) {
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) throw StageError(kName, "pair names an unknown scan '" + name + "'");
  return static_cast<int>(it - names.begin());
}

std::pair<int, int> ordered(int a, int b) { return a > b ? std::make_pair(a, b) : std::make_pair(b, a); }

// The options' `pairs` added to `chosen` and `exclude_pairs` removed, ordered by target, then
// source (pairs of the first scans first).
std::vector<std::pair<int, int>> with_listed_pairs(std::set<std::pair<int, int>> chosen,
                                                   const std::vector<std::string>& names, const AlignOptions& options) {
  for (const auto& [a, b] : options.pairs) {
    const int ia = index_of(names, a), ib = index_of(names, b);
    if (ia == ib) throw StageError(kName, "pair [" + a + ", " + b + "] names one scan twice");
    chosen.insert(ordered(ia, ib));
  }
  for (const auto& [a, b] : options.exclude_pairs) chosen.erase(ordered(index_of(names, a), index_of(names, b)));
  std::vector<std::pair<int, int>> out(chosen.begin(), chosen.end());
  std::sort(out.begin(), out.end(), [](const auto& x, const auto& y) {
    return x.second != y.second ? x.second < y.second : x.first < y.first;
  });
  return out;
}

bool uses_priors(const AlignOptions& options, const std::vector<std::optional<Eigen::Isometry3d>>& poses);
void need_clouds(ScanStore& store, const std::vector<char>& need, int threads, const CancelToken* cancel);

// Each pair gets its own seed, so adding or removing a pair leaves the others unchanged.
uint64_t pair_seed(uint64_t seed, int s, int t) {
  return seed * 1000003ULL + static_cast<uint64_t>(s) * 1009ULL + static_cast<uint64_t>(t);
}

// Each scan's pose in the frame of its group's root, through the maximum-weight spanning tree of
// the accepted pairs (one tree per group of scans the accepted pairs join); group = the root.
struct TreePoses {
  std::vector<std::optional<Eigen::Isometry3d>> pose;
  std::vector<int> group;
};

TreePoses tree_poses(int n, const std::vector<std::pair<int, int>>& pairs, const std::vector<PairAlignment>& aligned) {
  std::vector<PoseEdge> edges;
  for (size_t k = 0; k < pairs.size(); ++k) {
    // The weight edges_from_pairs gives the same pairs once written: fitness x inliers.
    if (aligned[k].accepted)
      edges.push_back(PoseEdge{pairs[k].first, pairs[k].second, aligned[k].transform,
                               aligned[k].overlap * static_cast<double>(aligned[k].inliers)});
  }
  TreePoses out{std::vector<std::optional<Eigen::Isometry3d>>(n), std::vector<int>(n, -1)};
  for (int root = 0; root < n; ++root) {
    if (out.group[root] >= 0) continue;
    const SpanningTree tree = spanning_tree_poses(n, edges, root);
    for (int i = 0; i < n; ++i) {
      if (tree.poses[i] && out.group[i] < 0) {
        out.group[i] = root;
        out.pose[i] = tree.poses[i];
      }
    }
  }
  return out;
}

// A feature match of a pair with priors is rejected when it differs from them by more than this
// many times the priors' stated uncertainty (prior_rotation_deg, at least 1 degree; prior_distance).
constexpr double kPriorContradiction = 10.0;

// At most this many evenly spaced source keypoints predict a pair's overlap under a tree pose.
constexpr size_t kPredictionPoints = 2000;

// The pairs worth aligning again from their tree pose (see AlignOptions::complete_pairs): joined
// by the accepted pairs, not accepted already, not excluded, with a predicted overlap of at least
// complete_min_overlap. The prediction counts keypoints within max_correspondence_distance (not the
// tighter overlap_distance), so a tree pose that has drifted by a few resolutions still counts.
// Returns (source, target, tree transform) with source > target, in (target, source) order.
std::vector<std::tuple<int, int, Eigen::Isometry3d>> tree_retries(
    const std::vector<std::string>& names, const std::vector<ScanFeatures>& features,
    const std::vector<std::unique_ptr<KdTree>>& trees, const std::vector<std::pair<int, int>>& pairs,
    const std::vector<PairAlignment>& aligned, const AlignOptions& options, double resolution, int threads) {
  const int n = static_cast<int>(names.size());
  const TreePoses tp = tree_poses(n, pairs, aligned);
  std::set<std::pair<int, int>> skip;
  for (size_t k = 0; k < pairs.size(); ++k)
    if (aligned[k].accepted) skip.insert(pairs[k]);
  for (const auto& [a, b] : options.exclude_pairs) skip.insert(ordered(index_of(names, a), index_of(names, b)));
  std::vector<std::pair<int, int>> joined;
  for (int t = 0; t < n; ++t)
    for (int s = t + 1; s < n; ++s)
      if (tp.group[s] >= 0 && tp.group[s] == tp.group[t] && !skip.count({s, t})) joined.emplace_back(s, t);
  const double distance = resolve_lengths(options, resolution).max_correspondence_distance;
  std::vector<char> keep(joined.size(), 0);
  std::vector<Eigen::Isometry3d> transform(joined.size());
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (long long lk = 0; lk < static_cast<long long>(joined.size()); ++lk) {
    const auto [s, t] = joined[static_cast<size_t>(lk)];
    transform[lk] = tp.pose[t]->inverse() * *tp.pose[s];
    const std::vector<Eigen::Vector3f>& kp = features[s].keypoints;
    const size_t step = std::max<size_t>(1, (kp.size() + kPredictionPoints - 1) / kPredictionPoints);
    std::vector<Eigen::Vector3f> sample;
    for (size_t i = 0; i < kp.size(); i += step) sample.push_back(kp[i]);
    keep[lk] = share_within(sample, transform[lk], *trees[t], distance, 1) >= options.complete_min_overlap;
  }
  std::vector<std::tuple<int, int, Eigen::Isometry3d>> out;
  for (size_t k = 0; k < joined.size(); ++k)
    if (keep[k]) out.emplace_back(joined[k].first, joined[k].second, transform[k]);
  return out;
}

class InitialAlignmentStage : public Stage {
 public:
  const std::string& name() const override { return name_; }
  const SectionSchema& schema() const override { return align_schema(); }
  bool uses_prior_poses() const override { return true; }

  void check(const Project& project, IssueList* issues) const override {
    const YAML::Node section = project.stage_section(name_);
    const AlignOptions options = align_schema().decode_or_throw(section, project.file);
    add_check_issue(section, "stages." + name_, [&] { check_options(options); }, issues);
    // Listed pairs must name scans of the project, two different ones.
    std::vector<std::string> names;
    for (const auto& s : project.scans) names.push_back(s.name);
    for (const char* key : {"pairs", "exclude_pairs"}) {
      const YAML::Node list = section.IsMap() ? section[key] : YAML::Node();
      if (!list.IsDefined() || !list.IsSequence()) continue;
      for (size_t i = 0; i < list.size(); ++i) {
        const YAML::Node pair = list[i];
        if (!pair.IsSequence() || pair.size() != 2) continue;  // the schema reported it
        for (size_t k = 0; k < 2; ++k) {
          const std::string scan = pair[k].Scalar();
          if (project.scan_index(scan) < 0) {
            issues->add(pair[k], "stages." + name_ + "." + key + ": no scan is named '" + scan + "'" +
                                     did_you_mean(scan, names));
          }
        }
        if (pair[0].Scalar() == pair[1].Scalar()) {
          issues->add(pair, "stages." + name_ + "." + key + ": [" + pair[0].Scalar() + ", " + pair[1].Scalar() +
                                "] names one scan twice");
        }
      }
    }
  }

  std::vector<std::string> inputs(const Project& project, const Workspace& ws) const override {
    return preprocess::preprocess_outputs(project, ws);
  }

  std::vector<std::string> outputs(const Project& project, const Workspace& ws) const override {
    std::vector<std::string> out;
    for (const auto& s : project.scans) out.push_back(scan_features_path(ws, s.name));
    out.push_back(candidates_path(ws));
    out.push_back(initial_pairs_path(ws));
    out.push_back(aligned_path(ws));
    return out;
  }

  void run(StageContext& ctx) const override {
    Setting set = setting(ctx);
    ScanStore store = make_store(set, ctx, false);
    const std::vector<PointCloud> clouds = preprocess::read_preprocessed_clouds(set.project, *ctx.workspace);
    for (size_t i = 0; i < clouds.size(); ++i) store.clouds[i] = &clouds[i];
    const std::vector<std::string> keys = feature_keys(ctx, set);
    const std::vector<char> kept = reuse_features(store, keys, ctx);
    compute_features(ctx, set, store);
    std::vector<std::pair<int, int>> candidates;
    const double candidate_seconds = setup_alignment(store, set.initial, set.options, set.resolution,
                                                     ctx.threads, ctx.cancel, ctx.progress, &candidates);
    write_prepared(ctx, set, store, candidates, keys, kept);
    const std::vector<std::string> pair_keys = candidate_keys(set, keys, candidates);
    std::vector<CandidateAlignment> aligned = align_or_reuse(ctx, set, store, candidates, pair_keys);
    write_aligned(*ctx.workspace, store.names, candidates, aligned, pair_keys);
    PairSetAlignment result =
        finish_alignment(store, candidates, std::move(aligned), set.options, set.resolution, set.project.seed,
                         ctx.threads, ctx.cancel, ctx.progress);
    result.candidate_seconds = candidate_seconds;
    finish(ctx, set, std::move(result));
  }

  // Scale-out: a job per scan computes its features (features/<scan>.bin); a prepare job chooses
  // the candidate pairs from them (candidates.yaml); shard K of N aligns the K-th contiguous run of
  // the candidates from those files; the join adds the pairs the accepted ones imply and writes
  // pairs.yaml. The same bytes as run() for any split.
  bool shardable() const override { return true; }

  std::vector<ScanStep> scan_steps(const Project&) const override {
    return {{"features", {"features/{scan}.bin"}, false, "", false}};
  }

  // A scan's features job reads its preprocessed cloud and record (the resolution, whether it
  // was skipped), not the preprocess summary, which changes whenever any scan does.
  std::vector<std::string> scan_step_inputs(const Project&, const Workspace& ws,
                                            const ScanEntry& scan) const override {
    return {preprocess::preprocessed_cloud_path(ws, scan.name), preprocess::scan_record_path(ws, scan.name)};
  }

  std::string scan_step_config(const Project& project) const override {
    return std::string("descriptors=") + (descriptors_up_front(project, options_of(project)) ? "1" : "0");
  }

  void run_scan_step(StageContext& ctx, size_t, const ScanEntry& scan) const override {
    const Workspace& ws = *ctx.workspace;
    const preprocess::ScanOutcome outcome = preprocess::read_scan_outcome(ws, scan.name);
    const std::string path = scan_features_path(ws, scan.name);
    if (outcome.skipped) {
      write_scan_features(path, ScanFeatures(), "skipped");
      return;
    }
    const AlignOptions options = options_of(*ctx.project);
    const bool descriptors = descriptors_up_front(*ctx.project, options);
    const std::string cloud_path = preprocess::preprocessed_cloud_path(ws, scan.name);
    const std::string key = feature_key(options, descriptors, outcome.resolution, sha256_file(cloud_path));
    if (read_scan_features_key(path) == key) return;  // kept from the run before
    write_scan_features(
        path,
        scan_features(read_point_cloud(cloud_path), options, descriptors, outcome.resolution, ctx.threads),
        key);
  }

  std::vector<std::string> prepare_outputs(const Project&, const Workspace& ws) const override {
    return {candidates_path(ws)};
  }

  void prepare_shards(StageContext& ctx) const override {
    Setting set = setting(ctx);
    ScanStore store = make_store(set, ctx, false);
    const std::vector<std::string> keys = feature_keys(ctx, set);
    const std::vector<char> kept = reuse_features(store, keys, ctx);
    compute_features(ctx, set, store);
    std::vector<std::pair<int, int>> candidates;
    setup_alignment(store, set.initial, set.options, set.resolution, ctx.threads, ctx.cancel, ctx.progress,
                    &candidates);
    write_prepared(ctx, set, store, candidates, keys, kept);
  }

  std::string run_shard(StageContext& ctx, int index, int count) const override {
    Setting set = setting(ctx);
    ScanStore store = make_store(set, ctx, true);
    const std::vector<std::pair<int, int>> all = read_candidates(*ctx.workspace, store.names);
    const size_t begin = all.size() * static_cast<size_t>(index) / static_cast<size_t>(count);
    const size_t end = all.size() * static_cast<size_t>(index + 1) / static_cast<size_t>(count);
    const std::vector<std::pair<int, int>> part(all.begin() + begin, all.begin() + end);
    // The feature files name what each scan's features were made from.
    const std::vector<CandidateAlignment> aligned = align_or_reuse(
        ctx, set, store, part, candidate_keys(set, filed_feature_keys(set, *ctx.workspace), part));
    YAML::Emitter out;
    out << YAML::BeginMap << YAML::Key << "aligned" << YAML::Value << YAML::BeginSeq;
    for (size_t k = 0; k < part.size(); ++k) emit_aligned(out, store.names, part[k], aligned[k], "", true);
    out << YAML::EndSeq << YAML::EndMap;
    return std::string(out.c_str()) + "\n";
  }

  void join_shards(StageContext& ctx, const std::vector<YAML::Node>& shards) const override {
    Setting set = setting(ctx);
    ScanStore store = make_store(set, ctx, true);
    const std::vector<std::pair<int, int>> candidates = read_candidates(*ctx.workspace, store.names);
    std::vector<CandidateAlignment> aligned;
    const std::string where = candidates_path(*ctx.workspace) + " (shards)";
    for (const YAML::Node& shard : shards) {
      for (const YAML::Node& n : shard["aligned"]) {
        const size_t k = aligned.size();
        if (k >= candidates.size() || n["source"].as<std::string>("") != store.names[candidates[k].first] ||
            n["target"].as<std::string>("") != store.names[candidates[k].second])
          throw IoError(where,
                        "shard entry " + std::to_string(k + 1) + " is not the candidate pair it should be");
        aligned.push_back(parse_aligned(n, where, "shard entry " + std::to_string(k + 1)));
      }
    }
    if (aligned.size() != candidates.size())
      throw IoError(where, "the shards hold " + std::to_string(aligned.size()) + " of the " +
                               std::to_string(candidates.size()) + " candidate pairs");
    write_aligned(*ctx.workspace, store.names, candidates, aligned,
                  candidate_keys(set, filed_feature_keys(set, *ctx.workspace), candidates));
    PairSetAlignment result =
        finish_alignment(store, candidates, std::move(aligned), set.options, set.resolution, set.project.seed,
                         ctx.threads, ctx.cancel, ctx.progress);
    finish(ctx, set, std::move(result));
  }

 private:
  // What every phase reads of the project and the workspace.
  struct Setting {
    Project project;  // without the scans preprocess skipped
    AlignOptions options;
    double resolution = 0;
    std::vector<std::optional<Eigen::Isometry3d>> initial;
  };

  Setting setting(const StageContext& ctx) const {
    const Workspace& ws = *ctx.workspace;
    Setting set{preprocess::without_skipped_scans(*ctx.project, ws), AlignOptions(), 0.0, {}};
    AlignOptions& options = set.options;
    options = align_schema().decode_or_throw(set.project.stage_section(name_), set.project.file);
    // Listed pairs of a skipped scan have nothing to align.
    const auto unused = [&](const std::pair<std::string, std::string>& p) {
      return set.project.scan_index(p.first) < 0 || set.project.scan_index(p.second) < 0;
    };
    options.pairs.erase(std::remove_if(options.pairs.begin(), options.pairs.end(), unused), options.pairs.end());
    options.exclude_pairs.erase(std::remove_if(options.exclude_pairs.begin(), options.exclude_pairs.end(), unused),
                                options.exclude_pairs.end());
    set.resolution = preprocess::read_preprocess_resolution(ws);
    // The project's poses are between file frames; the scans were read in the local one.
    const Eigen::Vector3d offset = preprocess::read_preprocess_offset(ws);
    for (const auto& s : set.project.scans)
      set.initial.push_back(s.initial_pose ? std::optional(pose_to_local(*s.initial_pose, offset))
                                           : std::nullopt);
    return set;
  }

  // A store that reads the preprocessed clouds, and with `from_files` the features the prepare
  // job wrote, when a phase needs them.
  ScanStore make_store(const Setting& set, const StageContext& ctx, bool from_files) const {
    std::vector<std::string> names;
    for (const auto& s : set.project.scans) names.push_back(s.name);
    ScanStore store(names);
    const Workspace ws = *ctx.workspace;
    store.load_cloud = [ws, names](int i) {
      return read_point_cloud(preprocess::preprocessed_cloud_path(ws, names[i]));
    };
    if (from_files)
      store.load_features = [ws, names](int i) {
        return read_scan_features(scan_features_path(ws, names[i]));
      };
    return store;
  }

  static AlignOptions options_of(const Project& project) {
    return align_schema().decode_or_throw(project.stage_section(kName), project.file);
  }

  // Whether a scan's features carry their descriptors from the start: feature matching
  // throughout, or priors for some scans only (method auto). Decided over the project's scans as
  // listed, so that one scan's job can tell: a scan preprocess skipped can only make it compute
  // descriptors up front that would otherwise be added later, the same ones.
  static bool descriptors_up_front(const Project& project, const AlignOptions& o) {
    const auto given = [](const ScanEntry& s) { return s.initial_pose.has_value(); };
    const bool use_priors =
        o.method == AlignMethod::kAuto && std::any_of(project.scans.begin(), project.scans.end(), given);
    const bool all_prior = std::all_of(project.scans.begin(), project.scans.end(), given);
    return use_priors ? !all_prior : (o.method == AlignMethod::kFpfh || o.method == AlignMethod::kAuto);
  }

  // What a scan's features are computed from: its preprocessed cloud's bytes, the resolution,
  // the options compute_scan_features and add_descriptors read, whether the scan gets its
  // descriptors up front, and the program version. Other options leave the features as they are.
  static std::string feature_key(const AlignOptions& o, bool descriptors, double resolution,
                                 const std::string& cloud_sha) {
    const ResolvedAlignLengths len = resolve_lengths(o, resolution);
    return sha256_text(std::string("version=") + kVersion + " resolution=" + exact_number(resolution) +
                       " keypoint_voxel=" + exact_number(len.keypoint_voxel) +
                       " feature_radius=" + exact_number(len.feature_radius) +
                       " min_feature_neighbors=" + std::to_string(o.min_feature_neighbors) +
                       " descriptors=" + (descriptors ? "1" : "0") + " cloud=" + cloud_sha);
  }

  static ScanFeatures scan_features(const PointCloud& cloud, const AlignOptions& o, bool descriptors,
                                    double resolution, int threads) {
    AlignOptions f = o;
    f.method = descriptors ? AlignMethod::kFpfh : AlignMethod::kGiven;  // only whether to add descriptors
    return compute_scan_features(cloud, f, resolution, threads);
  }

  std::vector<std::string> feature_keys(const StageContext& ctx, const Setting& set) const {
    const bool descriptors = descriptors_up_front(*ctx.project, set.options);
    std::vector<std::string> keys;
    for (const auto& s : set.project.scans)
      keys.push_back(feature_key(set.options, descriptors, set.resolution,
                                 sha256_file(preprocess::preprocessed_cloud_path(*ctx.workspace, s.name))));
    return keys;
  }

  // The features no earlier run or job left, computed here (in parallel over the scans).
  void compute_features(const StageContext& ctx, const Setting& set, ScanStore& store) const {
    const size_t n = store.names.size();
    std::vector<char> missing(n, 0);
    for (size_t i = 0; i < n; ++i) missing[i] = !store.has_features[i];
    need_clouds(store, missing, omp_threads(ctx.threads), ctx.cancel);
    const bool descriptors = descriptors_up_front(*ctx.project, set.options);
    ProgressCounter progress(ctx.progress, kName, "features",
                             static_cast<size_t>(std::count(missing.begin(), missing.end(), 1)));
    parallel_each(n, omp_threads(ctx.threads), ctx.cancel, [&](size_t i) {
      if (!missing[i]) return;
      store.features[i] = scan_features(*store.clouds[i], set.options, descriptors, set.resolution, 1);
      store.has_features[i] = 1;
      progress.add();
    });
  }

  // The features an earlier run wrote from the same inputs (feature_keys), read instead of
  // computed again; flags the scans whose features were kept.
  std::vector<char> reuse_features(ScanStore& store, const std::vector<std::string>& keys,
                                   const StageContext& ctx) const {
    const size_t n = store.names.size();
    std::vector<char> kept(n, 0);
    for (size_t i = 0; i < n; ++i)
      kept[i] = read_scan_features_key(scan_features_path(*ctx.workspace, store.names[i])) == keys[i];
    const size_t count = static_cast<size_t>(std::count(kept.begin(), kept.end(), 1));
    ProgressCounter progress(ctx.progress, kName, "features reused from the last run", count);
    parallel_each(n, omp_threads(ctx.threads), ctx.cancel, [&](size_t i) {
      if (!kept[i]) return;
      store.features[i] = read_scan_features(scan_features_path(*ctx.workspace, store.names[i]));
      store.has_features[i] = 1;
      progress.add();
    });
    return kept;
  }

  // Every project scan's features not kept from a run before or written by its job (empty for a
  // skipped scan, so the stage's outputs follow from the project alone), and the candidate pairs.
  void write_prepared(const StageContext& ctx, const Setting& set, const ScanStore& store,
                      const std::vector<std::pair<int, int>>& candidates,
                      const std::vector<std::string>& keys, const std::vector<char>& kept) const {
    const Workspace& ws = *ctx.workspace;
    for (const auto& s : ctx.project->scans) {
      const int i = set.project.scan_index(s.name);
      if (i >= 0 && kept[i]) continue;
      if (i < 0 && read_scan_features_key(scan_features_path(ws, s.name)) == "skipped") continue;
      write_scan_features(scan_features_path(ws, s.name), i >= 0 ? store.features[i] : ScanFeatures(),
                          i >= 0 ? keys[i] : "skipped");
    }
    YAML::Emitter out;
    out << YAML::BeginMap << YAML::Key << "candidates" << YAML::Value << YAML::BeginSeq;
    for (const auto& [s, t] : candidates)
      out << YAML::Flow << YAML::BeginSeq << store.names[s] << store.names[t] << YAML::EndSeq;
    out << YAML::EndSeq << YAML::EndMap;
    atomic_write_text(candidates_path(ws), std::string(out.c_str()) + "\n");
  }

  static std::vector<std::pair<int, int>> read_candidates(const Workspace& ws,
                                                          const std::vector<std::string>& names) {
    const std::string path = candidates_path(ws);
    std::vector<std::pair<int, int>> out;
    try {
      const YAML::Node root = YAML::LoadFile(path);
      for (const YAML::Node& p : root["candidates"]) {
        const auto a = std::find(names.begin(), names.end(), p[0].as<std::string>());
        const auto b = std::find(names.begin(), names.end(), p[1].as<std::string>());
        if (a == names.end() || b == names.end())
          throw IoError(path, "candidate [" + p[0].as<std::string>() + ", " + p[1].as<std::string>() +
                                  "] names a scan the project does not use");
        out.emplace_back(static_cast<int>(a - names.begin()), static_cast<int>(b - names.begin()));
      }
    } catch (const YAML::Exception& e) {
      throw IoError(path, "unreadable candidate pairs: " + e.msg, e.mark.is_null() ? 0 : e.mark.line + 1);
    }
    return out;
  }

  // The feature keys the prepare job wrote into each scan's feature file.
  static std::vector<std::string> filed_feature_keys(const Setting& set, const Workspace& ws) {
    std::vector<std::string> keys;
    for (const auto& s : set.project.scans)
      keys.push_back(read_scan_features_key(scan_features_path(ws, s.name)));
    return keys;
  }

  // What a candidate pair's alignment is made from: every option, the resolution, the pair's
  // seed, whether priors are used and each scan's prior, both scans' features (whose keys cover
  // their clouds) and the program version.
  std::vector<std::string> candidate_keys(const Setting& set, const std::vector<std::string>& feature_keys,
                                          const std::vector<std::pair<int, int>>& candidates) const {
    const auto prior = [&](int i) {
      if (!set.initial[i]) return std::string("none");
      std::string text;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) text += exact_number(set.initial[i]->matrix()(r, c)) + " ";
      return text;
    };
    const std::string common = std::string("initial_alignment pair ") + kVersion + "\n" +
                               align_schema().canonical_text(set.options) +
                               "resolution=" + exact_number(set.resolution) +
                               "\npriors=" + (uses_priors(set.options, set.initial) ? "1" : "0") + "\n";
    std::vector<std::string> keys;
    for (const auto& [s, t] : candidates)
      keys.push_back(sha256_text(common + "seed=" + std::to_string(pair_seed(set.project.seed, s, t)) +
                                 "\nsource=" + feature_keys[s] + " " + prior(s) +
                                 "\ntarget=" + feature_keys[t] + " " + prior(t) + "\n"));
    return keys;
  }

  // The candidates' alignments: those of the run before whose key matches (aligned.yaml, when
  // the workspace has it), the others aligned now.
  std::vector<CandidateAlignment> align_or_reuse(const StageContext& ctx, const Setting& set,
                                                 ScanStore& store,
                                                 const std::vector<std::pair<int, int>>& candidates,
                                                 const std::vector<std::string>& keys) const {
    const std::map<std::string, CandidateAlignment> before = earlier_aligned(*ctx.workspace);
    std::vector<std::pair<int, int>> todo;
    std::vector<size_t> slot;
    std::vector<CandidateAlignment> aligned(candidates.size());
    for (size_t k = 0; k < candidates.size(); ++k) {
      const auto it = before.find(keys[k]);
      if (it != before.end()) {
        aligned[k] = it->second;
      } else {
        todo.push_back(candidates[k]);
        slot.push_back(k);
      }
    }
    const size_t reused = candidates.size() - todo.size();
    if (reused > 0)
      ProgressCounter(ctx.progress, kName, "pairs reused from the last run", reused).add(reused);
    std::vector<CandidateAlignment> fresh =
        align_candidates(store, set.initial, todo, set.options, set.resolution, set.project.seed, ctx.threads,
                         ctx.cancel, ctx.progress);
    for (size_t m = 0; m < todo.size(); ++m) aligned[slot[m]] = std::move(fresh[m]);
    return aligned;
  }

  static void emit_aligned(YAML::Emitter& out, const std::vector<std::string>& names,
                           const std::pair<int, int>& pair, const CandidateAlignment& c,
                           const std::string& key, bool seconds) {
    const PairAlignment& a = c.alignment;
    out << YAML::BeginMap;
    out << YAML::Key << "source" << YAML::Value << names[pair.first];
    out << YAML::Key << "target" << YAML::Value << names[pair.second];
    if (!key.empty()) out << YAML::Key << "key" << YAML::Value << key;
    out << YAML::Key << "from_prior" << YAML::Value << c.from_prior;
    out << YAML::Key << "accepted" << YAML::Value << a.accepted;
    out << YAML::Key << "reason" << YAML::Value << a.reason;
    out << YAML::Key << "method" << YAML::Value << align_method_name(a.method);
    out << YAML::Key << "transform" << YAML::Value;
    emit_matrix4(out, a.transform.matrix());
    out << YAML::Key << "inliers" << YAML::Value << a.inliers;
    out << YAML::Key << "overlap" << YAML::Value << exact_number(a.overlap);
    out << YAML::Key << "inlier_rmse" << YAML::Value << exact_number(a.inlier_rmse);
    out << YAML::Key << "ambiguity" << YAML::Value << exact_number(a.ambiguity);
    if (seconds) out << YAML::Key << "seconds" << YAML::Value << exact_number(a.seconds);
    out << YAML::EndMap;
  }

  static CandidateAlignment parse_aligned(const YAML::Node& n, const std::string& where,
                                          const std::string& what) {
    CandidateAlignment c;
    c.from_prior = n["from_prior"].as<bool>();
    PairAlignment& a = c.alignment;
    a.accepted = n["accepted"].as<bool>();
    a.reason = n["reason"].as<std::string>("");
    a.method = method_named(n["method"].as<std::string>(""), where);
    a.transform.matrix() = read_matrix4(n["transform"], where, what);
    a.inliers = n["inliers"].as<int>();
    a.overlap = n["overlap"].as<double>();
    a.inlier_rmse = n["inlier_rmse"].as<double>();
    a.ambiguity = n["ambiguity"].as<double>();
    a.seconds = n["seconds"] ? n["seconds"].as<double>() : 0.0;
    return c;
  }

  // aligned.yaml: every candidate's alignment with its key, what the next run may reuse. No
  // times in it: the bytes are the same for every run and every split into shards.
  static void write_aligned(const Workspace& ws, const std::vector<std::string>& names,
                            const std::vector<std::pair<int, int>>& candidates,
                            const std::vector<CandidateAlignment>& aligned,
                            const std::vector<std::string>& keys) {
    YAML::Emitter out;
    out << YAML::BeginMap << YAML::Key << "aligned" << YAML::Value << YAML::BeginSeq;
    for (size_t k = 0; k < candidates.size(); ++k)
      emit_aligned(out, names, candidates[k], aligned[k], keys[k], false);
    out << YAML::EndSeq << YAML::EndMap;
    atomic_write_text(aligned_path(ws), std::string(out.c_str()) + "\n");
  }

  // The alignments of the run before by key; none when its file is missing or unreadable.
  static std::map<std::string, CandidateAlignment> earlier_aligned(const Workspace& ws) {
    std::map<std::string, CandidateAlignment> out;
    const std::string path = aligned_path(ws);
    if (!file_exists(path)) return out;
    try {
      for (const YAML::Node& n : YAML::LoadFile(path)["aligned"])
        out.emplace(n["key"].as<std::string>(), parse_aligned(n, path, "entry"));
    } catch (const std::exception&) {
      return {};
    }
    return out;
  }

  static AlignMethod method_named(const std::string& name, const std::string& where) {
    for (AlignMethod m :
         {AlignMethod::kAuto, AlignMethod::kFpfh, AlignMethod::kMultistart, AlignMethod::kGiven})
      if (name == align_method_name(m)) return m;
    throw IoError(where, "unknown alignment method '" + name + "'");
  }

  // pairs.yaml and the stage's figures, the same from run() as from a join.
  void finish(StageContext& ctx, const Setting& set, PairSetAlignment result) const {
    const Workspace& ws = *ctx.workspace;
    PairsFile out;
    out.stage = name_;
    out.resolution = set.resolution;
    out.pairs = std::move(result.pairs);
    write_pairs(initial_pairs_path(ws), out);

    const size_t n = set.project.scans.size();
    const size_t accepted = std::count_if(out.pairs.begin(), out.pairs.end(), [](const PairResult& p) { return p.accepted; });
    ctx.metrics["scans"] = n;
    ctx.metrics["candidate_pairs"] = out.pairs.size();
    ctx.metrics["accepted"] = accepted;
    ctx.metrics["feature_seconds"] = result.feature_seconds;
    ctx.metrics["pair_seconds"] = result.pair_seconds;
    ctx.metrics["candidate_seconds"] = result.candidate_seconds;
    char line[200];
    std::snprintf(line, sizeof line, "%zu of %zu candidate pairs accepted (%s; %zu possible pairs)", accepted,
                  out.pairs.size(), align_method_name(set.options.method), n * (n - 1) / 2);
    ctx.summary.push_back(line);
    const size_t ambiguous = std::count_if(out.pairs.begin(), out.pairs.end(), [](const PairResult& p) {
      return !p.accepted && p.reason.find("ambiguous") != std::string::npos;
    });
    ctx.metrics["ambiguous"] = ambiguous;
    if (ambiguous > 0)
      ctx.summary.push_back(std::to_string(ambiguous) +
                            " pair(s) rejected as ambiguous: a pose turned by more than 45 deg fits as tightly "
                            "(a symmetric scene); initial_poses or a scan's pose can decide them");
  }

 private:
  std::string name_ = kName;
};

}  // namespace

std::vector<std::pair<int, int>> candidate_pairs(const std::vector<std::string>& names,
                                                 const std::vector<ScanFeatures>& features,
                                                 const AlignOptions& options, int threads) {
  const int n = static_cast<int>(names.size());
  std::set<std::pair<int, int>> chosen;
  if (n <= options.all_pairs_up_to) {
    for (int s = 1; s < n; ++s)
      for (int t = 0; t < s; ++t) chosen.insert({s, t});
  } else {
    const auto scores = retrieval_scores(features, threads);
    for (int i = 0; i < n; ++i) {
      std::vector<std::pair<double, int>> best;  // (-score, scan): best first, lower index on ties
      for (const auto& [j, score] : scores[i]) best.emplace_back(-score, j);
      std::sort(best.begin(), best.end());
      const int k = std::min<int>(options.neighbors_per_scan, static_cast<int>(best.size()));
      for (int m = 0; m < k; ++m) chosen.insert(ordered(i, best[m].second));
      for (int d = 1; d <= options.sequence_neighbors && i + d < n; ++d) chosen.insert(ordered(i, i + d));
    }
  }
  return with_listed_pairs(std::move(chosen), names, options);
}

std::vector<std::pair<int, int>> prior_candidate_pairs(const std::vector<std::string>& names,
                                                       const std::vector<ScanFeatures>& features,
                                                       const std::vector<std::unique_ptr<KdTree>>& trees,
                                                       const std::vector<std::optional<Eigen::Isometry3d>>& poses,
                                                       const AlignOptions& options, double resolution, int threads) {
  const int n = static_cast<int>(names.size());
  auto has_prior = [&](int i) { return i < static_cast<int>(poses.size()) && poses[i].has_value(); };
  std::set<std::pair<int, int>> chosen;
  // Pairs without a prior on both sides: the feature rule (all pairs, or retrieval).
  bool all_prior = true;
  for (int i = 0; i < n; ++i) all_prior = all_prior && has_prior(i);
  if (!all_prior)
    for (const auto& st : candidate_pairs(names, features, options, threads))
      if (!(has_prior(st.first) && has_prior(st.second))) chosen.insert(st);
  // Pairs with priors: neighbours in the scan order (a sequence's temporal neighbours), and every
  // pair the priors make overlap (loop closures). Each scan's keypoints are bounded by a sphere in
  // the world frame first, so that far-apart scans cost nothing.
  std::vector<Eigen::Vector3d> centre(n, Eigen::Vector3d::Zero());
  std::vector<double> radius(n, 0.0), slack(n, 0.0);
  for (int i = 0; i < n; ++i) {
    if (!has_prior(i) || features[i].keypoints.empty()) continue;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& p : features[i].keypoints) c += p.cast<double>();
    c /= static_cast<double>(features[i].keypoints.size());
    double r = 0;
    for (const auto& p : features[i].keypoints) r = std::max(r, (p.cast<double>() - c).norm());
    centre[i] = *poses[i] * c;
    radius[i] = r;
    slack[i] = prior_distance(features[i].keypoints, options, resolution);
  }
  std::vector<std::pair<int, int>> tested;
  for (int s = 1; s < n; ++s)
    for (int t = 0; t < s; ++t) {
      if (!has_prior(s) || !has_prior(t)) continue;
      if (s == t + 1) {
        chosen.insert({s, t});
      } else if ((centre[s] - centre[t]).norm() <= radius[s] + radius[t] + slack[s]) {
        tested.emplace_back(s, t);
      }
    }
  std::vector<char> overlaps(tested.size(), 0);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (long long lk = 0; lk < static_cast<long long>(tested.size()); ++lk) {
    const auto [s, t] = tested[static_cast<size_t>(lk)];
    const std::vector<Eigen::Vector3f>& kp = features[s].keypoints;
    const size_t step = std::max<size_t>(1, (kp.size() + kPredictionPoints - 1) / kPredictionPoints);
    std::vector<Eigen::Vector3f> sample;
    for (size_t i = 0; i < kp.size(); i += step) sample.push_back(kp[i]);
    const Eigen::Isometry3d relative = poses[t]->inverse() * *poses[s];
    overlaps[lk] = share_within(sample, relative, *trees[t], slack[s], 1) >= options.min_overlap;
  }
  for (size_t k = 0; k < tested.size(); ++k)
    if (overlaps[k]) chosen.insert(tested[k]);
  return with_listed_pairs(std::move(chosen), names, options);
}

namespace {

bool has_prior_pose(const std::vector<std::optional<Eigen::Isometry3d>>& poses, int i) {
  return i < static_cast<int>(poses.size()) && poses[i].has_value();
}

// Method auto with priors: pairs of two scans with a prior pose are aligned from it, and
// descriptors are computed only for the scans of pairs that need feature matching.
bool uses_priors(const AlignOptions& options, const std::vector<std::optional<Eigen::Isometry3d>>& poses) {
  return options.method == AlignMethod::kAuto &&
         std::any_of(poses.begin(), poses.end(), [](const auto& p) { return p.has_value(); });
}

// Load the clouds (and build their trees) of the scans flagged in `need` that are not there yet.
void need_clouds(ScanStore& store, const std::vector<char>& need, int threads, const CancelToken* cancel) {
  const size_t n = store.names.size();
  std::vector<size_t> missing;
  for (size_t i = 0; i < n; ++i)
    if (need[i] && !store.trees[i]) missing.push_back(i);
  parallel_each(missing.size(), threads, cancel, [&](size_t m) {
    const size_t i = missing[m];
    if (store.clouds[i] == nullptr) {
      store.owned[i] = std::make_unique<PointCloud>(store.load_cloud(static_cast<int>(i)));
      store.clouds[i] = store.owned[i].get();
    }
    store.trees[i] = std::make_unique<KdTree>(store.clouds[i]->points);
  });
}

void need_features(ScanStore& store, const std::vector<char>& need, int threads, const CancelToken* cancel) {
  const size_t n = store.names.size();
  std::vector<size_t> missing;
  for (size_t i = 0; i < n; ++i)
    if (need[i] && !store.has_features[i]) missing.push_back(i);
  parallel_each(missing.size(), threads, cancel, [&](size_t m) {
    const size_t i = missing[m];
    store.features[i] = store.load_features(static_cast<int>(i));
    store.has_features[i] = 1;
  });
}

}  // namespace

ScanStore::ScanStore(std::vector<std::string> scan_names)
    : names(std::move(scan_names)),
      clouds(names.size(), nullptr),
      owned(names.size()),
      trees(names.size()),
      features(names.size()),
      has_features(names.size(), 0) {}

double setup_alignment(ScanStore& store, const std::vector<std::optional<Eigen::Isometry3d>>& initial_poses,
                       const AlignOptions& options, double resolution, int threads, const CancelToken* cancel,
                       const ProgressSink* progress, std::vector<std::pair<int, int>>* candidates) {
  check_options(options);
  const size_t n = store.names.size();
  if (options.method == AlignMethod::kGiven) {
    for (size_t i = 0; i < n; ++i) {
      if (!has_prior_pose(initial_poses, static_cast<int>(i))) {
        throw StageError(
            kName, "method given needs an initial pose for every scan; " + store.names[i] + " has none");
      }
    }
  }
  // Scans, then pairs, are spread over the threads one at a time, each worked single-threaded:
  // on a bunny-sized project that scales far better than splitting each pair's many small
  // searches, and every pair's result is the same for any thread count (its own seed, no shared
  // state), so the whole is.
  const int nt = omp_threads(threads);
  bool all_prior = true;
  for (size_t i = 0; i < n; ++i) all_prior = all_prior && has_prior_pose(initial_poses, static_cast<int>(i));
  const bool use_priors = uses_priors(options, initial_poses);
  AlignOptions feature_options = options;
  if (use_priors) feature_options.method = AlignMethod::kGiven;
  need_clouds(store, std::vector<char>(n, 1), nt, cancel);
  {
    ProgressCounter feature_progress(progress, kName, "features", n);
    parallel_each(n, nt, cancel, [&](size_t i) {
      if (!store.has_features[i]) {
        store.features[i] = compute_scan_features(*store.clouds[i], feature_options, resolution, 1);
        if (use_priors && !all_prior) add_descriptors(store.features[i], options, resolution, 1);
        store.has_features[i] = 1;
      }
      feature_progress.add();
    });
  }
  const auto candidates_start = std::chrono::steady_clock::now();
  *candidates = use_priors ? prior_candidate_pairs(store.names, store.features, store.trees, initial_poses,
                                                   options, resolution, nt)
                           : candidate_pairs(store.names, store.features, options, nt);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - candidates_start).count();
}

std::vector<CandidateAlignment> align_candidates(
    ScanStore& store, const std::vector<std::optional<Eigen::Isometry3d>>& initial_poses,
    const std::vector<std::pair<int, int>>& candidates, const AlignOptions& options, double resolution,
    uint64_t seed, int threads, const CancelToken* cancel, const ProgressSink* progress) {
  const size_t n = store.names.size();
  const int nt = omp_threads(threads);
  const bool use_priors = uses_priors(options, initial_poses);
  auto has_prior = [&](int i) { return has_prior_pose(initial_poses, i); };
  std::vector<char> used(n, 0), targets(n, 0);
  for (const auto& [s, t] : candidates) used[s] = used[t] = targets[t] = 1;
  need_features(store, used, nt, cancel);
  need_clouds(store, targets, nt, cancel);
  std::vector<CandidateAlignment> aligned(candidates.size());
  {
    ProgressCounter pair_progress(progress, kName, use_priors ? "pairs from the priors" : "pairs",
                                  candidates.size());
    AlignOptions given = options;
    given.method = AlignMethod::kGiven;
    parallel_each(candidates.size(), nt, cancel, [&](size_t k) {
      const auto [s, t] = candidates[k];
      Eigen::Isometry3d initial = Eigen::Isometry3d::Identity();
      if (options.method == AlignMethod::kGiven || (use_priors && has_prior(s) && has_prior(t)))
        initial = initial_poses[t]->inverse() * *initial_poses[s];
      if (use_priors && !(has_prior(s) && has_prior(t))) return;  // feature matching below
      aligned[k].from_prior = use_priors;
      aligned[k].alignment =
          align_scans(store.features[s], store.features[t], *store.clouds[t], *store.trees[t],
                      use_priors ? given : options, resolution, pair_seed(seed, s, t), 1, initial);
      pair_progress.add();
    });
  }
  if (!use_priors) return aligned;
  // Feature matching where no prior covers the pair or verification from the prior failed.
  std::vector<size_t> matched;
  std::vector<char> needs(n, 0);
  for (size_t k = 0; k < candidates.size(); ++k) {
    if (aligned[k].from_prior && aligned[k].alignment.accepted) continue;
    matched.push_back(k);
    needs[candidates[k].first] = needs[candidates[k].second] = 1;
  }
  parallel_each(n, nt, cancel, [&](size_t i) {
    if (needs[i]) add_descriptors(store.features[i], options, resolution, 1);
  });
  AlignOptions fpfh = options;
  fpfh.method = AlignMethod::kFpfh;
  ProgressCounter match_progress(progress, kName, "pairs by features", matched.size());
  parallel_each(matched.size(), nt, cancel, [&](size_t m) {
    const size_t k = matched[m];
    const auto [s, t] = candidates[k];
    PairAlignment a = align_scans(store.features[s], store.features[t], *store.clouds[t], *store.trees[t],
                                  fpfh, resolution, pair_seed(seed, s, t), 1);
    const bool from_prior = aligned[k].from_prior;
    if (from_prior && a.accepted) {
      // A feature match far outside what the priors allow is a symmetric or repetitive scene
      // answering wrongly (a corridor turned by half a turn, slid by a door spacing), not a
      // prior that failed.
      const Eigen::Isometry3d prior = initial_poses[t]->inverse() * *initial_poses[s];
      const Eigen::Isometry3d delta = prior.inverse() * a.transform;
      const double angle = rotation_angle_deg(delta.linear());
      const double shift = (a.transform.translation() - prior.translation()).norm();
      const double allowed =
          kPriorContradiction * prior_distance(store.features[s].keypoints, options, resolution);
      if (angle > kPriorContradiction * std::max(options.prior_rotation_deg, 1.0) || shift > allowed) {
        char why[160];
        std::snprintf(why, sizeof why, "contradicts the prior by %.1f deg / %.3g (allowed %.1f deg / %.3g)",
                      angle, shift, kPriorContradiction * std::max(options.prior_rotation_deg, 1.0), allowed);
        a.accepted = false;
        a.reason = why;
      }
    }
    if (from_prior) {
      a.seconds += aligned[k].alignment.seconds;
      if (!a.accepted)
        a.reason = "from the prior: " + aligned[k].alignment.reason + "; by features: " + a.reason;
    }
    aligned[k].from_prior = false;
    aligned[k].alignment = a;
    match_progress.add();
  });
  return aligned;
}

PairSetAlignment finish_alignment(ScanStore& store, const std::vector<std::pair<int, int>>& candidates,
                                  std::vector<CandidateAlignment> aligned, const AlignOptions& options,
                                  double resolution, uint64_t seed, int threads, const CancelToken* cancel,
                                  const ProgressSink* progress) {
  const size_t n = store.names.size();
  const int nt = omp_threads(threads);
  PairSetAlignment result;
  // The pairs the accepted ones imply (AlignOptions::complete_pairs), aligned from their tree pose.
  std::vector<std::pair<int, int>> pairs = candidates;
  std::vector<char> from_tree(pairs.size(), 0);
  if (options.complete_pairs && options.method != AlignMethod::kGiven) {
    need_features(store, std::vector<char>(n, 1), nt, cancel);
    need_clouds(store, std::vector<char>(n, 1), nt, cancel);
    std::vector<PairAlignment> plain(aligned.size());
    for (size_t k = 0; k < aligned.size(); ++k) plain[k] = aligned[k].alignment;
    const auto retries =
        tree_retries(store.names, store.features, store.trees, pairs, plain, options, resolution, nt);
    AlignOptions given = options;
    given.method = AlignMethod::kGiven;
    std::vector<PairAlignment> retried(retries.size());
    ProgressCounter retry_progress(progress, kName, "pairs from the tree", retries.size());
    parallel_each(retries.size(), nt, cancel, [&](size_t k) {
      const auto& [s, t, start] = retries[k];
      retried[k] = align_scans(store.features[s], store.features[t], *store.clouds[t], *store.trees[t], given,
                               resolution, pair_seed(seed, s, t), 1, start);
      retry_progress.add();
    });
    std::map<std::pair<int, int>, size_t> slot;
    for (size_t k = 0; k < pairs.size(); ++k) slot[pairs[k]] = k;
    for (size_t k = 0; k < retries.size(); ++k) {
      const std::pair<int, int> st{std::get<0>(retries[k]), std::get<1>(retries[k])};
      const auto it = slot.find(st);
      PairAlignment a = retried[k];
      if (a.accepted && a.overlap < options.complete_min_overlap) {
        a.accepted = false;
        a.reason = "overlap " + std::to_string(static_cast<int>(std::lround(100 * a.overlap))) + " % < " +
                   std::to_string(static_cast<int>(std::lround(100 * options.complete_min_overlap))) +
                   " % (complete_min_overlap)";
      }
      if (it == slot.end()) {  // never a candidate: listed only when the tree pose holds
        if (!a.accepted) continue;
        pairs.push_back(st);
        aligned.push_back(CandidateAlignment{a, false});
        from_tree.push_back(1);
      } else if (a.accepted) {
        a.seconds += aligned[it->second].alignment.seconds;
        aligned[it->second] = CandidateAlignment{a, false};
        from_tree[it->second] = 1;
      } else {
        aligned[it->second].alignment.reason += "; from the tree pose: " + a.reason;
      }
    }
  }
  // Written in candidate_pairs' order (by target, then source), pairs from the tree included.
  std::vector<size_t> order(pairs.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t x, size_t y) {
    return std::make_pair(pairs[x].second, pairs[x].first) < std::make_pair(pairs[y].second, pairs[y].first);
  });
  for (const size_t k : order) {
    const PairAlignment& a = aligned[k].alignment;
    result.pair_seconds += a.seconds;
    PairResult p;
    p.source = store.names[pairs[k].first];
    p.target = store.names[pairs[k].second];
    p.accepted = a.accepted;
    p.reason = a.reason;
    p.method = from_tree[k] ? "tree" : aligned[k].from_prior ? "prior" : align_method_name(a.method);
    p.transform = a.transform;
    p.fitness = a.overlap;
    p.inlier_rmse = a.inlier_rmse;
    p.inliers = static_cast<size_t>(a.inliers);
    p.overlap = a.overlap;
    p.ambiguity = a.ambiguity;
    result.pairs.push_back(std::move(p));
  }
  for (size_t i = 0; i < n; ++i) result.feature_seconds += store.features[i].seconds;
  return result;
}

PairSetAlignment align_all_pairs(const std::vector<PointCloud>& clouds, const std::vector<std::string>& names,
                                 const std::vector<std::optional<Eigen::Isometry3d>>& initial_poses,
                                 const AlignOptions& options, double resolution, uint64_t seed, int threads,
                                 const CancelToken* cancel, const ProgressSink* progress) {
  if (names.size() != clouds.size()) throw StageError(kName, "scan names and clouds differ in number");
  ScanStore store(names);
  for (size_t i = 0; i < clouds.size(); ++i) store.clouds[i] = &clouds[i];
  std::vector<std::pair<int, int>> candidates;
  const double candidate_seconds =
      setup_alignment(store, initial_poses, options, resolution, threads, cancel, progress, &candidates);
  std::vector<CandidateAlignment> aligned = align_candidates(store, initial_poses, candidates, options,
                                                             resolution, seed, threads, cancel, progress);
  PairSetAlignment result = finish_alignment(store, candidates, std::move(aligned), options, resolution, seed,
                                             threads, cancel, progress);
  result.candidate_seconds = candidate_seconds;
  return result;
}

std::unique_ptr<Stage> make_initial_alignment_stage() { return std::make_unique<InitialAlignmentStage>(); }

std::string initial_pairs_path(const Workspace& ws) { return ws.file(kName, "pairs.yaml"); }
std::string candidates_path(const Workspace& ws) { return ws.file(kName, "candidates.yaml"); }
std::string aligned_path(const Workspace& ws) { return ws.file(kName, "aligned.yaml"); }
std::string scan_features_path(const Workspace& ws, const std::string& scan) {
  return ws.file(kName, "features/" + scan + ".bin");
}
PairsFile read_initial_pairs(const Workspace& ws) { return read_pairs(initial_pairs_path(ws)); }

}  // namespace s2m::align
