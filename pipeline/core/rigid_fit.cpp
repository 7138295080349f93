// Closed-form rigid fits: Arun/Umeyama SVD, Horn's quaternion and the 6x6 linear solve.
#include "pipeline/core/rigid_fit.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>

namespace s2m::icp {

Eigen::Matrix3d rotation_svd(const Eigen::Matrix3d& h) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d& u = svd.matrixU();
  const Eigen::Matrix3d& v = svd.matrixV();
  // The reflection fix: when V U^T is a reflection (noisy planar or collinear sets), flip the
  // direction of the smallest singular value, the one the data constrains least.
  Eigen::Vector3d d(1.0, 1.0, (v * u.transpose()).determinant() < 0 ? -1.0 : 1.0);
  return v * d.asDiagonal() * u.transpose();
}

Eigen::Matrix3d rotation_horn(const Eigen::Matrix3d& s) {
  // Horn (1987): with S = sum p q^T, q^T R p = x^T N x for the unit quaternion x = (w, x, y, z)
  // of R; the maximiser is N's dominant eigenvector.
  const double sxx = s(0, 0), sxy = s(0, 1), sxz = s(0, 2);
  const double syx = s(1, 0), syy = s(1, 1), syz = s(1, 2);
  const double szx = s(2, 0), szy = s(2, 1), szz = s(2, 2);
  Eigen::Matrix4d n;
  n << sxx + syy + szz, syz - szy, szx - sxz, sxy - syx,  //
      syz - szy, sxx - syy - szz, sxy + syx, szx + sxz,   //
      szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy,  //
      sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(n);
  const Eigen::Vector4d x = eig.eigenvectors().col(3);  // eigenvalues ascend
  Eigen::Quaterniond q(x(0), x(1), x(2), x(3));
  q.normalize();
  return q.toRotationMatrix();
}

namespace {

Eigen::Isometry3d assemble(const Eigen::Matrix3d& r, const Eigen::Vector3d& cp, const Eigen::Vector3d& cq) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = r;
  t.translation() = cq - r * cp;
  return t;
}

template <class RotationFn>
Eigen::Isometry3d fit_points(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& q,
                             const std::vector<double>& w, RotationFn rotation) {
  if (p.size() != q.size() || (!w.empty() && w.size() != p.size()))
    throw std::invalid_argument("rigid fit: point lists and weights differ in size");
  double wsum = 0;
  Eigen::Vector3d cp = Eigen::Vector3d::Zero(), cq = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < p.size(); ++i) {
    const double wi = w.empty() ? 1.0 : w[i];
    wsum += wi;
    cp += wi * p[i];
    cq += wi * q[i];
  }
  if (!(wsum > 0)) return Eigen::Isometry3d::Identity();
  cp /= wsum;
  cq /= wsum;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < p.size(); ++i) {
    const double wi = w.empty() ? 1.0 : w[i];
    h.noalias() += (wi * (p[i] - cp)) * (q[i] - cq).transpose();
  }
  return assemble(rotation(h), cp, cq);
}

}  // namespace

Eigen::Isometry3d solve_svd(const PairMoments& m) {
  if (!(m.weight > 0)) return Eigen::Isometry3d::Identity();
  return assemble(rotation_svd(m.cross_covariance()), m.centroid_p(), m.centroid_q());
}

Eigen::Isometry3d solve_horn(const PairMoments& m) {
  if (!(m.weight > 0)) return Eigen::Isometry3d::Identity();
  return assemble(rotation_horn(m.cross_covariance()), m.centroid_p(), m.centroid_q());
}

Eigen::Isometry3d fit_rigid_svd(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& q,
                                const std::vector<double>& weights) {
  return fit_points(p, q, weights, rotation_svd);
}

Eigen::Isometry3d fit_rigid_horn(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& q,
                                 const std::vector<double>& weights) {
  return fit_points(p, q, weights, rotation_horn);
}

Vector6d solve_normal_equations(const NormalEquations6& e, double relative_cutoff, int* rank) {
  Vector6d x = Vector6d::Zero();
  int solved = 0;
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(e.jtj);
  const double largest = eig.eigenvalues()(5);
  if (largest > 0) {
    for (int k = 0; k < 6; ++k) {
      const double lambda = eig.eigenvalues()(k);
      if (!(lambda > relative_cutoff * largest)) continue;
      const Vector6d v = eig.eigenvectors().col(k);
      x -= v * (v.dot(e.jtr) / lambda);
      ++solved;
    }
  }
  if (rank) *rank = solved;
  return x;
}

Eigen::Matrix3d rotation_from_vector(const Eigen::Vector3d& omega) {
  const double theta = omega.norm();
  // Quaternion (cos(θ/2), sin(θ/2) ω/θ); sin(θ/2)/θ tends to 1/2 - θ²/48 for tiny angles.
  const double half = 0.5 * theta;
  const double s = theta < 1e-6 ? 0.5 - theta * theta / 48.0 : std::sin(half) / theta;
  Eigen::Quaterniond q(std::cos(half), s * omega.x(), s * omega.y(), s * omega.z());
  q.normalize();
  return q.toRotationMatrix();
}

}  // namespace s2m::icp
