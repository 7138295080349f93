// intrinsic_frame: a hand-built set whose frame is known exactly, equivariance under rigid
// motions (the property the voxel grids rely on), handedness, and the degenerate sizes.
#include "pipeline/core/intrinsic_frame.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

namespace s2m {
namespace {

// A factorial design: every combination of the x, y and z values around `centre`. Each list sums
// to zero, so the coordinates are uncorrelated and centred; the variances are 3.005, 0.751 and
// 0.0625 (x > y > z), and the x and y lists have their long tail on the positive side.
std::vector<Eigen::Vector3f> factorial(const Eigen::Vector3d& centre) {
  const double xs[] = {-1.1, -1.0, -0.9, 3.0}, ys[] = {-0.55, -0.5, -0.45, 1.5}, zs[] = {-0.25, 0.25};
  std::vector<Eigen::Vector3f> points;
  for (double z : zs)
    for (double y : ys)
      for (double x : xs) points.push_back((centre + Eigen::Vector3d(x, y, z)).cast<float>());
  return points;
}

TEST(IntrinsicFrame, FactorialSetHasTheIdentityAxesAtItsCentre) {
  const Eigen::Vector3d centre(10, 20, 30);
  const IntrinsicFrame f = intrinsic_frame(factorial(centre));
  EXPECT_LT((f.origin - centre).norm(), 1e-5);
  EXPECT_LT((f.axes - Eigen::Matrix3d::Identity()).norm(), 1e-6) << f.axes;
}

TEST(IntrinsicFrame, MovesWithThePoints) {
  const std::vector<Eigen::Vector3f> points = factorial(Eigen::Vector3d(0.3, -0.2, 0.1));
  const IntrinsicFrame before = intrinsic_frame(points);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
    const Eigen::Vector3d t(5 * g(rng), 5 * g(rng), 5 * g(rng));
    std::vector<Eigen::Vector3f> moved;
    for (const auto& p : points) moved.push_back((q * p.cast<double>() + t).cast<float>());
    const IntrinsicFrame after = intrinsic_frame(moved);
    EXPECT_LT((after.origin - (q * before.origin + t)).norm(), 1e-5) << trial;
    // The axes turn with the points: no column flips sign, whatever the rotation.
    EXPECT_LT((after.axes - q.toRotationMatrix() * before.axes).norm(), 1e-5) << trial;
    // The same point has the same local coordinates.
    EXPECT_LT((after.local(moved[5].cast<double>()) - before.local(points[5].cast<double>())).norm(), 1e-5);
  }
}

TEST(IntrinsicFrame, AxesAreARightHandedOrthonormalFrameInDescendingSpread) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Eigen::Vector3f> points;
  const Eigen::Matrix3d shape = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix() *
                                Eigen::Vector3d(3, 2, 1).asDiagonal();
  for (int i = 0; i < 2000; ++i) points.push_back((shape * Eigen::Vector3d(g(rng), g(rng), g(rng))).cast<float>());
  const IntrinsicFrame f = intrinsic_frame(points);
  EXPECT_LT((f.axes.transpose() * f.axes - Eigen::Matrix3d::Identity()).norm(), 1e-9);
  EXPECT_NEAR(f.axes.determinant(), 1.0, 1e-9);
  double spread[3] = {0, 0, 0};
  for (const auto& p : points) {
    const Eigen::Vector3d c = f.local(p.cast<double>());
    for (int k = 0; k < 3; ++k) spread[k] += c[k] * c[k];
  }
  EXPECT_GT(spread[0], spread[1]);
  EXPECT_GT(spread[1], spread[2]);
  // The first axis is the long axis of `shape` (its first column), up to sign.
  EXPECT_GT(std::abs(f.axes.col(0).dot(shape.col(0).normalized())), 0.99);
}

TEST(IntrinsicFrame, FewerThanThreePointsGiveTheCentroidAndIdentityAxes) {
  const IntrinsicFrame none = intrinsic_frame({});
  EXPECT_EQ(none.origin, Eigen::Vector3d::Zero());
  const IntrinsicFrame two = intrinsic_frame({Eigen::Vector3f(1, 2, 3), Eigen::Vector3f(3, 2, 1)});
  EXPECT_LT((two.origin - Eigen::Vector3d(2, 2, 2)).norm(), 1e-12);
  EXPECT_EQ(two.axes, Eigen::Matrix3d::Identity());
}

}  // namespace
}  // namespace s2m
