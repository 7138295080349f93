// The initial_alignment stage adapter: picks the candidate pairs, computes each scan's features
// once, aligns every candidate pair from the scans' own frames, and writes
// workspace/initial_alignment/pairs.yaml (accepted pairs with transforms, rejected with reasons).
#pragma once

#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/core/pairs.h"
#include "pipeline/stage/stage.h"
#include "stages/initial_alignment/initial_alignment.h"

namespace s2m::align {

std::unique_ptr<Stage> make_initial_alignment_stage();

// What the stage writes: every candidate pair with its coarse transform or the reason it was
// rejected. read_initial_pairs throws IoError for a missing or malformed file.
std::string initial_pairs_path(const Workspace& ws);
// The candidate pairs and each scan's features, which the scale-out's pair jobs read.
std::string candidates_path(const Workspace& ws);
// Every candidate pair's alignment with the key of what it was made from (docs/formats.md).
std::string aligned_path(const Workspace& ws);
std::string scan_features_path(const Workspace& ws, const std::string& scan);
PairsFile read_initial_pairs(const Workspace& ws);

struct PairSetAlignment {
  std::vector<PairResult> pairs;  // one per candidate pair, accepted or rejected with a reason
  // Summed over the scans and pairs (each timed on its own thread), so with several threads these
  // exceed the stage's wall time.
  double feature_seconds = 0;
  double pair_seconds = 0;
  double candidate_seconds = 0;  // wall time of choosing the candidate pairs
};

// Aligns every candidate pair of the preprocessed `clouds` (oriented normals required). For
// method given, `initial_poses` (scan -> world) must hold every scan's pose. For method auto, a
// pair whose two scans have a pose there is aligned from it (as method given, its pairing distance
// starting at prior_distance) and by features only when that fails; candidates come from
// prior_candidate_pairs. fpfh and multistart ignore the poses. Deterministic for `seed`, identical
// for any `threads`. Checks `cancel` between scans/pairs.
PairSetAlignment align_all_pairs(const std::vector<PointCloud>& clouds, const std::vector<std::string>& names,
                                 const std::vector<std::optional<Eigen::Isometry3d>>& initial_poses,
                                 const AlignOptions& options, double resolution, uint64_t seed, int threads,
                                 const CancelToken* cancel = nullptr, const ProgressSink* progress = nullptr);

// The phases of align_all_pairs, for the jobs of a scale-out (docs/scale-out.md), over a store of
// the scans' clouds, trees and features that loads what a phase needs on first use.
struct ScanStore {
  explicit ScanStore(std::vector<std::string> scan_names);
  std::vector<std::string> names;
  std::vector<const PointCloud*> clouds;           // null until needed (then load_cloud)
  std::vector<std::unique_ptr<PointCloud>> owned;  // the clouds load_cloud gave
  std::vector<std::unique_ptr<KdTree>> trees;      // over the clouds' points, built with them
  std::vector<ScanFeatures> features;
  std::vector<char> has_features;  // else load_features gives them
  std::function<PointCloud(int)> load_cloud;
  std::function<ScanFeatures(int)> load_features;
};

// One candidate pair's alignment, and whether it came from the priors.
struct CandidateAlignment {
  PairAlignment alignment;
  bool from_prior = false;
};

// Every scan's features (those not in the store yet) and the candidate pairs; returns the wall
// time of choosing the candidates.
double setup_alignment(ScanStore& store, const std::vector<std::optional<Eigen::Isometry3d>>& initial_poses,
                       const AlignOptions& options, double resolution, int threads, const CancelToken* cancel,
                       const ProgressSink* progress, std::vector<std::pair<int, int>>* candidates);
// Each of `candidates` aligned (any subset of setup_alignment's: every pair depends on its two scans
// only, so the result is the same however the candidates are split).
std::vector<CandidateAlignment> align_candidates(
    ScanStore& store, const std::vector<std::optional<Eigen::Isometry3d>>& initial_poses,
    const std::vector<std::pair<int, int>>& candidates, const AlignOptions& options, double resolution,
    uint64_t seed, int threads, const CancelToken* cancel = nullptr, const ProgressSink* progress = nullptr);
// The pairs the accepted ones imply (complete_pairs) and the results in their written order.
PairSetAlignment finish_alignment(ScanStore& store, const std::vector<std::pair<int, int>>& candidates,
                                  std::vector<CandidateAlignment> aligned, const AlignOptions& options,
                                  double resolution, uint64_t seed, int threads,
                                  const CancelToken* cancel = nullptr,
                                  const ProgressSink* progress = nullptr);

// Candidate pairs (source index, target index), source > target, in a fixed order: every pair
// when the scans are few, else each scan with the `neighbors_per_scan` scans sharing the most
// mutual nearest-neighbour FPFH matches with it (between samples of <= 600 descriptors, found by
// one search over all scans' samples; scans sharing none are not paired) and with the next
// `sequence_neighbors` scans in order; then the options' `pairs` are added and `exclude_pairs`
// removed. The same for any `threads`. Throws StageError
// for a pair naming an unknown scan.
std::vector<std::pair<int, int>> candidate_pairs(const std::vector<std::string>& names,
                                                 const std::vector<ScanFeatures>& features,
                                                 const AlignOptions& options, int threads);

// Candidate pairs when some scans have prior poses (method auto): the pairs of two scans with a
// prior that are neighbours in the scan order (a sequence's temporal neighbours) or whose
// predicted overlap under the priors -- share of up to 2,000 source keypoints within
// prior_distance of the target -- reaches min_overlap (loop closures); pairs involving a scan
// without a prior by candidate_pairs' rule; then `pairs` added and `exclude_pairs` removed. Order
// as candidate_pairs. `trees` index the clouds' points.
std::vector<std::pair<int, int>> prior_candidate_pairs(const std::vector<std::string>& names,
                                                       const std::vector<ScanFeatures>& features,
                                                       const std::vector<std::unique_ptr<KdTree>>& trees,
                                                       const std::vector<std::optional<Eigen::Isometry3d>>& poses,
                                                       const AlignOptions& options, double resolution, int threads);

}  // namespace s2m::align
