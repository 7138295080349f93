// Multiview ICP as one Ceres problem per round: point-to-plane (or symmetric) residuals of the
// nearest-neighbour correspondences between all overlapping scan pairs, over a rigid correction of
// every scan but the fixed one.
#include "stages/global_relaxation/multiview_icp.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <numeric>

#include "pipeline/core/errors.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/math.h"

namespace s2m::relax {
namespace {

constexpr const char* kStage = "global_relaxation";
// Fewer matches than this make a pair's contribution noise, whatever its overlap share.
constexpr size_t kMinPairMatches = 10;
// Border test: a point is on the border when the centroid of its kBorderNeighbours nearest
// neighbours, projected into its tangent plane, lies more than kBorderShift x their mean distance
// away from it (about 0 inside a regular sampling, about 0.5 on a straight edge).
constexpr int kBorderNeighbours = 12;
constexpr double kBorderShift = 0.25;

using Clock = std::chrono::steady_clock;
using icp::Vec3;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// One scan's share of the problem: its sample (the points that look for partners), its KD-tree
// over all its points (the partners), and its bounding box in its own frame.
struct ScanData {
  const PointCloud* cloud = nullptr;
  std::vector<int> sample;
  std::unique_ptr<KdTree> tree;
  std::vector<uint8_t> border;  // per point, 1 = on the scan's border (empty = none marked)
  Eigen::Vector3d box_min = Eigen::Vector3d::Zero();
  Eigen::Vector3d box_max = Eigen::Vector3d::Zero();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // of the sample, scan frame
};

std::vector<uint8_t> border_points(const PointCloud& c, const KdTree& tree, int threads) {
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn(c.points.data(), c.size(), kBorderNeighbours + 1, &idx, &d2, threads);
  std::vector<uint8_t> out(c.size(), 0);
  const int k = kBorderNeighbours + 1;
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1)
  for (long i = 0; i < static_cast<long>(c.size()); ++i) {
    const Eigen::Vector3d p = c.points[i].cast<double>();
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double mean = 0;
    int m = 0;
    for (int j = 1; j < k; ++j) {  // j = 0 is the point itself
      const int q = idx[i * k + j];
      if (q < 0) continue;
      sum += c.points[q].cast<double>();
      mean += std::sqrt(static_cast<double>(d2[i * k + j]));
      ++m;
    }
    if (m < 3) {
      out[i] = 1;
      continue;
    }
    const Eigen::Vector3d n = c.normals[i].cast<double>();
    Eigen::Vector3d shift = sum / m - p;
    shift -= shift.dot(n) * n;
    out[i] = shift.norm() > kBorderShift * (mean / m) ? 1 : 0;
  }
  return out;
}

// A correspondence in world coordinates at the poses of its round: point a of the source with
// normal na, its nearest neighbour b in the target with normal nb.
struct Correspondence {
  Eigen::Vector3d a, b, na, nb;
};

struct PairMatches {
  int source = 0;
  int target = 0;
  std::vector<Correspondence> matches;
};

// Residual over the corrections (rotation vector w, translation v) of the source and the target,
// each a rigid motion about its scan's centroid c in the world frame: x -> R(w) (x - c) + c + v.
// Rotating about the centroid rather than the world origin keeps rotation and translation
// decoupled however far the scans are from the origin.
class PointCost {
 public:
  PointCost(const Correspondence& c, const Eigen::Vector3d& source_centroid,
            const Eigen::Vector3d& target_centroid, icp::Metric metric)
      : a_(c.a - source_centroid),
        b_(c.b - target_centroid),
        offset_(source_centroid - target_centroid),
        na_(c.na),
        nb_(c.nb),
        symmetric_(metric == icp::Metric::kSymmetric) {}

  template <class T>
  bool operator()(const T* source, const T* target, T* residual) const {
    const Vec3<T> a = a_.cast<T>(), b = b_.cast<T>(), na = na_.cast<T>(), nb = nb_.cast<T>();
    Vec3<T> ra, rb, rnb, rna = Vec3<T>::Zero();  // the source normal only for the symmetric factor
    ceres::AngleAxisRotatePoint(source, a.data(), ra.data());
    ceres::AngleAxisRotatePoint(target, b.data(), rb.data());
    if (symmetric_) ceres::AngleAxisRotatePoint(source, na.data(), rna.data());
    ceres::AngleAxisRotatePoint(target, nb.data(), rnb.data());
    const Vec3<T> d = ra + Eigen::Map<const Vec3<T>>(source + 3) - rb -
                      Eigen::Map<const Vec3<T>>(target + 3) + offset_.cast<T>();
    residual[0] = symmetric_ ? icp::SymmetricFactor::residual(d, rna, rnb)
                             : icp::PointToPlaneFactor::residual(d, rna, rnb);
    return true;
  }

 private:
  Eigen::Vector3d a_, b_, offset_, na_, nb_;
  bool symmetric_;
};

using Correction = Eigen::Matrix<double, 6, 1>;

// The world-frame motion of a correction about centroid c: x -> R(w) (x - c) + c + v.
Eigen::Isometry3d correction_transform(const Correction& d, const Eigen::Vector3d& c) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  const double angle = d.head<3>().norm();
  if (angle > 0) t.linear() = Eigen::AngleAxisd(angle, d.head<3>() / angle).toRotationMatrix();
  t.translation() = c + d.tail<3>() - t.linear() * c;
  return t;
}

// World bounding boxes of the posed scans, from their local boxes' corners.
void world_box(const ScanData& s, const Eigen::Isometry3d& pose, Eigen::Vector3d* lo, Eigen::Vector3d* hi) {
  *lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  *hi = -*lo;
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::Vector3d p((corner & 1) ? s.box_max.x() : s.box_min.x(),
                            (corner & 2) ? s.box_max.y() : s.box_min.y(),
                            (corner & 4) ? s.box_max.z() : s.box_min.z());
    const Eigen::Vector3d w = pose * p;
    *lo = lo->cwiseMin(w);
    *hi = hi->cwiseMax(w);
  }
}

// Nearest-neighbour correspondences of every ordered pair of posed scans whose boxes come within
// `distance`, in a fixed pair order; pairs with too few matches are left out.
std::vector<PairMatches> associate(const std::vector<ScanData>& scans,
                                   const std::vector<std::optional<Eigen::Isometry3d>>& poses,
                                   double distance, const ResolvedMultiviewOptions& s, int threads) {
  const int n = static_cast<int>(scans.size());
  std::vector<Eigen::Vector3d> lo(n), hi(n);
  for (int i = 0; i < n; ++i)
    if (poses[i]) world_box(scans[i], *poses[i], &lo[i], &hi[i]);
  const auto meet = [&](int i, int j) {
    return !(((lo[i].array() - distance) > hi[j].array()).any() ||
             ((lo[j].array() - distance) > hi[i].array()).any());
  };
  // picked[i][j]: j is among i's partners (all box-meeting scans, or the max_partners nearest).
  std::vector<std::vector<bool>> picked(n, std::vector<bool>(n, false));
  for (int i = 0; i < n; ++i) {
    if (!poses[i]) continue;
    const Eigen::Vector3d ci = *poses[i] * scans[i].centroid;
    std::vector<std::pair<double, int>> near;
    for (int j = 0; j < n; ++j)
      if (j != i && poses[j] && meet(i, j)) near.emplace_back((*poses[j] * scans[j].centroid - ci).norm(), j);
    std::sort(near.begin(), near.end());
    const size_t keep =
        s.max_partners > 0 ? std::min(near.size(), static_cast<size_t>(s.max_partners)) : near.size();
    for (size_t k = 0; k < keep; ++k) picked[i][near[k].second] = true;
  }
  std::vector<std::pair<int, int>> candidates;
  for (int i = 0; i < n; ++i) {
    if (!poses[i] || scans[i].sample.empty()) continue;
    for (int j = 0; j < n; ++j)
      if (picked[i][j] || picked[j][i]) candidates.emplace_back(i, j);
  }
  const double cos_limit = std::cos(s.max_normal_angle_deg * kPi / 180.0);
  const float limit2 = static_cast<float>(distance * distance);
  std::vector<PairMatches> slots(candidates.size());
#pragma omp parallel for schedule(dynamic) num_threads(threads) if (threads > 1)
  for (long c = 0; c < static_cast<long>(candidates.size()); ++c) {
    const int i = candidates[c].first;
    const int j = candidates[c].second;
    const ScanData& src = scans[i];
    const ScanData& dst = scans[j];
    const Eigen::Isometry3d into_target = poses[j]->inverse() * *poses[i];
    const Eigen::Isometry3f t = into_target.cast<float>();
    const Eigen::Matrix3f r = t.linear();
    std::vector<Eigen::Vector3f> queries(src.sample.size());
    for (size_t k = 0; k < src.sample.size(); ++k) queries[k] = t * src.cloud->points[src.sample[k]];
    std::vector<int> idx;
    std::vector<float> d2;
    dst.tree->knn(queries.data(), queries.size(), 1, &idx, &d2, 1);
    PairMatches& out = slots[c];
    out.source = i;
    out.target = j;
    const Eigen::Matrix3d ri = poses[i]->linear();
    const Eigen::Matrix3d rj = poses[j]->linear();
    for (size_t k = 0; k < queries.size(); ++k) {
      if (idx[k] < 0 || d2[k] > limit2) continue;
      if (!dst.border.empty() && (dst.border[idx[k]] || src.border[src.sample[k]])) continue;
      const Eigen::Vector3f& np = src.cloud->normals[src.sample[k]];
      const Eigen::Vector3f& nq = dst.cloud->normals[idx[k]];
      if ((r * np).dot(nq) < cos_limit) continue;
      Correspondence m;
      m.a = *poses[i] * src.cloud->points[src.sample[k]].cast<double>();
      m.b = *poses[j] * dst.cloud->points[idx[k]].cast<double>();
      m.na = ri * np.cast<double>();
      m.nb = rj * nq.cast<double>();
      out.matches.push_back(m);
    }
    const double needed = std::max(static_cast<double>(kMinPairMatches), s.min_overlap * src.sample.size());
    if (static_cast<double>(out.matches.size()) < needed) out.matches.clear();
  }
  std::vector<PairMatches> used;
  for (PairMatches& p : slots)
    if (!p.matches.empty()) used.push_back(std::move(p));
  return used;
}

// The residual at zero corrections (the poses of the association).
double residual_now(const Correspondence& c, icp::Metric metric) {
  return icp::residual(metric, c.a - c.b, c.na, c.nb);
}

double rms_of(const std::vector<PairMatches>& pairs, icp::Metric metric, size_t* count) {
  double sum = 0;
  size_t m = 0;
  for (const PairMatches& p : pairs) {
    for (const Correspondence& c : p.matches) {
      const double r = residual_now(c, metric);
      sum += r * r;
      ++m;
    }
  }
  if (count) *count = m;
  return m > 0 ? std::sqrt(sum / static_cast<double>(m)) : 0.0;
}

// Scans joined to `fixed` through the pairs (the others have no anchor: their correction would be
// a free gauge).
std::vector<bool> anchored(int n, const std::vector<PairMatches>& pairs, int fixed) {
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  const auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const PairMatches& p : pairs) parent[find(p.source)] = find(p.target);
  std::vector<bool> out(n);
  for (int i = 0; i < n; ++i) out[i] = find(i) == find(fixed);
  return out;
}

}  // namespace

void check_multiview(const ResolvedMultiviewOptions& s) {
  const auto bad = [](const std::string& what) { throw StageError(kStage, what); };
  if (s.rounds < 1) bad("multiview_rounds: must be >= 1");
  if (!(s.max_distance > 0) || !std::isfinite(s.max_distance)) bad("multiview_max_distance: must be > 0");
  if (!(s.min_distance > 0) || !(s.min_distance <= s.max_distance))
    bad("multiview_min_distance: must be > 0 and <= multiview_max_distance");
  if (!(s.max_normal_angle_deg > 0 && s.max_normal_angle_deg <= 180))
    bad("multiview_max_normal_angle_deg: must be in (0, 180]");
  if (!(s.min_overlap >= 0 && s.min_overlap <= 1)) bad("multiview_min_overlap: must be in [0, 1]");
  if (s.max_partners < 0) bad("multiview_max_partners: must be >= 0");
  if (!(s.robust_scale >= 0) || !std::isfinite(s.robust_scale)) bad("multiview_robust_scale: must be >= 0");
  if (s.max_iterations < 1) bad("multiview max_iterations: must be >= 1");
  if (!(s.rotation_epsilon_deg >= 0) || !(s.translation_epsilon >= 0))
    bad("multiview epsilons: must be >= 0");
}

MultiviewResult multiview_icp(const std::vector<const PointCloud*>& clouds,
                              const std::vector<std::optional<Eigen::Isometry3d>>& poses, int fixed,
                              const ResolvedMultiviewOptions& settings, int threads,
                              const CancelToken* cancel) {
  const Clock::time_point start = Clock::now();
  check_multiview(settings);
  const int n = static_cast<int>(clouds.size());
  if (static_cast<int>(poses.size()) != n)
    throw StageError(kStage, "multiview_icp: " + std::to_string(poses.size()) + " poses for " +
                                 std::to_string(n) + " clouds");
  if (fixed < 0 || fixed >= n || !poses[fixed])
    throw StageError(kStage, "multiview_icp: the fixed scan has no pose");
  threads = std::max(threads, 1);

  std::vector<ScanData> scans(n);
  for (int i = 0; i < n; ++i) {
    if (!poses[i]) continue;
    const PointCloud* c = clouds[i];
    if (c == nullptr || c->empty())
      throw StageError(kStage, "multiview_icp: scan " + std::to_string(i) + " has no points");
    if (!c->has_normals())
      throw StageError(kStage, "multiview_icp: scan " + std::to_string(i) + " has no normals");
    ScanData& s = scans[i];
    s.cloud = c;
    s.tree = std::make_unique<KdTree>(c->points);
    if (settings.reject_boundary) s.border = border_points(*c, *s.tree, threads);
    const size_t step =
        settings.max_points > 0 ? (c->size() + settings.max_points - 1) / settings.max_points : 1;
    for (size_t k = 0; k < c->size(); k += std::max<size_t>(step, 1)) s.sample.push_back(static_cast<int>(k));
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (const Eigen::Vector3f& p : c->points) {
      lo = lo.cwiseMin(p.cast<double>());
      hi = hi.cwiseMax(p.cast<double>());
    }
    s.box_min = lo;
    s.box_max = hi;
    for (int k : s.sample) s.centroid += c->points[k].cast<double>();
    s.centroid /= static_cast<double>(s.sample.size());
  }

  MultiviewResult result;
  result.poses = poses;
  {
    const std::vector<PairMatches> initial =
        associate(scans, poses, settings.min_distance, settings, threads);
    result.rms_before = rms_of(initial, settings.metric, &result.correspondences_before);
  }

  double distance = settings.max_distance;
  for (int round = 0; round < settings.rounds; ++round) {
    if (cancel) cancel->check();
    const Clock::time_point round_start = Clock::now();
    MultiviewRound info;
    info.max_distance = distance;
    const std::vector<PairMatches> all = associate(scans, result.poses, distance, settings, threads);
    const std::vector<bool> in_problem = anchored(n, all, fixed);

    ceres::Problem::Options problem_options;
    ceres::Problem problem(problem_options);
    std::vector<Correction> corrections(n, Correction::Zero());
    std::vector<Eigen::Vector3d> centroids(n, Eigen::Vector3d::Zero());
    for (int i = 0; i < n; ++i)
      if (result.poses[i]) centroids[i] = *result.poses[i] * scans[i].centroid;
    std::vector<bool> added(n, false);
    std::vector<const PairMatches*> used;
    for (const PairMatches& p : all) {
      if (!in_problem[p.source]) continue;  // the pair's target is then outside too
      used.push_back(&p);
      for (int s : {p.source, p.target}) {
        if (added[s]) continue;
        added[s] = true;
        problem.AddParameterBlock(corrections[s].data(), 6);
      }
      for (const Correspondence& c : p.matches) {
        auto* cost = new ceres::AutoDiffCostFunction<PointCost, 1, 6, 6>(
            new PointCost(c, centroids[p.source], centroids[p.target], settings.metric));
        ceres::LossFunction* loss =
            settings.robust_scale > 0 ? new ceres::CauchyLoss(settings.robust_scale) : nullptr;
        problem.AddResidualBlock(cost, loss, corrections[p.source].data(), corrections[p.target].data());
      }
      info.correspondences += p.matches.size();
    }
    info.pairs = used.size();
    result.pairs = used.size();
    result.unrefined.clear();
    for (int i = 0; i < n; ++i)
      if (poses[i] && !in_problem[i]) result.unrefined.push_back(i);
    if (used.empty()) {
      info.seconds = seconds_since(round_start);
      result.rounds.push_back(info);
      break;
    }
    problem.SetParameterBlockConstant(corrections[fixed].data());

    double sum_before = 0;
    for (const PairMatches* p : used)
      for (const Correspondence& c : p->matches) {
        const double r = residual_now(c, settings.metric);
        sum_before += r * r;
      }
    info.rms_before = std::sqrt(sum_before / static_cast<double>(info.correspondences));

    ceres::Solver::Options so;
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
    // One thread: Ceres' threaded evaluator sums partial costs in scheduling order (see relax()).
    so.num_threads = 1;
    so.max_num_iterations = settings.max_iterations;
    so.function_tolerance = 1e-10;
    so.gradient_tolerance = 1e-14;
    so.parameter_tolerance = 1e-10;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    if (summary.termination_type == ceres::FAILURE)
      throw StageError(kStage, "multiview_icp: the solve failed: " + summary.message);
    result.linear_solver = ceres::LinearSolverTypeToString(summary.linear_solver_type_used);
    result.sparse_library =
        ceres::SparseLinearAlgebraLibraryTypeToString(summary.sparse_linear_algebra_library_type);
    info.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;

    double sum_after = 0;
    for (const PairMatches* p : used)
      for (const Correspondence& c : p->matches) {
        double r = 0;
        PointCost(c, centroids[p->source], centroids[p->target], settings.metric)(
            corrections[p->source].data(), corrections[p->target].data(), &r);
        sum_after += r * r;
      }
    info.rms_after = std::sqrt(sum_after / static_cast<double>(info.correspondences));

    for (int i = 0; i < n; ++i) {
      if (!added[i] || i == fixed) continue;
      const Eigen::Isometry3d d = correction_transform(corrections[i], centroids[i]);
      info.max_rotation_deg = std::max(info.max_rotation_deg, corrections[i].head<3>().norm() * 180.0 / kPi);
      info.max_translation = std::max(info.max_translation, corrections[i].tail<3>().norm());
      Eigen::Isometry3d p = d * *result.poses[i];
      // Keep the rotation orthonormal to the last bit over many rounds.
      p.linear() = Eigen::Quaterniond(p.rotation()).normalized().toRotationMatrix();
      result.poses[i] = p;
    }
    info.seconds = seconds_since(round_start);
    result.rounds.push_back(info);
    const bool at_min = distance <= settings.min_distance;
    if (at_min && info.max_rotation_deg <= settings.rotation_epsilon_deg &&
        info.max_translation <= settings.translation_epsilon) {
      result.converged = true;
      break;
    }
    distance = std::max(settings.min_distance, distance * kMultiviewDistanceDecay);
  }

  {
    const std::vector<PairMatches> final_pairs =
        associate(scans, result.poses, settings.min_distance, settings, threads);
    result.rms_after = rms_of(final_pairs, settings.metric, &result.correspondences_after);
  }
  result.seconds = seconds_since(start);
  return result;
}

std::string MultiviewResult::brief() const {
  char buf[400];
  std::snprintf(
      buf, sizeof(buf),
      "multiview ICP: %zu round(s), %zu ordered pair(s), rms %.4g -> %.4g (%zu -> %zu matches), %.2f s, %s",
      rounds.size(), pairs, rms_before, rms_after, correspondences_before, correspondences_after, seconds,
      converged ? "converged" : "not converged");
  std::string out(buf);
  if (!unrefined.empty())
    out += ", " + std::to_string(unrefined.size()) + " scan(s) without overlap left as they were";
  return out;
}

}  // namespace s2m::relax
