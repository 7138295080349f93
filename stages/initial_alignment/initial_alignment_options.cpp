// The initial_alignment section: its schema (decoding, ranges, docs, digest), the cross-field
// checks and the resolution of `auto` lengths.
#include <cmath>
#include <string>

#include "config/schema.h"
#include "config/yaml_util.h"
#include "pipeline/core/errors.h"
#include "stages/initial_alignment/initial_alignment.h"

namespace s2m::align {

namespace {

void require(bool ok, const std::string& message) {
  if (!ok) throw StageError(kInitialAlignmentStageName, message);
}

}  // namespace

const char* align_method_name(AlignMethod method) {
  switch (method) {
    case AlignMethod::kFpfh:
      return "fpfh";
    case AlignMethod::kMultistart:
      return "multistart";
    case AlignMethod::kGiven:
      return "given";
    case AlignMethod::kAuto:
      return "auto";
  }
  return "?";
}

const Schema<AlignOptions>& align_schema() {
  static const Schema<AlignOptions> schema = [] {
    Schema<AlignOptions> s(kInitialAlignmentStageName,
                           "Per scan pair: a coarse transform from FPFH matches + RANSAC (or multistart ICP, "
                           "or the given poses), accepted only when the pair really overlaps.");
    using O = AlignOptions;
    s.choice("method", &O::method,
             {{"auto", AlignMethod::kAuto},
              {"fpfh", AlignMethod::kFpfh},
              {"multistart", AlignMethod::kMultistart},
              {"given", AlignMethod::kGiven}},
             "auto = pairs whose scans both have a prior pose are aligned from it, by fpfh where that fails, "
             "the others by fpfh; fpfh = descriptor matches + RANSAC; multistart = ICP from many start "
             "rotations; given = the initial poses only");
    s.option("keypoint_voxel", &O::keypoint_voxel, Range::Positive(),
             "keypoints: one point per voxel of this edge (the one nearest the voxel centre)");
    s.option("feature_radius", &O::feature_radius, Range::Positive(),
             "FPFH support radius around each keypoint (neighbours among the keypoints)");
    s.option("min_feature_neighbors", &O::min_feature_neighbors, "", Range::Closed(1, 10000),
             "keypoints with fewer neighbours within feature_radius get no descriptor");
    s.option("mutual_filter", &O::mutual_filter, "keep a descriptor match only when it is mutual");
    s.option("ratio_test", &O::ratio_test, "", Range::OpenClosed(0, 1),
             "Lowe's ratio test: nearest / second-nearest descriptor distance < this; 1 = off");
    s.option("max_correspondence_distance", &O::max_correspondence_distance, Range::Positive(),
             "RANSAC inlier bound: matched points closer than this after the transform");
    s.option(
        "edge_length_similarity", &O::edge_length_similarity, "", Range::Closed(0, 1),
        "RANSAC prerejection: each sample edge and its match differ by at most this ratio (shorter/longer)");
    s.option(
        "normal_angle_deg", &O::normal_angle_deg, "degrees", Range::OpenClosed(0, 180),
        "matched normals must agree within this angle after the transform (samples and overlap); 180 = off");
    s.option("max_iterations", &O::max_iterations, "", Range::Closed(1, 100000000), "RANSAC samples at most");
    s.option("confidence", &O::confidence, "", Range::Closed(0.5, 0.999999),
             "RANSAC stops once a better sample is less likely than 1 - confidence");
    s.option("refine_iterations", &O::refine_iterations, "", Range::Closed(0, 1000),
             "point-to-plane ICP iterations polishing each hypothesis before the decision; 0 = none");
    s.choice("polish_metric", &O::polish_metric,
             {{"point_to_plane", icp::Metric::kPointToPlane},
              {"symmetric", icp::Metric::kSymmetric},
              {"gicp", icp::Metric::kGeneralized}},
             "ICP factor of the polish and of multistart's local search (pairwise_icp's metrics)");
    s.option("multistart_rotations", &O::multistart_rotations, "", Range::Closed(24, 100000),
             "multistart: start rotations (24 = the cube group, more = a Super-Fibonacci set)");
    s.option("prior_translation", &O::prior_translation, Range::Positive(),
             "auto, given: how far a prior relative pose may be off in translation (odometry grade); the "
             "polish from it starts pairing points this far apart, plus the rotation's share");
    s.option(
        "prior_rotation_deg", &O::prior_rotation_deg, "degrees", Range::Closed(0, 90),
        "auto, given: how far a prior relative pose may be off in rotation; adds this angle x the source "
        "points' median range to the starting pair distance");
    s.option("overlap_distance", &O::overlap_distance, Range::Positive(),
             "overlap: a source keypoint overlaps when the target is within this (normals agreeing)");
    s.option("verify_hypotheses", &O::verify_hypotheses, "", Range::Closed(1, 1000),
             "fpfh: distinct RANSAC hypotheses polished and verified on the dense points (most tight "
             "residuals wins)");
    s.option("screen_hypotheses", &O::screen_hypotheses, "", Range::Closed(1, 10000),
             "fpfh: distinct RANSAC hypotheses ranked by a short polish and a sparse verification; the best "
             "verify_hypotheses of them are verified in full");
    s.option("min_inliers", &O::min_inliers, "", Range::Closed(3, 100000000),
             "accept: descriptor matches agreeing with the final transform (multistart, given: overlapping "
             "keypoints) >= this");
    s.option("min_overlap", &O::min_overlap, "fraction", Range::Closed(0, 1),
             "accept: share of source keypoints that overlap the target >= this");
    s.option("max_plane_rmse", &O::max_plane_rmse, Range::Positive(),
             "accept: RMSE of the overlapping keypoints' distances to the target's tangent planes <= this");
    s.option("max_noise_ratio", &O::max_noise_ratio, "", Range::AtLeast(1),
             "accept (fpfh, given): dense plane RMSE <= this x what the two scans' own noise leaves");
    s.option(
        "max_ambiguity", &O::max_ambiguity, "fraction", Range::OpenClosed(0, 1),
        "accept (fpfh): the best polished hypothesis turned by > 45 degrees from the winner leaves < this "
        "share of the winner's tight residuals (a symmetric scene fits both); 1 = off");
    s.option(
        "complete_pairs", &O::complete_pairs,
        "after matching, pairs joined by the accepted ones (rejected, or never candidates) with a predicted "
        "overlap >= min_overlap are aligned again from the pose composed through the accepted pairs' "
        "spanning tree (method tree)");
    s.option("complete_min_overlap", &O::complete_min_overlap, "fraction", Range::Closed(0, 1),
             "complete_pairs: predicted and final overlap of a pair from the tree >= this");
    s.option("all_pairs_up_to", &O::all_pairs_up_to, "scans", Range::AtLeast(2),
             "with at most this many scans every pair is tried; beyond, each scan is tried with its "
             "neighbors_per_scan scans sharing the most mutual FPFH matches with it");
    s.option("neighbors_per_scan", &O::neighbors_per_scan, "scans", Range::AtLeast(1),
             "candidate partners per scan when there are more than all_pairs_up_to scans");
    s.option("sequence_neighbors", &O::sequence_neighbors, "scans", Range::AtLeast(0),
             "beyond all_pairs_up_to scans, each scan is also tried with the next this many in the "
             "project's order (a sequence's following frames)");
    s.option("pairs", &O::pairs, "scan pairs always tried, e.g. [[bun000, chin]]");
    s.option("exclude_pairs", &O::exclude_pairs, "scan pairs never tried (in either order)");
    return s;
  }();
  return schema;
}

void check_options(const AlignOptions& o) {
  // Every single-option range is the schema's; what stays here relates options to each other.
  const std::string problem = align_schema().range_problem(o);
  require(problem.empty(), problem);
  // Both in the same kind of unit: the feature support must see beyond the keypoint spacing.
  if (o.feature_radius.automatic == o.keypoint_voxel.automatic)
    require(o.feature_radius.value > o.keypoint_voxel.value,
            "feature_radius: must exceed keypoint_voxel (" + o.feature_radius.text() +
                " <= " + o.keypoint_voxel.text() + "), or descriptors see almost no neighbours");
}

ResolvedAlignLengths resolve_lengths(const AlignOptions& o, double resolution) {
  const bool any_auto = o.keypoint_voxel.automatic || o.feature_radius.automatic ||
                        o.max_correspondence_distance.automatic || o.overlap_distance.automatic ||
                        o.max_plane_rmse.automatic;
  require(!any_auto || (resolution > 0 && std::isfinite(resolution)),
          "resolution " + format_number(resolution) + " cannot resolve 'auto' lengths (needs > 0)");
  ResolvedAlignLengths l;
  l.keypoint_voxel = o.keypoint_voxel.resolve(resolution);
  l.feature_radius = o.feature_radius.resolve(resolution);
  l.max_correspondence_distance = o.max_correspondence_distance.resolve(resolution);
  l.overlap_distance = o.overlap_distance.resolve(resolution);
  l.max_plane_rmse = o.max_plane_rmse.resolve(resolution);
  return l;
}

}  // namespace s2m::align
