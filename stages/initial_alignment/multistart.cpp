// Multistart ICP: coarse point-to-plane ICP from every start on a subset with a shrinking pairing
// bound, then a polish of the best few on all given source points.
#include "stages/initial_alignment/multistart.h"

#include <algorithm>
#include <cmath>

#include "pipeline/core/math.h"
#include "pipeline/core/parallel.h"
#include "stages/initial_alignment/refine.h"
#include "stages/initial_alignment/sample_consensus.h"

namespace s2m::align {

namespace {

Eigen::Vector3d centroid_of(const std::vector<Eigen::Vector3f>& points) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : points) c += p.cast<double>();
  return points.empty() ? c : Eigen::Vector3d(c / static_cast<double>(points.size()));
}

struct Ranked {
  RefineResult r;
  int start = 0;
};

bool better(const Ranked& a, const Ranked& b) {
  if (a.r.fitness != b.r.fitness) return a.r.fitness > b.r.fitness;
  if (a.r.rmse != b.r.rmse) return a.r.rmse < b.r.rmse;
  return a.start < b.start;
}

}  // namespace

std::vector<Eigen::Quaterniond> cube_rotations() {
  // Identity, 9 face rotations (90/180/270 degrees about x, y, z), 6 edge rotations (180 degrees
  // about face diagonals) and 8 vertex rotations (120/240 degrees about body diagonals).
  std::vector<Eigen::Quaterniond> out;
  out.emplace_back(Eigen::Quaterniond::Identity());
  const Eigen::Vector3d axes[3] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                   Eigen::Vector3d::UnitZ()};
  for (const auto& a : axes)
    for (int k = 1; k <= 3; ++k) out.emplace_back(Eigen::AngleAxisd(k * kPi / 2, a));
  const Eigen::Vector3d edges[6] = {{1, 1, 0}, {1, -1, 0}, {1, 0, 1}, {1, 0, -1}, {0, 1, 1}, {0, 1, -1}};
  for (const auto& e : edges) out.emplace_back(Eigen::AngleAxisd(kPi, e.normalized()));
  const Eigen::Vector3d corners[4] = {{1, 1, 1}, {1, 1, -1}, {1, -1, 1}, {-1, 1, 1}};
  for (const auto& c : corners)
    for (int k = 1; k <= 2; ++k) out.emplace_back(Eigen::AngleAxisd(k * 2 * kPi / 3, c.normalized()));
  return out;
}

std::vector<Eigen::Quaterniond> super_fibonacci_rotations(int n) {
  // Alexa's spiral: radii sqrt(s/n), sqrt(1 - s/n) of two circles of the Hopf-like split of S^3,
  // angles advanced by the irrationals sqrt(2) and the root psi of x^4 = x + 4.
  constexpr double kPhi = 1.4142135623730950488;
  constexpr double kPsi = 1.5337511687552042881;
  std::vector<Eigen::Quaterniond> out;
  out.reserve(std::max(0, n));
  for (int i = 0; i < n; ++i) {
    const double s = i + 0.5;
    const double r = std::sqrt(s / n);
    const double big_r = std::sqrt(1.0 - s / n);
    const double alpha = 2 * kPi * s / kPhi;
    const double beta = 2 * kPi * s / kPsi;
    out.emplace_back(big_r * std::cos(beta), r * std::sin(alpha), r * std::cos(alpha),
                     big_r * std::sin(beta));
    out.back().normalize();
  }
  return out;
}

std::vector<Eigen::Quaterniond> start_rotations(int n) {
  return n <= 24 ? cube_rotations() : super_fibonacci_rotations(n);
}

MultistartResult multistart_registration(const std::vector<Eigen::Vector3f>& source_points,
                                         const std::vector<Eigen::Vector3f>& source_normals,
                                         const std::vector<Eigen::Vector3f>& target_points,
                                         const std::vector<Eigen::Vector3f>& target_normals,
                                         const KdTree& target_tree, const MultistartOptions& options,
                                         int threads) {
  MultistartResult result;
  if (source_points.size() < 6 || target_points.size() < 6 || !(options.max_correspondence_distance > 0))
    return result;
  const int nt = omp_threads(threads);
  const bool with_normals = source_normals.size() == source_points.size();

  // Coarse subset, evenly spaced in index order.
  const size_t m =
      std::min<size_t>(source_points.size(), static_cast<size_t>(std::max(6, options.max_points)));
  std::vector<Eigen::Vector3f> sub(m), sub_normals;
  for (size_t i = 0; i < m; ++i) sub[i] = source_points[(i * source_points.size()) / m];
  if (with_normals) {
    sub_normals.resize(m);
    for (size_t i = 0; i < m; ++i) sub_normals[i] = source_normals[(i * source_points.size()) / m];
  }

  const Eigen::Vector3d cs = centroid_of(source_points);
  const Eigen::Vector3d ct = centroid_of(target_points);
  double extent = 0;
  for (const auto& p : source_points) extent = std::max(extent, (p.cast<double>() - cs).norm());

  const std::vector<Eigen::Quaterniond> rotations = start_rotations(options.rotations);
  result.starts = static_cast<int>(rotations.size());
  std::vector<Ranked> coarse(rotations.size());

  RefineOptions coarse_options;
  coarse_options.metric = options.metric;
  coarse_options.iterations = options.coarse_iterations;
  coarse_options.max_correspondence_distance = options.max_correspondence_distance;
  // A pairing bound of the whole extent would let the non-overlapping parts drag a partial
  // overlap away; a third of it still reaches across the start rotations' spacing.
  coarse_options.initial_distance =
      std::max(options.initial_fraction * extent, options.max_correspondence_distance);
  // Far from the answer normals disagree by much; gate them loosely in the coarse round.
  coarse_options.normal_angle_deg = std::max(options.normal_angle_deg, 90.0);

#pragma omp parallel for schedule(dynamic, 1) num_threads(nt)
  for (long s = 0; s < static_cast<long>(rotations.size()); ++s) {
    Eigen::Isometry3d start = Eigen::Isometry3d::Identity();
    start.linear() = rotations[s].toRotationMatrix();
    start.translation() = ct - start.linear() * cs;
    RefineResult r =
        refine_icp(sub, sub_normals, target_points, target_normals, target_tree, start, coarse_options, 1);
    // Rank every start by the same (final) gate, normals included.
    r = evaluate_alignment(sub, sub_normals, target_points, target_normals, target_tree, r.transform,
                           options.max_correspondence_distance, options.normal_angle_deg, 1);
    coarse[s] = Ranked{r, static_cast<int>(s)};
  }
  std::vector<Ranked> order = coarse;
  std::sort(order.begin(), order.end(), better);

  // Polish the best distinct starts on all source points.
  std::vector<Ranked> picks;
  for (const Ranked& c : order) {
    if (static_cast<int>(picks.size()) >= std::max(1, options.keep)) break;
    bool same = false;
    for (const Ranked& p : picks)
      same = same || rotation_difference_deg(p.r.transform, c.r.transform) <= options.distinct_angle_deg;
    if (!same) picks.push_back(c);
  }
  RefineOptions fine_options;
  fine_options.metric = options.metric;
  fine_options.iterations = options.fine_iterations;
  fine_options.max_correspondence_distance = options.max_correspondence_distance;
  fine_options.initial_distance = 2 * options.max_correspondence_distance;
  fine_options.normal_angle_deg = options.normal_angle_deg;
  std::vector<Ranked> fine(picks.size());
#pragma omp parallel for schedule(dynamic, 1) num_threads(nt)
  for (long k = 0; k < static_cast<long>(picks.size()); ++k) {
    fine[k] = Ranked{refine_icp(source_points, source_normals, target_points, target_normals, target_tree,
                                picks[k].r.transform, fine_options, 1),
                     picks[k].start};
  }
  std::sort(fine.begin(), fine.end(), better);
  const Ranked& best = fine.front();
  result.found = best.r.pairs >= 3;
  result.transform = best.r.transform;
  result.fitness = best.r.fitness;
  result.rmse = best.r.rmse;
  result.pairs = best.r.pairs;
  result.best_start = best.start;
  for (size_t k = 1; k < fine.size(); ++k) {
    if (rotation_difference_deg(fine[k].r.transform, best.r.transform) > options.distinct_angle_deg) {
      result.second_fitness = fine[k].r.fitness;
      break;
    }
  }
  return result;
}

}  // namespace s2m::align
