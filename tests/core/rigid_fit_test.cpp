// Tests of the closed-form rigid fits (SVD, Horn), the 6x6 solve and the robust kernels.
#include "pipeline/core/rigid_fit.h"

#include <gtest/gtest.h>

#include <random>

#include "pipeline/core/math.h"
#include "pipeline/core/robust_kernel.h"

namespace s2m::icp {
namespace {

Eigen::Isometry3d motion(double angle, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  m.translation() = t;
  return m;
}

// Largest entry difference of the 3x4 parts.
double difference(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.matrix().topRows<3>() - b.matrix().topRows<3>()).cwiseAbs().maxCoeff();
}

struct Correspondences {
  std::vector<Eigen::Vector3d> p, q;
};

// p_i drawn by `draw`, q_i = truth * p_i + noise.
template <class Draw>
Correspondences make_pairs(int n, const Eigen::Isometry3d& truth, double noise, unsigned seed, Draw draw) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Correspondences c;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p = draw(rng);
    c.p.push_back(p);
    c.q.push_back(truth * p + noise * Eigen::Vector3d(g(rng), g(rng), g(rng)));
  }
  return c;
}

TEST(RigidFit, ExactCorrespondencesRecoverTheMotion) {
  const Eigen::Isometry3d truth = motion(1.1, {0.3, -0.5, 0.8}, {2.0, -1.0, 0.5});
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const auto c =
      make_pairs(50, truth, 0.0, 7, [&](std::mt19937& r) { return Eigen::Vector3d(u(r), u(r), u(r)); });
  EXPECT_LT(difference(fit_rigid_svd(c.p, c.q), truth), 1e-12);
  EXPECT_LT(difference(fit_rigid_horn(c.p, c.q), truth), 1e-12);
}

// SVD and Horn solve the same least-squares problem; they must agree on noisy, general,
// nearly collinear and planar sets, and never return a reflection.
struct SetCase {
  const char* name;
  double spread_y;  // extent of the points across the x axis...
  double spread_z;  // ...and off the xy plane
  double noise;
};

class SvdHornAgree : public ::testing::TestWithParam<SetCase> {};

TEST_P(SvdHornAgree, OnRandomSets) {
  const SetCase& sc = GetParam();
  for (unsigned seed = 1; seed <= 20; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0), angle(0.0, 3.1);
    const Eigen::Vector3d axis(u(rng), u(rng), u(rng));
    const Eigen::Isometry3d truth = motion(angle(rng), axis, Eigen::Vector3d(u(rng), u(rng), u(rng)) * 5.0);
    std::uniform_real_distribution<double> w(0.1, 2.0);
    const auto c = make_pairs(40, truth, sc.noise, seed + 100, [&](std::mt19937& r) {
      return Eigen::Vector3d(u(r), sc.spread_y * u(r), sc.spread_z * u(r));
    });
    std::vector<double> weights;
    for (size_t i = 0; i < c.p.size(); ++i) weights.push_back(w(rng));
    for (const std::vector<double>& ws : {std::vector<double>{}, weights}) {
      const Eigen::Isometry3d a = fit_rigid_svd(c.p, c.q, ws);
      const Eigen::Isometry3d b = fit_rigid_horn(c.p, c.q, ws);
      EXPECT_LT(difference(a, b), 1e-9) << sc.name << " seed " << seed;
      EXPECT_NEAR(a.linear().determinant(), 1.0, 1e-12) << sc.name;
      EXPECT_NEAR(b.linear().determinant(), 1.0, 1e-12) << sc.name;
      EXPECT_LT((a.linear().transpose() * a.linear() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Sets, SvdHornAgree,
                         ::testing::Values(SetCase{"general", 1.0, 1.0, 0.05},
                                           SetCase{"nearly_collinear", 1e-3, 1e-3, 1e-5},
                                           SetCase{"planar_exact", 1.0, 0.0, 0.0},
                                           SetCase{"planar_noisy", 1.0, 0.0, 0.05},
                                           SetCase{"thin_slab", 1.0, 1e-3, 1e-4}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(RigidFit, MirroredPointsGiveARotationNotAReflection) {
  // q is p mirrored in the xy plane: the unconstrained optimum is that reflection (det -1). The
  // corners of a 2 x 1.4 x 0.6 box have H = diag(8, 3.92, -0.72), so the best rotation is the
  // identity (trace 11.2; a half turn about x gives only 4.8).
  std::vector<Eigen::Vector3d> p, q;
  for (double x : {-1.0, 1.0})
    for (double y : {-0.7, 0.7})
      for (double z : {-0.3, 0.3}) {
        p.emplace_back(x, y, z);
        q.emplace_back(x, y, -z);
      }
  const Eigen::Isometry3d a = fit_rigid_svd(p, q), b = fit_rigid_horn(p, q);
  EXPECT_NEAR(a.linear().determinant(), 1.0, 1e-12);
  EXPECT_NEAR(b.linear().determinant(), 1.0, 1e-12);
  EXPECT_LT(difference(a, b), 1e-9);
  EXPECT_LT(difference(a, Eigen::Isometry3d::Identity()), 1e-12);
}

TEST(RigidFit, ZeroWeightsEqualLeavingPointsOut) {
  const Eigen::Isometry3d truth = motion(0.4, {1, 1, 0}, {0.1, 0.2, 0.3});
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto c =
      make_pairs(30, truth, 0.02, 11, [&](std::mt19937& r) { return Eigen::Vector3d(u(r), u(r), u(r)); });
  std::vector<double> w(30, 1.0);
  Correspondences kept;
  for (int i = 0; i < 30; ++i) {
    if (i % 3 == 0) {
      w[i] = 0.0;
      c.q[i] += Eigen::Vector3d(5, -5, 5);  // a gross outlier, weighted out
    } else {
      kept.p.push_back(c.p[i]);
      kept.q.push_back(c.q[i]);
    }
  }
  EXPECT_LT(difference(fit_rigid_svd(c.p, c.q, w), fit_rigid_svd(kept.p, kept.q)), 1e-12);
}

TEST(RigidFit, MomentsMatchPointLists) {
  const Eigen::Isometry3d truth = motion(0.7, {0, 1, 1}, {1, 0, -1});
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const auto c =
      make_pairs(25, truth, 0.01, 5, [&](std::mt19937& r) { return Eigen::Vector3d(u(r), u(r), u(r)); });
  PairMoments a, b;
  for (size_t i = 0; i < c.p.size(); ++i) (i < 10 ? a : b).add(c.p[i], c.q[i], 1.0);
  a.merge(b);
  EXPECT_EQ(a.count, 25u);
  EXPECT_LT(difference(solve_svd(a), fit_rigid_svd(c.p, c.q)), 1e-12);
  EXPECT_LT(difference(solve_horn(a), fit_rigid_horn(c.p, c.q)), 1e-12);
  EXPECT_EQ(difference(solve_svd(PairMoments{}), Eigen::Isometry3d::Identity()), 0.0);
}

TEST(NormalEquations, SolvesALinearProblemExactly) {
  // Residuals r_i = J_i x0 + r0_i with r0 chosen so that x = x_true zeroes them: r0 = -J x_true.
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Vector6d x_true;
  x_true << 0.01, -0.02, 0.03, 0.1, -0.2, 0.05;
  NormalEquations6 e;
  for (int i = 0; i < 40; ++i) {
    Vector6d j;
    for (int k = 0; k < 6; ++k) j(k) = u(rng);
    e.add(j, -j.dot(x_true), 1.0 + 0.5 * u(rng));
  }
  int rank = 0;
  const Vector6d x = solve_normal_equations(e, 1e-10, &rank);
  EXPECT_EQ(rank, 6);
  EXPECT_LT((x - x_true).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(NormalEquations, LeavesUnconstrainedDirectionsAtZero) {
  // Point-to-plane on the plane z = 0: only z translation and rotations about x and y are fixed.
  NormalEquations6 e;
  const Eigen::Vector3d n(0, 0, 1);
  for (int i = -3; i <= 3; ++i) {
    for (int k = -3; k <= 3; ++k) {
      const Eigen::Vector3d p(i, k, 0.0);
      Vector6d j;
      j << p.cross(n), n;
      e.add(j, 0.5, 1.0);  // every point 0.5 above the plane
    }
  }
  int rank = 0;
  const Vector6d x = solve_normal_equations(e, 1e-10, &rank);
  EXPECT_EQ(rank, 3);
  Vector6d expected = Vector6d::Zero();
  expected(5) = -0.5;
  EXPECT_LT((x - expected).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Rotation, VectorAndAngleRoundTrip) {
  for (double angle : {1e-12, 1e-8, 1e-4, 0.3, 2.0, 3.1}) {
    const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized();
    const Eigen::Matrix3d r = rotation_from_vector(angle * axis);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
    EXPECT_NEAR(rotation_angle(r), angle, 1e-12 + 1e-12 * angle) << angle;
    EXPECT_LT((r - Eigen::AngleAxisd(angle, axis).toRotationMatrix()).norm(), 1e-14);
  }
}

TEST(RobustKernel, WeightsMatchHandValues) {
  EXPECT_DOUBLE_EQ(robust_weight(RobustKernel::kNone, 7.0, 1.0), 1.0);
  EXPECT_DOUBLE_EQ(robust_weight(RobustKernel::kHuber, 0.5, 1.0), 1.0);
  EXPECT_DOUBLE_EQ(robust_weight(RobustKernel::kHuber, -2.0, 1.0), 0.5);
  EXPECT_DOUBLE_EQ(robust_weight(RobustKernel::kCauchy, 1.0, 1.0), 0.5);
  EXPECT_DOUBLE_EQ(robust_weight(RobustKernel::kCauchy, 3.0, 1.0), 0.1);
  EXPECT_DOUBLE_EQ(robust_weight(RobustKernel::kTukey, 0.5, 1.0), 0.5625);
  EXPECT_DOUBLE_EQ(robust_weight(RobustKernel::kTukey, 1.5, 1.0), 0.0);
  EXPECT_DOUBLE_EQ(robust_weight(RobustKernel::kTukey, -1.0, 2.0), 0.5625);
}

}  // namespace
}  // namespace s2m::icp
