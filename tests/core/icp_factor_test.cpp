// Tests of the shared ICP factors: Jacobian rows against finite differences, the symmetric
// direction's sign rule, and Gauss-Newton steps that recover a known rigid motion.
#include "pipeline/core/icp_factor.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace s2m::icp {
namespace {

Eigen::Vector3d random_unit(std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  return Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
}

// A reference point c, a source point p around it and its partner q nearby.
struct Sample {
  Eigen::Vector3d c, p, q;
};

Sample random_sample(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  Sample s;
  s.c = Eigen::Vector3d(u(rng), u(rng), u(rng));
  s.p = s.c + Eigen::Vector3d(u(rng), u(rng), u(rng));
  s.q = s.p + 0.1 * Eigen::Vector3d(u(rng), u(rng), u(rng));
  return s;
}

// Each entry of `row` against the central difference of `offset` (a function of the 6-vector).
template <class Offset>
void expect_row_is_the_derivative(const Vector6d& row, const Offset& offset, int trial) {
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    Vector6d x = Vector6d::Zero();
    x[k] = h;
    EXPECT_NEAR(row[k], (offset(x) - offset(-x)) / (2 * h), 1e-7) << "trial " << trial << ", parameter " << k;
  }
}

// The point-to-plane row is d/d(w, t) of n_q . (R(w) (p - c) + c + t - q) at zero motion.
TEST(IcpFactor, PointToPlaneRowMatchesFiniteDifferences) {
  std::mt19937 rng(3);
  const Eigen::Vector3d none = Eigen::Vector3d::Zero();
  for (int trial = 0; trial < 20; ++trial) {
    const Sample s = random_sample(rng);
    const Eigen::Vector3d nq = random_unit(rng);
    expect_row_is_the_derivative(
        PointToPlaneFactor::linearize(s.p - s.c, s.q - s.c, none, nq),
        [&](const Vector6d& x) {
          return PointToPlaneFactor::residual<double>(about(PointToPlaneFactor::motion(x), s.c) * s.p - s.q,
                                                      none, nq);
        },
        trial);
  }
}

// Rusinkiewicz's symmetric row: the source turns by +w and the target by -w about c, the
// translation moves the source, and the offset is read along the fixed normal direction.
TEST(IcpFactor, SymmetricRowMatchesFiniteDifferencesOfTheHalfTurns) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    const Sample s = random_sample(rng);
    const Eigen::Vector3d np = random_unit(rng), nq = random_unit(rng);
    const Eigen::Vector3d n = SymmetricFactor::direction(np, nq).normalized();
    expect_row_is_the_derivative(
        SymmetricFactor::linearize(s.p - s.c, s.q - s.c, np, nq),
        [&](const Vector6d& x) {
          const Eigen::Matrix3d r = rotation_from_vector(x.head<3>());
          return n.dot(r * (s.p - s.c) + x.tail<3>() - r.transpose() * (s.q - s.c));
        },
        trial);
  }
}

TEST(IcpFactor, SymmetricDirectionIgnoresTheSourceNormalsSign) {
  const Eigen::Vector3d d(0.3, -0.2, 0.5);
  const Eigen::Vector3d np = Eigen::Vector3d(0.1, 0.2, 1.0).normalized(), nq(0, 0, 1);
  EXPECT_DOUBLE_EQ(SymmetricFactor::residual<double>(d, np, nq),
                   SymmetricFactor::residual<double>(d, -np, nq));
  // Equal normals: the symmetric offset is the point-to-plane one.
  EXPECT_DOUBLE_EQ(SymmetricFactor::residual<double>(d, nq, nq),
                   PointToPlaneFactor::residual<double>(d, Eigen::Vector3d::Zero(), nq));
  EXPECT_DOUBLE_EQ(residual(Metric::kPointToPoint, d, np, nq), d.norm());
  EXPECT_TRUE(
      std::isnan(SymmetricFactor::residual<double>(d, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero())));
}

// Points on three faces of a box corner, moved by a known motion: Gauss-Newton steps of either
// plane factor, each summed about the moved source's centroid, bring the source back exactly.
TEST(IcpFactor, GaussNewtonStepsRecoverAKnownMotion) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> q, nq;
  for (int i = 0; i < 300; ++i) {
    const int face = i % 3;
    Eigen::Vector3d pt(u(rng), u(rng), u(rng));
    pt[face] = 0;
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    n[face] = 1;
    q.push_back(pt + Eigen::Vector3d(100, -50, 20));  // far from the origin: the centroid matters
    nq.push_back(n);
  }
  Eigen::Isometry3d truth = Eigen::Isometry3d::Identity();
  truth.linear() = Eigen::AngleAxisd(0.05, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  truth.translation() = Eigen::Vector3d(0.02, -0.03, 0.01);
  for (Metric metric : {Metric::kPointToPlane, Metric::kSymmetric}) {
    // Source = truth^-1 applied to the target; the same indices correspond.
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    for (int it = 0; it < 10; ++it) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      std::vector<Eigen::Vector3d> moved;
      for (const Eigen::Vector3d& t : q) moved.push_back(pose * (truth.inverse() * t));
      for (const Eigen::Vector3d& m : moved) c += m;
      c /= static_cast<double>(moved.size());
      NormalEquations6 eq;
      for (size_t i = 0; i < q.size(); ++i) {
        const Eigen::Vector3d np = pose.linear() * (truth.inverse().linear() * nq[i]);
        eq.add(linearize(metric, moved[i] - c, q[i] - c, np, nq[i]),
               residual(metric, moved[i] - q[i], np, nq[i]), 1.0);
      }
      pose = about(step_motion(metric, solve_normal_equations(eq)), c) * pose;
    }
    const Eigen::Isometry3d error = pose * truth.inverse();
    EXPECT_LT(Eigen::AngleAxisd(error.linear()).angle(), 1e-9) << static_cast<int>(metric);
    EXPECT_LT(error.translation().norm(), 1e-9) << static_cast<int>(metric);
  }
}

}  // namespace
}  // namespace s2m::icp
