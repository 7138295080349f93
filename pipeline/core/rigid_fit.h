// Closed-form rigid fits behind ICP: weighted point-to-point (Arun/Umeyama SVD with the reflection
// fix, Horn's unit quaternion) from accumulated moments, and the 6x6 normal equations of the
// linearised point-to-plane and symmetric metrics.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <vector>

#include "pipeline/core/math.h"

namespace s2m::icp {

// Weighted first and second moments of correspondences p_i -> q_i: everything a closed-form
// point-to-point fit needs, so that partial sums of chunks can be merged in a fixed order.
// Callers far from the origin should subtract a common reference point from p and q first
// (the cross-covariance is recovered as sum_pq - sum_p sum_q^T / weight, which cancels).
struct PairMoments {
  double weight = 0;                                 // sum of w_i
  Eigen::Vector3d sum_p = Eigen::Vector3d::Zero();   // sum of w_i p_i
  Eigen::Vector3d sum_q = Eigen::Vector3d::Zero();   // sum of w_i q_i
  Eigen::Matrix3d sum_pq = Eigen::Matrix3d::Zero();  // sum of w_i p_i q_i^T
  size_t count = 0;                                  // correspondences added

  void add(const Eigen::Vector3d& p, const Eigen::Vector3d& q, double w) {
    weight += w;
    sum_p += w * p;
    sum_q += w * q;
    sum_pq.noalias() += (w * p) * q.transpose();
    ++count;
  }
  void merge(const PairMoments& o) {
    weight += o.weight;
    sum_p += o.sum_p;
    sum_q += o.sum_q;
    sum_pq += o.sum_pq;
    count += o.count;
  }
  Eigen::Vector3d centroid_p() const { return sum_p / weight; }
  Eigen::Vector3d centroid_q() const { return sum_q / weight; }
  // Sum of w_i (p_i - p̄)(q_i - q̄)^T.
  Eigen::Matrix3d cross_covariance() const { return sum_pq - sum_p * sum_q.transpose() / weight; }
};

// The least-squares rotation for a cross-covariance H = sum w (p - p̄)(q - q̄)^T (q ≈ R p): the
// rotation maximising trace(R H). SVD: R = V diag(1, 1, det(V U^T)) U^T; never a
// reflection (det R = +1), also for planar or nearly collinear sets.
Eigen::Matrix3d rotation_svd(const Eigen::Matrix3d& cross_covariance);

// The same rotation by Horn's method: the eigenvector of the largest eigenvalue of the symmetric
// 4x4 matrix built from H is the unit quaternion of R.
Eigen::Matrix3d rotation_horn(const Eigen::Matrix3d& cross_covariance);

// Least-squares rigid transform T with q_i ≈ T p_i from moments; identity when weight <= 0.
Eigen::Isometry3d solve_svd(const PairMoments& moments);
Eigen::Isometry3d solve_horn(const PairMoments& moments);

// Convenience fits over point lists (weights empty = all 1). Two passes (centroids, then the
// cross-covariance about them) for accuracy. Throws std::invalid_argument on size mismatch.
Eigen::Isometry3d fit_rigid_svd(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& q,
                                const std::vector<double>& weights = {});
Eigen::Isometry3d fit_rigid_horn(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& q,
                                 const std::vector<double>& weights = {});

// Normal equations of a weighted linear least-squares problem min sum w_i (J_i x + r_i)^2 in a
// 6-vector x = (rotation, translation). Mergeable like PairMoments.
struct NormalEquations6 {
  Matrix6d jtj = Matrix6d::Zero();  // sum w J^T J
  Vector6d jtr = Vector6d::Zero();  // sum w J^T r
  double weight = 0;                // sum w
  size_t count = 0;

  void add(const Vector6d& j, double r, double w) {
    jtj.noalias() += (w * j) * j.transpose();
    jtr += (w * r) * j;
    weight += w;
    ++count;
  }
  void merge(const NormalEquations6& o) {
    jtj += o.jtj;
    jtr += o.jtr;
    weight += o.weight;
    count += o.count;
  }
};

// Minimiser x = -(J^T W J)^+ J^T W r, by eigen-decomposition: directions whose eigenvalue is below
// relative_cutoff x the largest are left at 0 (a plane cannot fix its in-plane sliding; the update
// then does not wander along it). `rank` (optional) receives the number of directions solved.
Vector6d solve_normal_equations(const NormalEquations6& equations, double relative_cutoff = 1e-10,
                                int* rank = nullptr);

// Rotation of a rotation vector (axis * angle in radians), exact for any angle.
Eigen::Matrix3d rotation_from_vector(const Eigen::Vector3d& omega);

}  // namespace s2m::icp
