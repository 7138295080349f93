// Tests of the virtual depth camera against a wall at known distance: exact depths and pixel
// positions, the depth-squared noise model at two distances, the working range, determinism.
#include "tools/simulator/depth_camera.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <string>

#include "tools/simulator/scenes.h"
#include "tools/simulator/trajectory.h"

namespace s2m {
namespace {

// A 200 m square wall whose front face is z = -d, seen by a camera at the origin (identity pose).
TriangleMesh wall_at(double d) {
  TriangleMesh m;
  add_box_between(&m, Eigen::Vector3d(-100, -100, -d - 1), Eigen::Vector3d(100, 100, -d));
  return m;
}

DepthCameraModel small_camera() {
  DepthCameraModel m;
  m.rows = 120;
  m.cols = 160;
  m.noise_sigma = 0;
  m.noise_quadratic = 0;
  return m;
}

const std::vector<Eigen::Isometry3d> kIdentity = {Eigen::Isometry3d::Identity()};

TEST(DepthCameraTest, WallDepthIsExactAndEveryPixelValid) {
  const DepthCameraModel m = small_camera();
  const double d = 2.0;
  const auto scans = simulate_depth_camera(wall_at(d), m, kIdentity);
  const PointCloud& cloud = scans[0].cloud;
  ASSERT_EQ(cloud.size(), 120u * 160u);
  ASSERT_TRUE(cloud.grid.has_value());  // a camera image keeps its grid
  EXPECT_EQ(cloud.grid->rows, 120);
  EXPECT_EQ(cloud.grid->cols, 160);
  EXPECT_EQ(*cloud.sensor.origin, Eigen::Vector3d::Zero());
  EXPECT_EQ(*cloud.sensor.view_direction, Eigen::Vector3d::UnitZ());
  const double fx = m.focal_x(), fy = m.focal_y();
  EXPECT_NEAR(fx, 80 / std::tan(29 * 3.14159265358979323846 / 180), 1e-9);
  for (int r = 0; r < m.rows; ++r) {
    for (int c = 0; c < m.cols; ++c) {
      const int32_t i = cloud.grid->at(r, c);
      ASSERT_EQ(i, r * m.cols + c);
      const Eigen::Vector3d p = cloud.points[i].cast<double>();
      ASSERT_NEAR(-p.z(), d, 1e-6);  // depth, not range
      // Projects back onto its pixel centre.
      ASSERT_NEAR(p.x() / -p.z() * fx + 0.5 * m.cols - 0.5, c, 1e-4);
      ASSERT_NEAR(0.5 * m.rows - 0.5 - p.y() / -p.z() * fy, r, 1e-4);
    }
  }
}

// Measured depth noise std on a wall at d, over all pixels of two frames.
double measured_depth_std(const DepthCameraModel& m, double d, double* mean_error) {
  const auto scans = simulate_depth_camera(wall_at(d), m, {kIdentity[0], kIdentity[0]});
  double sum = 0, sum_sq = 0;
  size_t n = 0;
  for (const auto& s : scans) {
    for (const auto& p : s.cloud.points) {
      const double e = -p.z() - d;
      sum += e;
      sum_sq += e * e;
      ++n;
    }
  }
  *mean_error = sum / n;
  return std::sqrt(sum_sq / n);
}

TEST(DepthCameraTest, NoiseGrowsWithDepthSquaredAsModelled) {
  DepthCameraModel m = small_camera();
  m.noise_sigma = 0.0012;  // the Kinect v1 fit: 0.0012 + 0.0019 (z - 0.4)^2
  m.noise_quadratic = 0.0019;
  m.noise_offset = 0.4;
  double bias1 = 0, bias3 = 0;
  const double near = measured_depth_std(m, 1.0, &bias1);
  const double far = measured_depth_std(m, 3.0, &bias3);
  const double want_near = 0.0012 + 0.0019 * 0.36, want_far = 0.0012 + 0.0019 * 6.76;  // hand-computed
  EXPECT_NEAR(near / want_near, 1.0, 0.03) << near;
  EXPECT_NEAR(far / want_far, 1.0, 0.03) << far;
  EXPECT_LT(std::abs(bias1), 0.02 * want_near);
  EXPECT_LT(std::abs(bias3), 0.02 * want_far);
  EXPECT_NEAR(far / near, want_far / want_near, 0.05 * want_far / want_near);  // 7.45: quadratic growth
}

TEST(DepthCameraTest, OutsideTheWorkingRangeNothingIsValid) {
  const DepthCameraModel m = small_camera();  // 0.3 .. 4 m
  for (double d : {0.25, 4.5}) {
    const PointCloud cloud = simulate_depth_camera(wall_at(d), m, kIdentity)[0].cloud;
    EXPECT_EQ(cloud.size(), 0u) << d;
    ASSERT_TRUE(cloud.grid.has_value());
    for (int32_t i : cloud.grid->index) ASSERT_EQ(i, -1);
  }
  EXPECT_EQ(simulate_depth_camera(wall_at(3.9), m, kIdentity)[0].cloud.size(), 120u * 160u);
}

TEST(DepthCameraTest, CameraPosesFromBodyPosesLookAlongTheBodyX) {
  // A wall across +x at 2.5 m, seen from a body pose at the origin facing +x: through
  // camera_poses, every world point has x = 2.5.
  TriangleMesh wall;
  add_box_between(&wall, Eigen::Vector3d(2.5, -100, -100), Eigen::Vector3d(3.5, 100, 100));
  const auto poses = camera_poses({Eigen::Isometry3d::Identity()});
  const PointCloud cloud = simulate_depth_camera(wall, small_camera(), poses)[0].cloud;
  ASSERT_EQ(cloud.size(), 120u * 160u);
  for (const auto& p : cloud.points) ASSERT_NEAR((poses[0] * p.cast<double>()).x(), 2.5, 1e-6);
  // The top-left pixel sees up (+z) and left (+y) in the world.
  const Eigen::Vector3d top_left = poses[0] * cloud.points[0].cast<double>();
  EXPECT_GT(top_left.y(), 0);
  EXPECT_GT(top_left.z(), 0);
}

TEST(DepthCameraTest, IncidenceLimitDropsObliqueSurfaces) {
  // A floor 1 m below a camera looking horizontally: the lower image half sees it at incidence
  // angles from 90 - 22.5 = 67.5 degrees (bottom row) to nearly 90 (horizon). Rows whose ray is
  // more oblique than 80 degrees (the default limit) are invalid.
  TriangleMesh floor;
  add_box_between(&floor, Eigen::Vector3d(-100, -101, -100), Eigen::Vector3d(100, -1, 100));
  DepthCameraModel m = small_camera();
  m.max_depth = 100;
  const PointCloud cloud = simulate_depth_camera(floor, m, kIdentity)[0].cloud;
  const double fy = m.focal_y();
  for (int r = 0; r < m.rows; ++r) {
    const double down = (r + 0.5 - 0.5 * m.rows) / fy;  // tan of the ray's angle below the horizon
    for (int c = 0; c < m.cols; ++c) {
      const double dx = (c + 0.5 - 0.5 * m.cols) / m.focal_x();
      const double cos_incidence = down / std::sqrt(1 + dx * dx + down * down);
      if (std::abs(cos_incidence - std::cos(80 * 3.14159265358979323846 / 180)) < 1e-3)
        continue;  // borderline
      const bool valid = cloud.grid->at(r, c) >= 0;
      ASSERT_EQ(valid, down > 0 && cos_incidence > std::cos(80 * 3.14159265358979323846 / 180))
          << r << " " << c;
    }
  }
}

TEST(DepthCameraTest, DeterministicForSeedAndThreadCount) {
  DepthCameraModel m = small_camera();
  m.noise_sigma = 0.002;
  m.noise_quadratic = 0.002;
  m.dropout = 0.05;
  const std::vector<Eigen::Isometry3d> poses(4, Eigen::Isometry3d::Identity());
  const TriangleMesh wall = wall_at(2);
  const int before = omp_get_max_threads();
  omp_set_num_threads(1);
  const auto one = simulate_depth_camera(wall, m, poses);
  omp_set_num_threads(2);
  const auto two = simulate_depth_camera(wall, m, poses);
  omp_set_num_threads(before);
  for (size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].cloud.points, two[i].cloud.points) << i;
    EXPECT_EQ(one[i].cloud.grid->index, two[i].cloud.grid->index) << i;
  }
  EXPECT_NE(one[0].cloud.points, one[1].cloud.points);  // each frame has its own draws
}

TEST(DepthCameraTest, CheckNamesTheBadField) {
  auto message = [](DepthCameraModel m) {
    try {
      m.check();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  DepthCameraModel m;
  EXPECT_EQ(message(m), "no error");
  m.cols = 0;
  EXPECT_NE(message(m).find("cols"), std::string::npos);
  m = DepthCameraModel();
  m.vertical_fov_deg = 180;
  EXPECT_NE(message(m).find("vertical_fov_deg"), std::string::npos);
  m = DepthCameraModel();
  m.max_depth = 0.2;
  EXPECT_NE(message(m).find("max_depth"), std::string::npos);
  m = DepthCameraModel();
  m.noise_quadratic = -0.1;
  EXPECT_NE(message(m).find("noise_quadratic"), std::string::npos);
}

// Realistic size, not in the default run (--gtest_also_run_disabled_tests): 30 handheld frames
// of 640 x 480 in the room. Every valid pixel's depth lies in the working range (plus noise), and
// a third or more of the pixels (measured: about half) see furniture, floor and walls within 4 m.
TEST(DepthCameraTest, DISABLED_RealisticRoomSequence) {
  const DepthCameraModel m;
  const RoomParams room;
  const auto scans = simulate_depth_camera(make_room(room), m, camera_poses(room_trajectory(room, 30)));
  ASSERT_EQ(scans.size(), 30u);
  for (const auto& s : scans) {
    EXPECT_GT(s.cloud.size(), 640u * 480u / 3) << s.name;
    for (const auto& p : s.cloud.points) {
      ASSERT_GT(-p.z(), m.min_depth - 5 * m.depth_sigma(m.min_depth));
      ASSERT_LT(-p.z(), m.max_depth + 5 * m.depth_sigma(m.max_depth));
    }
  }
}

}  // namespace
}  // namespace s2m
