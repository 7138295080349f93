// The pair decision: features -> transform hypotheses (RANSAC, multistart or given) -> ICP polish
// -> overlap estimate -> accept or reject with the first failed criterion as the reason.
#include "stages/initial_alignment/initial_alignment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "pipeline/core/errors.h"
#include "pipeline/core/math.h"
#include "pipeline/core/overlap.h"
#include "pipeline/core/robust_stats.h"
#include "stages/initial_alignment/keypoints.h"
#include "stages/initial_alignment/matching.h"
#include "stages/initial_alignment/multistart.h"
#include "stages/initial_alignment/refine.h"
#include "stages/initial_alignment/sample_consensus.h"

namespace s2m::align {

namespace {

const char* const kStage = kInitialAlignmentStageName;

// Hypothesis screening: sample sizes and polish length (see align_scans).
constexpr size_t kScreenKeypoints = 500;
constexpr size_t kScreenVerifyPoints = 2000;
constexpr int kScreenIterations = 10;
// The full polish of the best hypotheses runs on at most this many keypoints: enough to settle
// each one in its basin (the dense verification then ranks them); on the bunny the decisions
// and poses are those of the polish on all ~20 k keypoints, at a fifth of its cost.
constexpr size_t kPolishKeypoints = 2000;
// A runner-up turned beyond this from the winner counts for the ambiguity: a symmetry of the scene
// (a corridor's half turn), not a plane-dominated view's small turn about its planes' normals.
constexpr double kDistinctAngleDeg = 45.0;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string fmt(const char* format, double a, double b = 0) {
  char buf[128];
  std::snprintf(buf, sizeof buf, format, a, b);
  return buf;
}

void require(bool ok, const std::string& message) {
  if (!ok) throw StageError(kStage, message);
}

// Method auto has no prior at this level (the stage resolves priors per pair): it matches features.
bool matches_features(AlignMethod method) { return method == AlignMethod::kFpfh || method == AlignMethod::kAuto; }

// A transform checked on the source's verification points against the whole target.
struct Verification {
  int pairs = 0;          // verification points within the bound of the target, normals agreeing
  double overlap = 0;     // pairs / verification points
  double rmse = 0;        // of their point distances
  double plane_rmse = 0;  // of their distances to the target's tangent planes
  int tight = 0;          // pairs whose plane distance is within tight_bound
  double plane_sigma = 0;  // robust spread of the plane distances: 1.4826 x median |d|
};

Verification verify_transform(const std::vector<Eigen::Vector3f>& points,
                              const std::vector<Eigen::Vector3f>& normals, const PointCloud& target,
                              const KdTree& tree, const Eigen::Isometry3d& transform, double max_distance,
                              double normal_angle_deg, double tight_bound, int threads) {
  Verification v;
  const size_t n = points.size();
  if (n == 0) return v;
  std::vector<Eigen::Vector3f> moved(n);
  const Eigen::Isometry3f t = transform.cast<float>();
  for (size_t i = 0; i < n; ++i) moved[i] = t * points[i];
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn_within(moved.data(), n, 1, static_cast<float>(max_distance), &idx, &d2, threads);
  const double cos_max = normal_angle_deg >= 180 ? -2.0 : std::cos(normal_angle_deg * kPi / 180.0);
  const Eigen::Matrix3d r = transform.linear();
  double sse = 0, plane_sse = 0;
  std::vector<double> abs_plane;
  abs_plane.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    if (idx[i] < 0) continue;
    const Eigen::Vector3d nt = target.normals[idx[i]].cast<double>();
    if ((r * normals[i].cast<double>()).dot(nt) < cos_max) continue;
    const double plane = nt.dot((moved[i] - target.points[idx[i]]).cast<double>());
    ++v.pairs;
    sse += d2[i];
    plane_sse += plane * plane;
    abs_plane.push_back(std::fabs(plane));
    if (std::fabs(plane) <= tight_bound) ++v.tight;
  }
  if (!abs_plane.empty()) v.plane_sigma = kMadToSigma * upper_median(abs_plane);
  v.overlap = static_cast<double>(v.pairs) / static_cast<double>(n);
  if (v.pairs > 0) {
    v.rmse = std::sqrt(sse / v.pairs);
    v.plane_rmse = std::sqrt(plane_sse / v.pairs);
  }
  return v;
}

// Every k-th element, k the smallest step leaving at most `max` (all of them when they fit).
std::vector<Eigen::Vector3f> evenly_spaced(const std::vector<Eigen::Vector3f>& v, size_t max) {
  if (v.size() <= max) return v;
  const size_t step = (v.size() + max - 1) / max;
  std::vector<Eigen::Vector3f> out;
  out.reserve(v.size() / step + 1);
  for (size_t i = 0; i < v.size(); i += step) out.push_back(v[i]);
  return out;
}

}  // namespace

double prior_distance(const std::vector<Eigen::Vector3f>& source_keypoints, const AlignOptions& options,
                      double resolution) {
  std::vector<double> range;
  range.reserve(source_keypoints.size());
  for (const auto& p : source_keypoints) range.push_back(p.cast<double>().norm());
  const double median_range = upper_median(range);
  return options.prior_translation.resolve(resolution) +
         options.prior_rotation_deg * kPi / 180.0 * median_range;
}

void add_descriptors(ScanFeatures& f, const AlignOptions& options, double resolution, int threads) {
  if (f.descriptors) return;
  const auto t0 = std::chrono::steady_clock::now();
  const ResolvedAlignLengths len = resolve_lengths(options, resolution);
  // Every keypoint's FPFH over the keypoints themselves: the cost follows the keypoints, not the
  // density the scan was kept at (bunny: the same pairs and poses as over all points, FPFH ~3 x
  // cheaper; docs/stages/initial_alignment.md).
  std::vector<int> all(f.keypoints.size());
  std::iota(all.begin(), all.end(), 0);
  const std::vector<FpfhDescriptor> d = compute_fpfh(f.keypoints, f.keypoint_normals, all, len.feature_radius,
                                                     threads, options.min_feature_neighbors);
  std::vector<FpfhDescriptor> valid;
  for (size_t k = 0; k < d.size(); ++k) {
    if (!fpfh_valid(d[k])) continue;
    f.feature_points.push_back(f.keypoints[k]);
    f.feature_normals.push_back(f.keypoint_normals[k]);
    valid.push_back(d[k]);
  }
  f.descriptors = std::make_shared<const DescriptorIndex>(std::move(valid));
  f.seconds += seconds_since(t0);
}

ScanFeatures compute_scan_features(const PointCloud& cloud, const AlignOptions& options, double resolution,
                                   int threads) {
  const auto t0 = std::chrono::steady_clock::now();
  require(cloud.has_normals(), "the cloud has no normals (the preprocess stage estimates them)");
  const ResolvedAlignLengths len = resolve_lengths(options, resolution);
  ScanFeatures f;
  f.keypoint_indices = intrinsic_voxel_keypoints(cloud.points, len.keypoint_voxel);
  for (int i : f.keypoint_indices) {
    f.keypoints.push_back(cloud.points[i]);
    f.keypoint_normals.push_back(cloud.normals[i]);
  }
  if (matches_features(options.method)) add_descriptors(f, options, resolution, threads);
  const std::vector<int> verify = intrinsic_voxel_keypoints(cloud.points, resolution > 0 ? resolution : 0.0);
  for (int i : verify) {
    f.verify_points.push_back(cloud.points[i]);
    f.verify_normals.push_back(cloud.normals[i]);
  }
  f.plane_noise = self_plane_noise(cloud, KdTree(cloud.points), f.verify_points, threads);
  f.seconds = seconds_since(t0);
  return f;
}

std::string PairAlignment::brief() const {
  std::string s = accepted ? "accepted" : "rejected (" + reason + ")";
  s += std::string(": ") + align_method_name(method);
  if (matches_features(method))
    s += ", " + std::to_string(inliers) + " inliers of " + std::to_string(correspondences) + " matches";
  s += ", overlap " + fmt("%.1f %%", 100.0 * overlap) + ", rmse " + fmt("%.4g", inlier_rmse) +
       ", plane rmse " + fmt("%.4g", plane_rmse);
  if (ambiguity > 0) s += ", ambiguity " + fmt("%.2f", ambiguity);
  s += ", " + fmt("%.2f s", seconds);
  return s;
}

PairAlignment align_scans(const ScanFeatures& source, const ScanFeatures& target,
                          const PointCloud& target_cloud, const KdTree& target_tree,
                          const AlignOptions& options, double resolution, uint64_t seed, int threads,
                          const Eigen::Isometry3d& initial) {
  const auto t0 = std::chrono::steady_clock::now();
  check_options(options);
  require(target_cloud.has_normals(), "the target cloud has no normals");
  require(target_tree.size() == target_cloud.size(), "the KD-tree is not built over the target cloud");
  const ResolvedAlignLengths len = resolve_lengths(options, resolution);
  PairAlignment out;
  out.method = matches_features(options.method) ? AlignMethod::kFpfh : options.method;  // what was run
  auto finish = [&](std::string reason) {
    out.accepted = reason.empty();
    out.reason = std::move(reason);
    out.seconds = seconds_since(t0);
    return out;
  };
  if (source.keypoints.size() < 3 || target_cloud.size() < 3) return finish("too few points");

  // Hypotheses, best first by the method's own measure.
  std::vector<Eigen::Isometry3d> hypotheses;
  std::vector<Correspondence> matches;
  RansacResult ransac;
  if (matches_features(options.method)) {
    require(source.descriptors && target.descriptors &&
                source.descriptors->size() == source.feature_points.size() &&
                target.descriptors->size() == target.feature_points.size(),
            "features were computed for another method (no descriptors)");
    matches = match_features(*source.descriptors, *target.descriptors,
                             MatchOptions{options.mutual_filter, options.ratio_test}, threads);
    out.correspondences = static_cast<int>(matches.size());
    if (matches.size() < 3)
      return finish("too few correspondences (" + std::to_string(matches.size()) + " < 3)");
    RansacOptions ro;
    ro.max_correspondence_distance = len.max_correspondence_distance;
    ro.edge_length_similarity = options.edge_length_similarity;
    ro.normal_angle_deg = options.normal_angle_deg;
    ro.max_iterations = options.max_iterations;
    ro.confidence = options.confidence;
    ro.max_hypotheses = std::max(options.screen_hypotheses, options.verify_hypotheses);
    ransac = ransac_registration(source.feature_points, source.feature_normals, target.feature_points,
                                 target.feature_normals, matches, ro, seed, threads);
    out.iterations = ransac.iterations;
    if (!ransac.found)
      return finish("no consistent sample in " + std::to_string(ransac.iterations) + " RANSAC iterations");
    for (const auto& h : ransac.hypotheses) hypotheses.push_back(h.transform);
  } else if (options.method == AlignMethod::kMultistart) {
    MultistartOptions mo;
    mo.rotations = options.multistart_rotations;
    mo.max_correspondence_distance = len.overlap_distance;
    mo.normal_angle_deg = std::max(options.normal_angle_deg, 45.0);
    mo.fine_iterations = std::max(options.refine_iterations, 10);
    mo.metric = options.polish_metric;
    const MultistartResult ms =
        multistart_registration(source.keypoints, source.keypoint_normals, target_cloud.points,
                                target_cloud.normals, target_tree, mo, threads);
    out.iterations = ms.starts;
    if (!ms.found) return finish("multistart found no overlapping start");
    hypotheses.push_back(ms.transform);
    if (ms.second_fitness > 0 && ms.fitness > 0) out.ambiguity = ms.second_fitness / ms.fitness;
  } else {
    hypotheses.push_back(initial);
  }

  RefineOptions polish;
  polish.metric = options.polish_metric;
  polish.iterations = options.method == AlignMethod::kMultistart ? 0 : options.refine_iterations;
  polish.max_correspondence_distance = len.overlap_distance;
  polish.initial_distance = std::max(len.max_correspondence_distance, len.overlap_distance);
  const double search_distance = polish.initial_distance;
  // From a prior pose, the pairing starts as far apart as the prior may be off.
  if (options.method == AlignMethod::kGiven)
    polish.initial_distance = std::max(search_distance, prior_distance(source.keypoints, options, resolution));
  polish.normal_angle_deg = options.normal_angle_deg;
  polish.convergence_distance = 1e-3 * len.overlap_distance;
  auto polished = [&](const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                      const Eigen::Isometry3d& start) {
    return polish.iterations > 0
               ? refine_icp(points, normals, target_cloud.points, target_cloud.normals, target_tree, start,
                            polish, threads)
               : evaluate_alignment(points, normals, target_cloud.points, target_cloud.normals, target_tree,
                                    start, len.overlap_distance, options.normal_angle_deg, threads);
  };
  // The residual a right alignment leaves: both scans' own noise (see ScanFeatures::plane_noise).
  const double pair_noise = std::sqrt(0.5 * (source.plane_noise * source.plane_noise +
                                             target.plane_noise * target.plane_noise));
  out.expected_plane_rmse = pair_noise;
  if (options.method != AlignMethod::kMultistart && !source.verify_points.empty()) {
    // Every distinct RANSAC hypothesis (given: the one transform) is polished on the keypoints and
    // verified on the dense points; the one with the most residuals at the noise level wins. A
    // RANSAC winner by a few inliers is often a slid fit; the right answer among the runners-up
    // fits tightly.
    const double tight = 2.0 * (pair_noise > 0 ? pair_noise : 0.25 * len.overlap_distance);
    // The selection pairs points up to max_correspondence_distance apart and judges them by their
    // plane distance: a LiDAR frame's rings fall between the other frame's under the true motion,
    // beyond overlap_distance of any point, and a tighter pairing prefers the identity.
    const double select_distance = len.max_correspondence_distance;
    int chosen = -1;
    Verification chosen_v;
    Eigen::Isometry3d chosen_t = Eigen::Isometry3d::Identity();
    std::vector<size_t> candidates(hypotheses.size());
    std::iota(candidates.begin(), candidates.end(), size_t{0});
    if (hypotheses.size() > static_cast<size_t>(options.verify_hypotheses)) {
      // Screening: a short polish on a few keypoints and a verification on a sparse sample rank
      // the hypotheses cheaply; the best verify_hypotheses go on (in their RANSAC order). In
      // repetitive scenes the right answer ranks far down the RANSAC inlier order.
      const std::vector<Eigen::Vector3f> kp = evenly_spaced(source.keypoints, kScreenKeypoints);
      const std::vector<Eigen::Vector3f> kn = evenly_spaced(source.keypoint_normals, kScreenKeypoints);
      const std::vector<Eigen::Vector3f> vp = evenly_spaced(source.verify_points, kScreenVerifyPoints);
      const std::vector<Eigen::Vector3f> vn = evenly_spaced(source.verify_normals, kScreenVerifyPoints);
      RefineOptions quick = polish;
      quick.iterations = std::min(polish.iterations, kScreenIterations);
      std::vector<int> score(hypotheses.size());
      for (size_t h = 0; h < hypotheses.size(); ++h) {
        const Eigen::Isometry3d t =
            quick.iterations > 0
                ? refine_icp(kp, kn, target_cloud.points, target_cloud.normals, target_tree, hypotheses[h], quick,
                             threads)
                      .transform
                : hypotheses[h];
        score[h] = verify_transform(vp, vn, target_cloud, target_tree, t, select_distance,
                                    options.normal_angle_deg, tight, threads)
                       .tight;
      }
      std::stable_sort(candidates.begin(), candidates.end(),
                       [&](size_t a, size_t b) { return score[a] > score[b]; });
      candidates.resize(static_cast<size_t>(options.verify_hypotheses));
      std::sort(candidates.begin(), candidates.end());
    }
    std::vector<std::pair<Eigen::Isometry3d, int>> verified;  // polished transform, tight residuals
    const std::vector<Eigen::Vector3f> polish_points = evenly_spaced(source.keypoints, kPolishKeypoints);
    const std::vector<Eigen::Vector3f> polish_normals =
        evenly_spaced(source.keypoint_normals, kPolishKeypoints);
    for (const size_t h : candidates) {
      const RefineResult r = polished(polish_points, polish_normals, hypotheses[h]);
      const Verification v = verify_transform(source.verify_points, source.verify_normals, target_cloud,
                                              target_tree, r.transform, select_distance,
                                              options.normal_angle_deg, tight, threads);
      verified.emplace_back(r.transform, v.tight);
      if (chosen < 0 || v.tight > chosen_v.tight) {
        chosen = static_cast<int>(h);
        chosen_v = v;
        chosen_t = r.transform;
      }
    }
    // Ambiguity: the best polished hypothesis turned by more than kDistinctAngleDeg from the
    // winner, by tight residuals against the winner's. A symmetric scene (a corridor, a vase)
    // fits a turned pose as well as the right one. Shifted runners-up are not counted: in a
    // repetitive scene (a street) they fit as well while the winner is right; the pose graph
    // prunes the shifted pairs that win.
    if (matches_features(options.method) && chosen_v.tight > 0) {
      int runner_up = 0;
      for (const auto& [t, count] : verified)
        if (rotation_difference_deg(t, chosen_t) > kDistinctAngleDeg) runner_up = std::max(runner_up, count);
      out.ambiguity = static_cast<double>(runner_up) / chosen_v.tight;
    }
    // A last few ICP iterations on the dense points (none when refine_iterations is 0), then the
    // decision's numbers from them.
    if (polish.iterations > 0) {
      RefineOptions dense = polish;
      dense.initial_distance = search_distance;  // the polish has come within it
      dense.iterations = std::max(polish.iterations * 2 / 3, 3);
      chosen_t = refine_icp(source.verify_points, source.verify_normals, target_cloud.points, target_cloud.normals,
                            target_tree, chosen_t, dense, threads)
                     .transform;
    }
    const Verification v = verify_transform(source.verify_points, source.verify_normals, target_cloud,
                                            target_tree, chosen_t, len.overlap_distance, options.normal_angle_deg,
                                            tight, threads);
    out.transform = chosen_t;
    out.overlap = v.overlap;
    out.overlap_points = v.pairs;
    out.inlier_rmse = v.rmse;
    out.plane_rmse = v.plane_rmse;
    out.plane_sigma = v.plane_sigma;
    out.hypothesis = chosen;
  } else {
    const RefineResult best = polished(source.keypoints, source.keypoint_normals, hypotheses.front());
    out.transform = best.transform;
    out.overlap = best.fitness;
    out.overlap_points = best.pairs;
    out.inlier_rmse = best.rmse;
    out.plane_rmse = best.plane_rmse;
  }
  if (matches_features(options.method)) {
    // Inliers of the matches under the final transform.
    const double max_d2 = len.max_correspondence_distance * len.max_correspondence_distance;
    double sse = 0;
    int count = 0;
    for (const Correspondence& m : matches) {
      const double d2 = (out.transform * source.feature_points[m.source].cast<double>() -
                         target.feature_points[m.target].cast<double>())
                            .squaredNorm();
      if (d2 <= max_d2) {
        ++count;
        sse += d2;
      }
    }
    out.inliers = count;
    out.correspondence_rmse = count > 0 ? std::sqrt(sse / count) : 0.0;
  } else {
    out.inliers = out.overlap_points;
  }
  if (out.inliers < options.min_inliers)
    return finish("too few inliers (" + std::to_string(out.inliers) + " < " +
                  std::to_string(options.min_inliers) + ")");
  if (out.overlap < options.min_overlap)
    return finish(fmt("overlap %.1f %% < ", 100.0 * out.overlap) +
                  fmt("%.1f %%", 100.0 * options.min_overlap));
  if (out.plane_rmse > len.max_plane_rmse)
    return finish(fmt("plane RMSE %.4g > %.4g", out.plane_rmse, len.max_plane_rmse));
  if (pair_noise > 0 && options.method != AlignMethod::kMultistart &&
      out.plane_rmse > options.max_noise_ratio * pair_noise)
    return finish(fmt("plane RMSE %.4g > ", out.plane_rmse) +
                  fmt("%.3g x the scans' noise %.4g", options.max_noise_ratio, pair_noise));
  if (matches_features(options.method) && options.max_ambiguity < 1 && out.ambiguity >= options.max_ambiguity)
    return finish(
        fmt("ambiguous: a pose turned by > 45 deg fits %.0f %% as tightly (>= ", 100 * out.ambiguity) +
        fmt("%.0f %%)", 100 * options.max_ambiguity));
  return finish("");
}

PairAlignment align_pair(const PointCloud& source, const PointCloud& target, const AlignOptions& options,
                         double resolution, uint64_t seed, int threads, const Eigen::Isometry3d& initial) {
  const auto t0 = std::chrono::steady_clock::now();
  require(source.has_normals() && target.has_normals(),
          "both clouds need normals (the preprocess stage estimates them)");
  const KdTree target_tree(target.points);
  const ScanFeatures sf = compute_scan_features(source, options, resolution, threads);
  const ScanFeatures tf = compute_scan_features(target, options, resolution, threads);
  PairAlignment out = align_scans(sf, tf, target, target_tree, options, resolution, seed, threads, initial);
  out.seconds = seconds_since(t0);
  return out;
}

}  // namespace s2m::align
