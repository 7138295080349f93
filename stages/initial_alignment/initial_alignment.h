// Initial (global) alignment of scan pairs: the options of section "initial_alignment", per-scan
// features computed once and reused across pairs, and the pair decision (transform + accepted or
// rejected with a reason). Plain functions over in-memory clouds: no files, no YAML documents.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "config/vocabulary.h"
#include "pipeline/core/icp_factor.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/point_cloud.h"
#include "stages/initial_alignment/fpfh.h"
#include "stages/initial_alignment/matching.h"

namespace s2m::align {

inline constexpr const char* kInitialAlignmentStageName = "initial_alignment";

enum class AlignMethod {
  kAuto,        // pairs whose scans both have a prior pose: from the prior, FPFH where that fails; others FPFH
  kFpfh,        // FPFH matches + RANSAC (docs/stages/initial_alignment.md)
  kMultistart,  // ICP from a uniform set of start rotations about the centroids
  kGiven,       // the caller's initial transform (e.g. from the scanner's own registration), checked only
};
const char* align_method_name(AlignMethod method);

struct AlignOptions {
  AlignMethod method = AlignMethod::kAuto;  // how a pair's transform is found
  // Keypoints: one point per voxel of this edge (the point nearest the centre); descriptors,
  // multistart ICP and the overlap estimate use them.
  Length keypoint_voxel = Length::Auto(2.0);
  Length feature_radius = Length::Auto(10.0);  // FPFH support radius (neighbours among the keypoints)
  int min_feature_neighbors = 8;  // keypoints with fewer neighbours within feature_radius get no descriptor
  bool mutual_filter = true;      // keep a descriptor match only if it is mutual
  double ratio_test = 1.0;        // Lowe's ratio: nearest / second-nearest < this; 1 = off
  // RANSAC: a correspondence is an inlier when its points are closer than this after the transform.
  Length max_correspondence_distance = Length::Auto(3.0);
  double edge_length_similarity = 0.9;  // sample prerejection: shorter / longer edge >= this
  double normal_angle_deg = 30;         // sample prerejection and overlap: normals agree within, degrees
  int max_iterations = 1000000;         // RANSAC samples at most (see docs/stages/initial_alignment.md)
  double confidence = 0.999;            // RANSAC stops once a better sample is this unlikely
  // Point-to-plane ICP iterations polishing each hypothesis before the decision (0 = none); the
  // pairwise_icp stage does the real refinement.
  int refine_iterations = 15;
  // The polish's (and multistart's) ICP factor: point_to_plane, symmetric or gicp (the pairwise
  // stage's metrics, through the same factors).
  icp::Metric polish_metric = icp::Metric::kPointToPlane;
  int multistart_rotations = 64;  // multistart: start rotations (24 = the cube group)
  // How far a prior pose (initial_poses, a scan's pose) may be off, per pair, odometry-grade by
  // default: the polish from the prior starts pairing points this far apart (translation plus
  // the rotation times the source's median point range), then narrows to overlap_distance.
  Length prior_translation = Length::Auto(4.0);
  double prior_rotation_deg = 2.0;
  // Overlap: share of source keypoints within this of the target (normals agreeing) after the transform.
  Length overlap_distance = Length::Auto(1.0);
  // fpfh: the distinct RANSAC hypotheses (best first) polished and verified on the dense points;
  // the one leaving the most residuals at the noise level wins.
  int verify_hypotheses = 16;
  // fpfh: how many distinct RANSAC hypotheses are kept and ranked by a cheap screening (short
  // polish on a keypoint sample, sparse verification) before the best verify_hypotheses go on.
  int screen_hypotheses = 64;
  // accept: matches within max_correspondence_distance under the final transform (multistart,
  // given: overlapping keypoints) >= this. Only a floor: right and wrong pairs' counts overlap, so
  // the dense verification separates them (docs/stages/initial_alignment.md).
  int min_inliers = 3;
  double min_overlap = 0.10;  // accept: overlap >= this share of the source keypoints
  // accept: RMSE of the overlapping verification points' distances to the target's tangent
  // planes <= this: a coarse cap (one resolution, which is at least three noise sigmas, so a right
  // fit of noisy scans passes it); max_noise_ratio is the test that tells slid fits apart.
  Length max_plane_rmse = Length::Auto(1.0);
  // accept (fpfh, given): the dense plane RMSE <= this x the residual the two scans' own noise
  // leaves (PairAlignment::expected_plane_rmse): noise differs between data sets, so no multiple of
  // the resolution tells right from slid fits everywhere (docs/stages/initial_alignment.md).
  double max_noise_ratio = 2.7;
  // Accept (fpfh) only when no polished hypothesis turned by more than 45 degrees from the winner
  // leaves this share of the winner's tight residuals or more: a symmetric scene fits the turned
  // pose as well, and no verification can pick between them.
  double max_ambiguity = 0.7;
  // After feature matching (fpfh, multistart), every pair of scans that the accepted pairs join,
  // rejected or not a candidate, whose predicted overlap under the pose composed through the
  // maximum-weight spanning tree of the accepted pairs is at least complete_min_overlap, is aligned
  // again from that pose (polish and verification as for method given) and kept when it passes
  // the usual checks with that overlap. Descriptors miss some true pairs and retrieval never
  // proposes others; the tree finds them at the cost of a polish.
  bool complete_pairs = false;
  // The bar is above min_overlap: the pairs features miss below it are weak links that cost
  // accuracy (docs/stages/initial_alignment.md).
  double complete_min_overlap = 0.2;
  // Candidate pairs (the stage, not align_scans, applies these):
  int all_pairs_up_to = 40;     // with at most this many scans every pair is tried
  // beyond it: each scan is tried with the scans sharing the most mutual FPFH matches with it
  int neighbors_per_scan = 8;
  // and with the next this many scans in the project's order: a sequence's frames follow each
  // other, and on repetitive scenes (a street of similar facades) descriptors rank far frames
  // above the next one.
  int sequence_neighbors = 2;
  std::vector<std::pair<std::string, std::string>> pairs;          // always tried (scan names)
  std::vector<std::pair<std::string, std::string>> exclude_pairs;  // never tried
};

// The declaration of section "initial_alignment": YAML decoding, validation, docs and digest.
const Schema<AlignOptions>& align_schema();

// Checks every field's range (for options built in code) and the cross-field rules. Throws
// StageError("initial_alignment", "FIELD: why").
void check_options(const AlignOptions& options);

// The lengths in scan units. Throws StageError when an `auto` length meets resolution <= 0.
struct ResolvedAlignLengths {
  double keypoint_voxel = 0;
  double feature_radius = 0;
  double max_correspondence_distance = 0;
  double overlap_distance = 0;
  double max_plane_rmse = 0;
};
ResolvedAlignLengths resolve_lengths(const AlignOptions& options, double resolution);

// How far apart the points of a pair may be under its prior relative pose: prior_translation +
// prior_rotation_deg (radians) x the median distance of the source keypoints from their frame's
// origin (a prior's rotation error turns the scan about its own origin).
double prior_distance(const std::vector<Eigen::Vector3f>& source_keypoints, const AlignOptions& options,
                      double resolution);

// What a scan contributes to every pair it is part of; computed once per scan.
struct ScanFeatures {
  std::vector<int> keypoint_indices;       // into the cloud, ascending
  std::vector<Eigen::Vector3f> keypoints;  // their positions
  std::vector<Eigen::Vector3f> keypoint_normals;
  // The keypoints with a valid descriptor (fpfh only; empty otherwise), parallel to the
  // descriptors, which their search index holds (built once, shared by every pair; null until
  // add_descriptors).
  std::vector<Eigen::Vector3f> feature_points;
  std::vector<Eigen::Vector3f> feature_normals;
  std::shared_ptr<const DescriptorIndex> descriptors;
  // The verification sample: points on an intrinsic grid of edge `resolution` (about every
  // preprocessed point), with normals. A pair's transform is checked on these, not on the
  // sparser keypoints, so the decision rests on many residuals.
  std::vector<Eigen::Vector3f> verify_points;
  std::vector<Eigen::Vector3f> verify_normals;
  // The scan's own plane residual over its verification points (self_plane_noise in
  // pipeline/core/overlap.h: the nearest neighbour across the scan line). It measures the scan's
  // noise the way a pair's plane RMSE does, so a right alignment of scans a and b leaves a plane
  // RMSE of about sqrt((self_a^2 + self_b^2) / 2).
  double plane_noise = 0;
  double seconds = 0;  // wall time (metrics only)
};

// Keypoints on a grid attached to the cloud (so the same points whatever frame the scan comes
// in), for method fpfh their FPFH over the keypoints, the verification points and the scan's
// own plane noise. Throws StageError when the cloud lacks normals.
ScanFeatures compute_scan_features(const PointCloud& cloud, const AlignOptions& options, double resolution,
                                   int threads);

// Adds the FPFH descriptors to features computed without them (method auto computes them only
// for the scans of pairs that need feature matching). No-op when they are there.
void add_descriptors(ScanFeatures& features, const AlignOptions& options, double resolution, int threads);

struct PairAlignment {
  bool accepted = false;
  std::string reason;  // why rejected ("" when accepted), e.g. "overlap 3 % < 10 %"
  AlignMethod method = AlignMethod::kFpfh;
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();  // p_target = transform * p_source
  int correspondences = 0;                                      // descriptor matches (fpfh)
  int inliers = 0;                 // RANSAC inliers (fpfh) or overlapping keypoints (multistart, given)
  double correspondence_rmse = 0;  // of the RANSAC inliers, scan units (fpfh)
  double overlap = 0;              // share of source keypoints within overlap_distance of the target
  int overlap_points = 0;          // how many
  double inlier_rmse = 0;          // RMSE of those distances, scan units
  double plane_rmse = 0;           // RMSE of their distances to the target's tangent planes, scan units
  double plane_sigma = 0;          // robust spread of those distances (1.4826 x median), scan units
  // fpfh: tight residuals of the best verified hypothesis ending elsewhere / the winner's;
  // multistart: runner-up / best fitness; 0 = no distinct runner-up.
  double ambiguity = 0;
  int iterations = 0;    // RANSAC samples or multistart starts
  double expected_plane_rmse = 0;  // what the two scans' own noise leaves (ScanFeatures::plane_noise)
  int hypothesis = 0;              // which RANSAC hypothesis (best first) won the verification
  double seconds = 0;    // wall time of the pair (metrics only)

  std::string brief() const;  // one line for logs and `status`
};

// Aligns source onto target from precomputed features; `target_cloud` and `target_tree` (over its
// points) give the overlap estimate and the ICP polish. `initial` is the answer of method given
// and ignored otherwise. Deterministic for a seed, identical for any `threads` (0 = all).
PairAlignment align_scans(const ScanFeatures& source, const ScanFeatures& target,
                          const PointCloud& target_cloud, const KdTree& target_tree,
                          const AlignOptions& options, double resolution, uint64_t seed, int threads,
                          const Eigen::Isometry3d& initial = Eigen::Isometry3d::Identity());

// One-shot convenience: features of both clouds, then align_scans.
PairAlignment align_pair(const PointCloud& source, const PointCloud& target, const AlignOptions& options,
                         double resolution, uint64_t seed, int threads,
                         const Eigen::Isometry3d& initial = Eigen::Isometry3d::Identity());

}  // namespace s2m::align
