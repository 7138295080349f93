// Tests of the trajectories (spacing, height, heading, staying inside the scene) and of odometry
// (its increments' errors have the stated statistics; seeded; a random walk from the truth).
#include "tools/simulator/trajectory.h"

#include <gtest/gtest.h>

#include <cmath>

namespace s2m {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;

double angle_deg(const Eigen::Matrix3d& r) { return Eigen::AngleAxisd(r).angle() / kDeg; }

TEST(TrajectoryTest, CorridorFramesAreEvenlySpacedAlongTheCentreLine) {
  const CorridorParams corridor;
  const auto poses = corridor_trajectory(corridor, 20, 1.5, 1.0);
  ASSERT_EQ(poses.size(), 20u);
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_NEAR(poses[i].translation().y(), 0, 1e-12);
    EXPECT_NEAR(poses[i].translation().z(), 1.0, 1e-12);
    EXPECT_TRUE(poses[i].linear().isIdentity(1e-12));  // facing +x, z up
    EXPECT_GT(poses[i].translation().x(), 0);
    EXPECT_LT(poses[i].translation().x(), corridor.length);
    if (i > 0) {
      EXPECT_NEAR((poses[i].translation() - poses[i - 1].translation()).norm(), 1.5, 1e-12);
    }
  }
  EXPECT_THROW(corridor_trajectory(corridor, 40, 1.5), std::invalid_argument);  // past the end
  EXPECT_THROW(corridor_trajectory(corridor, 0), std::invalid_argument);
  EXPECT_THROW(corridor_trajectory(corridor, 5, 1.5, 3.0), std::invalid_argument);  // above the ceiling
}

TEST(TrajectoryTest, StreetFramesFollowTheRightLane) {
  const StreetParams street;
  const auto poses = street_trajectory(street, 30, 3.0, 1.8);
  ASSERT_EQ(poses.size(), 30u);
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_NEAR(poses[i].translation().y(), -street.road_width / 4, 1e-12);
    EXPECT_NEAR(poses[i].translation().z(), 1.8, 1e-12);
    EXPECT_LT(poses[i].translation().x(), street.length);
    if (i > 0) {
      EXPECT_NEAR((poses[i].translation() - poses[i - 1].translation()).norm(), 3.0, 1e-12);
    }
  }
  EXPECT_THROW(street_trajectory(street, 60, 2.0), std::invalid_argument);
}

TEST(TrajectoryTest, RoomFramesAreHandheldSmallStepsLookingAtTheFurniture) {
  const RoomParams room;
  const Eigen::Vector3d focus = room_focus(room);
  const auto poses = room_trajectory(room, 30, 0.05, 1.4, 3);
  ASSERT_EQ(poses.size(), 30u);
  for (size_t i = 0; i < poses.size(); ++i) {
    const Eigen::Vector3d t = poses[i].translation();
    EXPECT_NEAR(t.z(), 1.4, 1e-12);
    EXPECT_GT(t.x(), 0.3);
    EXPECT_LT(t.x(), room.length - 0.3);
    EXPECT_GT(t.y(), 0.25);
    EXPECT_LT(t.y(), room.width - 0.3);
    EXPECT_TRUE((poses[i].linear().transpose() * poses[i].linear()).isIdentity(1e-12));
    // Facing the table (the aim wobbles by at most 1.5 cm per axis, about 0.5 degrees at 2 m).
    const Eigen::Vector3d forward = poses[i].linear().col(0);
    EXPECT_LT(std::acos(std::min(1.0, forward.dot((focus - t).normalized()))) / kDeg, 1.0) << i;
    if (i > 0) {
      // A 5 cm arc of radius 2 m: chord 2 R sin(s / 2R), within 1e-6 of 5 cm.
      EXPECT_NEAR((t - poses[i - 1].translation()).norm(), 0.05, 1e-5) << i;
      const double turn = angle_deg(poses[i - 1].linear().transpose() * poses[i].linear());
      EXPECT_GT(turn, 0.1) << i;  // the view turns with the arc and the wobble ...
      EXPECT_LT(turn, 5.0) << i;  // ... but only a little
    }
  }
  // The wobble is seeded.
  const auto again = room_trajectory(room, 30, 0.05, 1.4, 3);
  const auto other = room_trajectory(room, 30, 0.05, 1.4, 4);
  EXPECT_TRUE(again[7].isApprox(poses[7], 0));
  EXPECT_FALSE(other[7].isApprox(poses[7], 1e-9));
  EXPECT_THROW(room_trajectory(room, 200, 0.05), std::invalid_argument);  // 10 m: no half circle holds it
}

TEST(TrajectoryTest, SceneTrajectoryUsesTheSceneDefaults) {
  const auto c = scene_trajectory(Scene::kCorridor, {}, {}, {}, 3);
  EXPECT_NEAR((c[1].translation() - c[0].translation()).norm(), 1.5, 1e-12);
  EXPECT_NEAR(c[0].translation().z(), 1.0, 1e-12);
  const auto s = scene_trajectory(Scene::kStreet, {}, {}, {}, 3, 2.5, 2.0);
  EXPECT_NEAR((s[1].translation() - s[0].translation()).norm(), 2.5, 1e-12);
  EXPECT_NEAR(s[0].translation().z(), 2.0, 1e-12);
  const auto r = scene_trajectory(Scene::kRoom, {}, {}, {}, 3);
  EXPECT_NEAR((r[1].translation() - r[0].translation()).norm(), 0.05, 1e-5);
}

TEST(TrajectoryTest, CameraPosesLookAlongTheBodyForward) {
  Eigen::Isometry3d body = Eigen::Isometry3d::Identity();
  body.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, -0.1, 1).normalized()).toRotationMatrix();
  body.translation() = Eigen::Vector3d(1, 2, 3);
  const Eigen::Isometry3d cam = camera_poses({body})[0];
  EXPECT_TRUE(cam.translation().isApprox(body.translation()));
  EXPECT_TRUE((cam.linear() * -Eigen::Vector3d::UnitZ()).isApprox(body.linear().col(0)));  // looks along x
  EXPECT_TRUE((cam.linear() * Eigen::Vector3d::UnitX()).isApprox(-body.linear().col(1)));  // right = -y
  EXPECT_TRUE((cam.linear() * Eigen::Vector3d::UnitY()).isApprox(body.linear().col(2)));   // up = z
  EXPECT_NEAR(cam.linear().determinant(), 1, 1e-12);
}

// A curving path of n poses, 1 m apart, turning 2 degrees a frame.
std::vector<Eigen::Isometry3d> curve(int n) {
  std::vector<Eigen::Isometry3d> poses;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
  step.linear() = Eigen::AngleAxisd(2 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  step.translation() = Eigen::Vector3d(1, 0, 0);
  for (int i = 0; i < n; ++i) {
    poses.push_back(pose);
    pose = pose * step;
  }
  return poses;
}

TEST(TrajectoryTest, OdometryIncrementErrorsHaveTheStatedStatistics) {
  const auto truth = curve(4001);
  OdometryNoise noise;  // 2 cm and 1 degree per component and frame
  noise.seed = 5;
  const auto odo = odometry_poses(truth, noise);
  ASSERT_EQ(odo.size(), truth.size());
  EXPECT_TRUE(odo[0].isApprox(truth[0], 0));
  Eigen::Vector3d sum_t = Eigen::Vector3d::Zero(), sq_t = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum_w = Eigen::Vector3d::Zero(), sq_w = Eigen::Vector3d::Zero();
  const int n = static_cast<int>(truth.size()) - 1;
  for (int i = 1; i <= n; ++i) {
    // The error of the reported increment against the true one.
    const Eigen::Isometry3d error =
        (truth[i - 1].inverse() * truth[i]).inverse() * (odo[i - 1].inverse() * odo[i]);
    const Eigen::AngleAxisd aa(error.linear());
    const Eigen::Vector3d w = aa.angle() * aa.axis();
    sum_t += error.translation();
    sq_t += error.translation().cwiseAbs2();
    sum_w += w;
    sq_w += w.cwiseAbs2();
  }
  for (int k = 0; k < 3; ++k) {
    // Std error of a std estimate over 4000 samples: 1.1 %.
    EXPECT_NEAR(std::sqrt(sq_t[k] / n), 0.02, 0.02 * 0.05) << k;
    EXPECT_NEAR(std::sqrt(sq_w[k] / n) / kDeg, 1.0, 0.05) << k;
    EXPECT_LT(std::abs(sum_t[k] / n), 0.02 * 0.05) << k;
    EXPECT_LT(std::abs(sum_w[k] / n) / kDeg, 0.05) << k;
  }
  // A random walk: the pose error grows with the distance travelled.
  const double early = (odo[10].translation() - truth[10].translation()).norm();
  const double late = (odo[4000].translation() - truth[4000].translation()).norm();
  EXPECT_GT(late, early);
}

TEST(TrajectoryTest, OdometryIsSeededAndKeepsEarlierFrames) {
  const auto truth = curve(30);
  OdometryNoise noise;
  const auto a = odometry_poses(truth, noise);
  const auto prefix =
      odometry_poses(std::vector<Eigen::Isometry3d>(truth.begin(), truth.begin() + 12), noise);
  for (size_t i = 0; i < prefix.size(); ++i) EXPECT_TRUE(prefix[i].isApprox(a[i], 0)) << i;
  noise.seed = 2;
  EXPECT_FALSE(odometry_poses(truth, noise)[5].isApprox(a[5], 1e-9));
  noise.translation_sigma = 0;
  noise.rotation_sigma_deg = 0;
  const auto exact = odometry_poses(truth, noise);
  for (size_t i = 0; i < truth.size(); ++i) EXPECT_TRUE(exact[i].isApprox(truth[i], 1e-12)) << i;
  noise.translation_sigma = -1;
  EXPECT_THROW(odometry_poses(truth, noise), std::invalid_argument);
}

}  // namespace
}  // namespace s2m
