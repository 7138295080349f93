// Compact ICP: exact nearest neighbours, distance and normal gating, the shared point-to-plane
// factor's Gauss-Newton step (icp_factor.h) inside a trust region.
#include "stages/initial_alignment/refine.h"

#include <algorithm>
#include <cmath>

#include "pipeline/core/icp_factor.h"
#include "pipeline/core/math.h"

namespace s2m::align {

namespace {

constexpr double kMaxStepAngle = 0.15;  // radians per point-to-plane iteration (~8.6 degrees)

struct Pairing {
  std::vector<int> source;  // indices of paired source points
  std::vector<int> target;
  std::vector<double> d2;
};

Pairing pair_points(const std::vector<Eigen::Vector3f>& moved,
                    const std::vector<Eigen::Vector3f>& moved_normals,
                    const std::vector<Eigen::Vector3f>& target_normals, const KdTree& tree,
                    double max_distance, double normal_angle_deg, int threads) {
  Pairing p;
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn_within(moved.data(), moved.size(), 1, static_cast<float>(max_distance), &idx, &d2, threads);
  const bool check_normals = normal_angle_deg < 180 && !moved_normals.empty() && !target_normals.empty();
  const float min_cos = static_cast<float>(std::cos(normal_angle_deg * kPi / 180.0));
  for (size_t i = 0; i < moved.size(); ++i) {
    if (idx[i] < 0) continue;
    if (check_normals && moved_normals[i].dot(target_normals[idx[i]]) < min_cos) continue;
    p.source.push_back(static_cast<int>(i));
    p.target.push_back(idx[i]);
    p.d2.push_back(d2[i]);
  }
  return p;
}

void move_points(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                 const Eigen::Isometry3d& t, std::vector<Eigen::Vector3f>* moved,
                 std::vector<Eigen::Vector3f>* moved_normals) {
  const Eigen::Matrix3f r = t.linear().cast<float>();
  const Eigen::Vector3f tr = t.translation().cast<float>();
  moved->resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) (*moved)[i] = r * points[i] + tr;
  moved_normals->resize(normals.size());
  for (size_t i = 0; i < normals.size(); ++i) (*moved_normals)[i] = r * normals[i];
}

RefineResult summarise(const Pairing& p, const std::vector<Eigen::Vector3f>& moved,
                       const std::vector<Eigen::Vector3f>& target_points,
                       const std::vector<Eigen::Vector3f>& target_normals, size_t source_count) {
  RefineResult r;
  r.pairs = static_cast<int>(p.source.size());
  r.fitness = source_count ? static_cast<double>(p.source.size()) / static_cast<double>(source_count) : 0.0;
  double sse = 0;
  for (double d : p.d2) sse += d;
  r.rmse = p.d2.empty() ? 0.0 : std::sqrt(sse / static_cast<double>(p.d2.size()));
  if (!target_normals.empty() && !p.source.empty()) {
    double plane_sse = 0;
    for (size_t k = 0; k < p.source.size(); ++k) {
      const double d = static_cast<double>(
          (moved[p.source[k]] - target_points[p.target[k]]).dot(target_normals[p.target[k]]));
      plane_sse += d * d;
    }
    r.plane_rmse = std::sqrt(plane_sse / static_cast<double>(p.source.size()));
  }
  return r;
}

}  // namespace

RefineResult evaluate_alignment(const std::vector<Eigen::Vector3f>& source_points,
                                const std::vector<Eigen::Vector3f>& source_normals,
                                const std::vector<Eigen::Vector3f>& target_points,
                                const std::vector<Eigen::Vector3f>& target_normals, const KdTree& target_tree,
                                const Eigen::Isometry3d& transform, double max_distance,
                                double normal_angle_deg, int threads) {
  std::vector<Eigen::Vector3f> moved, moved_normals;
  move_points(source_points, source_normals, transform, &moved, &moved_normals);
  RefineResult r = summarise(
      pair_points(moved, moved_normals, target_normals, target_tree, max_distance, normal_angle_deg, threads),
      moved, target_points, target_normals, source_points.size());
  r.transform = transform;
  return r;
}

RefineResult refine_icp(const std::vector<Eigen::Vector3f>& source_points,
                        const std::vector<Eigen::Vector3f>& source_normals,
                        const std::vector<Eigen::Vector3f>& target_points,
                        const std::vector<Eigen::Vector3f>& target_normals, const KdTree& target_tree,
                        const Eigen::Isometry3d& initial, const RefineOptions& options, int threads) {
  Eigen::Isometry3d t = initial;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& q : source_points) centroid += q.cast<double>();
  if (!source_points.empty()) centroid /= static_cast<double>(source_points.size());
  const double final_d = options.max_correspondence_distance;
  const double start_d = std::max(options.initial_distance, final_d);
  const int shrink_steps = std::max(1, (2 * options.iterations) / 3);
  const double shrink = std::pow(final_d / start_d, 1.0 / shrink_steps);
  std::vector<Eigen::Vector3f> moved, moved_normals;
  const bool with_normals = !source_normals.empty() && source_normals.size() == source_points.size();
  const icp::Metric metric = with_normals ? options.metric : icp::Metric::kPointToPlane;
  RefineResult result;
  int it = 0;
  for (; it < options.iterations; ++it) {
    const double d = std::max(final_d, start_d * std::pow(shrink, it));
    move_points(source_points, source_normals, t, &moved, &moved_normals);
    const Pairing p =
        pair_points(moved, moved_normals, target_normals, target_tree, d, options.normal_angle_deg, threads);
    if (p.source.size() < 6) break;
    // One Gauss-Newton step of the metric's factor about the moved source's centroid.
    const Eigen::Vector3d c = t * centroid;
    icp::NormalEquations6 equations;
    const Eigen::Vector3d none = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < p.source.size(); ++k) {
      const Eigen::Vector3d ps = moved[p.source[k]].cast<double>();
      const Eigen::Vector3d q = target_points[p.target[k]].cast<double>();
      const Eigen::Vector3d n = target_normals[p.target[k]].cast<double>();
      if (metric == icp::Metric::kSymmetric) {
        const Eigen::Vector3d np = moved_normals[p.source[k]].cast<double>();
        const double r = icp::SymmetricFactor::residual<double>(ps - q, np, n);
        if (std::isfinite(r)) equations.add(icp::SymmetricFactor::linearize(ps - c, q - c, np, n), r, 1.0);
      } else if (metric == icp::Metric::kGeneralized) {
        Eigen::Matrix3d l;
        if (!icp::GeneralizedFactor::whitening(moved_normals[p.source[k]].cast<double>(), n, &l)) continue;
        icp::GeneralizedFactor::add_rows(&equations, ps - c, q - c, l, 1.0);
      } else {
        equations.add(icp::PointToPlaneFactor::linearize(ps - c, q - c, none, n),
                      icp::PointToPlaneFactor::residual<double>(ps - q, none, n), 1.0);
      }
    }
    Vector6d x = icp::solve_normal_equations(equations);
    if (!x.allFinite()) break;
    // Trust region: the linearisation holds for small steps only; far from the answer an
    // unclamped step overshoots and loses every pair.
    x *= std::min({1.0, kMaxStepAngle / std::max(x.head<3>().norm(), 1e-300),
                   d / std::max(x.tail<3>().norm(), 1e-300)});
    const Eigen::Isometry3d step = icp::about(icp::step_motion(metric, x), c);
    t = step * t;
    // Largest displacement of a point of the source's extent under the step.
    if (options.convergence_distance > 0 && d <= final_d) {
      double reach = 0;
      for (int idx : p.source) reach = std::max(reach, (moved[idx].cast<double>() - c).norm());
      if (x.head<3>().norm() * reach + x.tail<3>().norm() < options.convergence_distance) {
        ++it;
        break;
      }
    }
  }
  result = evaluate_alignment(source_points, source_normals, target_points, target_normals, target_tree, t,
                              final_d, options.normal_angle_deg, threads);
  result.iterations = it;
  return result;
}

}  // namespace s2m::align
