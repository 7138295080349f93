// Degeneracy of a refined pair: per-block Schur complements of the point-to-plane information,
// normalised by the point-to-point information, and their weak eigen-directions.
#include "stages/pairwise_icp/degeneracy.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>

namespace s2m::icp {

namespace {

using Matrix3 = Eigen::Matrix3d;
using Vector3 = Eigen::Vector3d;

// The marginal (Schur) blocks let the other block hide a motion, but charge the hiding motion
// this share of its own point displacement. Without a charge, a motion the fit barely sees would
// hide anything at a huge amplitude: in a round pipe a roll about an axis a hair off the pipe's
// is "a roll plus a sideways translation", and the sideways translation would count as free.
constexpr double kHidingCost = 0.01;

Matrix3 cross_matrix(const Vector3& v) {
  Matrix3 m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// (m + kHidingCost I)^-1 for a symmetric positive semi-definite whitened block.
Matrix3 charged_inverse(const Matrix3& m) {
  return (0.5 * (m + m.transpose()) + kHidingCost * Matrix3::Identity()).inverse();
}

// Canonical sign of a direction: its largest component positive (eigenvectors have no sign).
Vector3 canonical(Vector3 v) {
  int k = 0;
  v.cwiseAbs().maxCoeff(&k);
  return v(k) < 0 ? Vector3(-v) : v;
}

}  // namespace

PairConstraint analyse_constraint(const Matrix6d& plane_information, const Matrix6d& point_information,
                                  double degeneracy_ratio) {
  PairConstraint out;
  const double n = point_information(3, 3);  // G^T G's translation block is N x I
  if (!(n >= 3) || !plane_information.allFinite() || !point_information.allFinite() ||
      !(plane_information.diagonal().maxCoeff() > 0))
    return out;
  // Move the rotation origin to the centroid c: with t_origin = t_c + c x w, a motion (w, t_c)
  // is K (w, t_c), K = [[I, 0], [[c]x, I]], and an information matrix I becomes K^T I K.
  const Matrix3 sum_cross = point_information.topRightCorner<3, 3>();  // sum [q]x = [sum q]x
  const Vector3 c = Vector3(sum_cross(2, 1), sum_cross(0, 2), sum_cross(1, 0)) / n;
  Matrix6d k = Matrix6d::Identity();
  k.bottomLeftCorner<3, 3>() = cross_matrix(c);
  const Matrix6d a = k.transpose() * plane_information * k;
  const Matrix6d p = k.transpose() * point_information * k;
  // About the centroid P = diag(P_rr, N I); whiten A by it: B = D A D, D = diag(P_rr^-1/2, N^-1/2).
  const Eigen::SelfAdjointEigenSolver<Matrix3> prr(
      0.5 * (p.topLeftCorner<3, 3>() + p.topLeftCorner<3, 3>().transpose()));
  const double prr_floor = std::max(prr.eigenvalues()(2), 0.0) * 1e-12;  // collinear points: no roll lever
  Vector3 inv_sqrt;
  for (int i = 0; i < 3; ++i) inv_sqrt(i) = 1.0 / std::sqrt(std::max(prr.eigenvalues()(i), prr_floor));
  if (!inv_sqrt.allFinite()) return out;
  Matrix6d d = Matrix6d::Zero();
  d.topLeftCorner<3, 3>() = prr.eigenvectors() * inv_sqrt.asDiagonal() * prr.eigenvectors().transpose();
  d.bottomRightCorner<3, 3>() = Matrix3::Identity() / std::sqrt(n);
  Matrix6d b = d * a * d;
  b = 0.5 * (b + b.transpose());
  const Matrix3 brr = b.topLeftCorner<3, 3>(), btt = b.bottomRightCorner<3, 3>();
  const Matrix3 brt = b.topRightCorner<3, 3>(), btr = b.bottomLeftCorner<3, 3>();
  // Marginal (Schur) blocks: what a motion of one block shows after the other block has done its
  // best to hide it (at kHidingCost). A translation that a rotation can imitate is then not
  // counted as constrained by both.
  const Matrix3 rr_inv = charged_inverse(brr), tt_inv = charged_inverse(btt);
  const Matrix3 st = btt - btr * rr_inv * brt;
  const Matrix3 sr = brr - brt * tt_inv * btr;
  const Eigen::SelfAdjointEigenSolver<Matrix3> et(0.5 * (st + st.transpose()));
  const Eigen::SelfAdjointEigenSolver<Matrix3> er(0.5 * (sr + sr.transpose()));
  out.assessed = true;
  out.centre = c;
  out.translation_ratio = std::max(et.eigenvalues()(0), 0.0);
  out.rotation_ratio = std::max(er.eigenvalues()(0), 0.0);
  // Whitened directions back to the target frame: translations are unchanged (D_tt is a scalar),
  // rotation axes are D_rr y. A whitened motion e is the motion D e about c, K D e about the origin.
  const auto to_origin = [&](const Vector6d& e) {
    Vector6d m = k * (d * e);
    return Vector6d(m / m.norm());
  };
  out.translation_weakest = canonical(et.eigenvectors().col(0));
  out.rotation_weakest = canonical((d.topLeftCorner<3, 3>() * er.eigenvectors().col(0)).normalized());
  for (int i = 0; i < 3; ++i) {
    const double share = std::max(et.eigenvalues()(i), 0.0);
    if (!(share < degeneracy_ratio)) break;
    WeakDirection w;
    w.kind = "translation";
    const Vector3 y = canonical(et.eigenvectors().col(i));
    w.direction = y;
    w.ratio = share;
    Vector6d e;
    e << -rr_inv * brt * y, y;  // the slide with its compensating rotation
    w.motion = to_origin(e);
    out.weak.push_back(w);
  }
  for (int i = 0; i < 3; ++i) {
    const double share = std::max(er.eigenvalues()(i), 0.0);
    if (!(share < degeneracy_ratio)) break;
    WeakDirection w;
    w.kind = "rotation";
    const Vector3 z = er.eigenvectors().col(i);
    const Vector3 axis = d.topLeftCorner<3, 3>() * z;
    const double flip = canonical(axis).dot(axis) < 0 ? -1.0 : 1.0;
    w.direction = flip * axis.normalized();
    w.ratio = share;
    Vector6d e;
    e << flip * z, -tt_inv * btr * (flip * z);
    w.motion = to_origin(e);
    out.weak.push_back(w);
  }
  out.degenerate = !out.weak.empty();
  return out;
}

std::string describe(const WeakDirection& w) {
  const auto r = [](double x) { return std::round(x * 100.0) / 100.0 + 0.0; };  // no "-0.00"
  char buf[96];
  std::snprintf(buf, sizeof buf, "%s %s [%.2f %.2f %.2f]", w.kind.c_str(),
                w.kind == "rotation" ? "about" : "along", r(w.direction.x()), r(w.direction.y()),
                r(w.direction.z()));
  return buf;
}

}  // namespace s2m::icp
