// The ICP core shared by pairwise ICP, the initial alignment's polish and multiview ICP: one factor
// per error metric (a correspondence's residual and its Jacobian row) and the one Gauss-Newton step
// that turns the summed rows into a rigid motion. Motions are taken about a reference point c (the
// moved source's centroid), x -> R(w) (x - c) + c + t, so that rotation and translation stay
// decoupled however far the scans lie from the origin.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <limits>

#include "pipeline/core/math.h"
#include "pipeline/core/rigid_fit.h"

namespace s2m::icp {

enum class Metric {
  kPointToPoint,  // sum |T p - q|^2, closed form per iteration (needs no normals)
  kPointToPlane,  // sum (n_q . (T p - q))^2, linearised (needs target normals)
  kSymmetric,     // sum ((T p - q) . (n_p + n_q))^2, Rusinkiewicz 2019 (needs both clouds' normals)
  kGeneralized,   // sum d^T (C_q + R C_p R^T)^-1 d, Segal et al. 2009 plane-to-plane (needs both clouds'
                  // normals)
  kNdt,           // sum d^T M d to the nearest target voxel's mean, M its scaled inverse covariance
                  // (Biber & Strasser 2003; the voxels are built by icp.cpp)
};

template <class T>
using Vec3 = Eigen::Matrix<T, 3, 1>;

// Residuals take d = T p - q (moved source point minus its target partner), the moved source
// point's normal np and the target normal nq; templated so that Ceres cost functions use them.
// Rows are d residual / d (w, t) at zero motion, with p and q relative to c.

// The offset along the target's normal.
struct PointToPlaneFactor {
  template <class T>
  static T residual(const Vec3<T>& d, const Vec3<T>& /*np*/, const Vec3<T>& nq) {
    return nq.dot(d);
  }
  static Vector6d linearize(const Eigen::Vector3d& p, const Eigen::Vector3d& /*q*/,
                            const Eigen::Vector3d& /*np*/, const Eigen::Vector3d& nq) {
    Vector6d row;
    row << p.cross(nq), nq;
    return row;
  }
  // The motion of a solved step x = (w, t) in coordinates centred at c.
  static Eigen::Isometry3d motion(const Vector6d& x) {
    Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
    m.linear() = rotation_from_vector(x.head<3>());
    m.translation() = x.tail<3>();
    return m;
  }
};

// The offset along the normalised sum of both normals, the source's flipped to agree with the
// target's (so the sum never cancels for unit normals).
struct SymmetricFactor {
  template <class T>
  static Vec3<T> direction(const Vec3<T>& np, const Vec3<T>& nq) {
    return (np.dot(nq) < T(0) ? Vec3<T>(-np) : np) + nq;
  }
  // NaN when the direction vanishes (zero normals).
  template <class T>
  static T residual(const Vec3<T>& d, const Vec3<T>& np, const Vec3<T>& nq) {
    const Vec3<T> n = direction(np, nq);
    const T length = n.norm();
    return length > T(0) ? n.dot(d) / length : T(std::numeric_limits<double>::quiet_NaN());
  }
  static Vector6d linearize(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& np,
                            const Eigen::Vector3d& nq) {
    const Eigen::Vector3d n = direction(np, nq).normalized();
    Vector6d row;
    row << (p + q).cross(n), n;
    return row;
  }
  // Rusinkiewicz: the solved rotation parameter is axis x tan(theta) and the motion is
  // R(theta) . translate(t cos theta) . R(theta): the source turns by 2 theta in all.
  static Eigen::Isometry3d motion(const Vector6d& x) {
    const double tan_theta = x.head<3>().norm();
    const double theta = std::atan(tan_theta);
    const Eigen::Matrix3d half =
        tan_theta > 0 ? rotation_from_vector(x.head<3>() * (theta / tan_theta)) : Eigen::Matrix3d::Identity();
    Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
    m.linear() = half * half;
    m.translation() = half * (x.tail<3>() * std::cos(theta));
    return m;
  }
};

// Generalized ICP (Segal, Haehnel & Thrun 2009) in its plane-to-plane form: each point is a thin
// disc in its tangent plane, covariance C = (n n^T + (I - n n^T) / eps) / 2 (Segal's
// diag(eps, 1, 1) in the normal's frame, scaled by 1 / (2 eps)), so that for two parallel normals
// the residual sqrt(d^T (C_p + C_q)^-1 d) is the point-to-plane distance up to O(eps). The pair's
// information M = (C_q + R C_p R^T)^-1 is held fixed within an iteration (Segal's linearisation);
// with M = L L^T the residual splits into the three rows l_k . d, each linearised like
// point_to_plane's with l_k in place of the normal.
struct GeneralizedFactor {
  static constexpr double kEpsilon = 1e-3;  // Segal et al.'s disc thickness

  // M for the moved source normal np and the target normal nq (unit). Zero for zero normals.
  template <class T>
  static Eigen::Matrix<T, 3, 3> information(const Vec3<T>& np, const Vec3<T>& nq) {
    using M3 = Eigen::Matrix<T, 3, 3>;
    const T in_plane = T(1.0 / kEpsilon);
    const M3 c = M3::Identity() * in_plane +
                 (T(0.5) - T(0.5) * in_plane) * (np * np.transpose() + nq * nq.transpose());
    return c.inverse();
  }
  template <class T>
  static T residual(const Vec3<T>& d, const Vec3<T>& np, const Vec3<T>& nq) {
    if (!(np.squaredNorm() > T(0)) || !(nq.squaredNorm() > T(0)))
      return T(std::numeric_limits<double>::quiet_NaN());
    const T q = d.dot(information(np, nq) * d);
    return q > T(0) ? T(std::sqrt(q)) : T(0);
  }
  // The whitening rows l_k (columns of L, M = L L^T); false when M is not positive definite.
  static bool whitening(const Eigen::Vector3d& np, const Eigen::Vector3d& nq, Eigen::Matrix3d* l) {
    if (!(np.squaredNorm() > 0) || !(nq.squaredNorm() > 0)) return false;
    const Eigen::LLT<Eigen::Matrix3d> llt(information(np, nq));
    if (llt.info() != Eigen::Success) return false;
    *l = llt.matrixL();
    return true;
  }
  // Adds a pair's three whitened rows (columns of l; p, q about the linearisation centre), each
  // linearised as point_to_plane's with the row in place of the normal. NDT's cells use it too.
  static void add_rows(NormalEquations6* equations, const Eigen::Vector3d& p, const Eigen::Vector3d& q,
                       const Eigen::Matrix3d& l, double w) {
    const Eigen::Vector3d d = p - q;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d row = l.col(k);
      equations->add(PointToPlaneFactor::linearize(p, q, row, row), row.dot(d), w);
    }
  }
};

// The metric's residual: |d| for point_to_point, else the factor's (NaN where it has none).
inline double residual(Metric metric, const Eigen::Vector3d& d, const Eigen::Vector3d& np,
                       const Eigen::Vector3d& nq) {
  switch (metric) {
    case Metric::kPointToPlane:
      return PointToPlaneFactor::residual(d, np, nq);
    case Metric::kSymmetric:
      return SymmetricFactor::residual(d, np, nq);
    case Metric::kGeneralized:
      return GeneralizedFactor::residual(d, np, nq);
    case Metric::kNdt:  // needs the voxel's distribution, which only icp.cpp holds
      break;
    case Metric::kPointToPoint:
      break;
  }
  return d.norm();
}

// The Jacobian row of a plane metric (point_to_plane, symmetric; generalized has three per
// correspondence, one per whitening row: PointToPlaneFactor::linearize with the row as normal).
inline Vector6d linearize(Metric metric, const Eigen::Vector3d& p, const Eigen::Vector3d& q,
                          const Eigen::Vector3d& np, const Eigen::Vector3d& nq) {
  return metric == Metric::kSymmetric ? SymmetricFactor::linearize(p, q, np, nq)
                                      : PointToPlaneFactor::linearize(p, q, np, nq);
}

// The plane metrics' solver: x = solve_normal_equations(summed rows), the Gauss-Newton step in
// which directions the rows do not constrain stay 0; this is its motion about c, in coordinates
// centred at c (callers may shrink x first, for a trust region).
inline Eigen::Isometry3d step_motion(Metric metric, const Vector6d& x) {
  return metric == Metric::kSymmetric ? SymmetricFactor::motion(x) : PointToPlaneFactor::motion(x);
}

// A motion given in coordinates centred at c, in the frame c lives in.
inline Eigen::Isometry3d about(const Eigen::Isometry3d& local, const Eigen::Vector3d& c) {
  return Eigen::Translation3d(c) * local * Eigen::Translation3d(-c);
}

}  // namespace s2m::icp
