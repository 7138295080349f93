// Tests of the virtual LiDAR against a floor plane of known height: analytic ranges and point
// positions, point counts, no-return modes, range limits, the noise model, dropout, determinism.
#include "tools/simulator/lidar.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "tools/simulator/scenes.h"
#include "tools/simulator/trajectory.h"

namespace s2m {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;
constexpr double kHeight = 1.5;  // sensor above the floor, metres

// A 4 km square floor slab whose top is z = 0: "infinite" for ranges below 2 km.
const TriangleMesh& floor_mesh() {
  static const TriangleMesh mesh = [] {
    TriangleMesh m;
    add_box_between(&m, Eigen::Vector3d(-2000, -2000, -1), Eigen::Vector3d(2000, 2000, 0));
    return m;
  }();
  return mesh;
}

Eigen::Isometry3d sensor_at(const Eigen::Vector3d& position, double yaw_deg = 0) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(yaw_deg * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  pose.translation() = position;
  return pose;
}

// 16 beams from -30 to -5 degrees, all hitting the floor within 20 m; noiseless.
LidarModel downward_model() {
  LidarModel m;
  m.beams = 16;
  m.lowest_elevation_deg = -30;
  m.highest_elevation_deg = -5;
  m.azimuth_steps = 360;
  m.min_range = 0;
  m.max_range = 1000;
  m.noise_sigma = 0;
  m.noise_per_metre = 0;
  return m;
}

// The expected return of (beam, azimuth step) on the floor kHeight below the sensor.
Eigen::Vector3d expected_floor_point(const LidarModel& m, int beam, int step) {
  const double e = m.elevation_deg(beam) * kDeg, a = 2 * kPi * step / m.azimuth_steps;
  const double range = kHeight / std::sin(-e);
  return range * Eigen::Vector3d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
}

TEST(LidarTest, FloorReturnsMatchTheAnalyticRange) {
  const LidarModel m = downward_model();
  const auto scans = simulate_lidar(floor_mesh(), m, {sensor_at({0, 0, kHeight})});
  ASSERT_EQ(scans.size(), 1u);
  const PointCloud& cloud = scans[0].cloud;
  ASSERT_EQ(cloud.size(), 16u * 360u);   // every cell returns
  EXPECT_FALSE(cloud.grid.has_value());  // off by default
  ASSERT_TRUE(cloud.sensor.origin.has_value());
  EXPECT_EQ(*cloud.sensor.origin, Eigen::Vector3d::Zero());
  EXPECT_FALSE(cloud.sensor.view_direction.has_value());
  for (int r = 0; r < m.beams; ++r) {
    const int beam = m.beams - 1 - r;  // row 0 is the highest beam
    for (int a = 0; a < m.azimuth_steps; ++a) {
      const Eigen::Vector3d p = cloud.points[static_cast<size_t>(r) * m.azimuth_steps + a].cast<double>();
      const Eigen::Vector3d want = expected_floor_point(m, beam, a);
      ASSERT_NEAR(p.z(), -kHeight, 1e-5) << "beam " << beam << " step " << a;
      ASSERT_NEAR(p.norm(), want.norm(), 1e-5) << "beam " << beam;  // h / sin(-elevation)
      ASSERT_LT((p - want).norm(), 1e-5) << "beam " << beam << " step " << a;
    }
  }
}

TEST(LidarTest, WorldPointsLieOnTheFloorForAnyPose) {
  LidarModel m = downward_model();
  m.beams = 8;
  m.azimuth_steps = 90;
  const std::vector<Eigen::Isometry3d> poses = {sensor_at({5, -3, kHeight}, 30),
                                                sensor_at({-40, 12, kHeight}, -135)};
  const auto scans = simulate_lidar(floor_mesh(), m, poses);
  ASSERT_EQ(scans.size(), 2u);
  for (size_t i = 0; i < scans.size(); ++i) {
    EXPECT_TRUE(scans[i].pose.isApprox(poses[i]));
    ASSERT_EQ(scans[i].cloud.size(), 8u * 90u);
    for (const auto& p : scans[i].cloud.points)
      ASSERT_NEAR((scans[i].pose * p.cast<double>()).z(), 0.0, 1e-5);
    // The first point (highest beam, azimuth 0) lies straight ahead: along the pose's x axis.
    const Eigen::Vector3d ahead = scans[i].pose.linear() * scans[i].cloud.points[0].cast<double>();
    EXPECT_NEAR(std::atan2(ahead.y(), ahead.x()),
                std::atan2(poses[i].linear()(1, 0), poses[i].linear()(0, 0)), 1e-6);
  }
}

TEST(LidarTest, WorldPointsLieOnTheWallsOfABoxRoomForAnyPose) {
  // Inside a closed 10 x 6 x 3 m room (hollow: six slabs), every return mapped by its pose lies
  // on one of the six inner faces; a wrong translation or turn would put points off them.
  TriangleMesh room;
  add_box_between(&room, {-1, -1, -1}, {11, 7, 0});
  add_box_between(&room, {-1, -1, 3}, {11, 7, 4});
  add_box_between(&room, {-1, -1, 0}, {0, 7, 3});
  add_box_between(&room, {10, -1, 0}, {11, 7, 3});
  add_box_between(&room, {0, -1, 0}, {10, 0, 3});
  add_box_between(&room, {0, 6, 0}, {10, 7, 3});
  LidarModel m = downward_model();
  m.lowest_elevation_deg = -40;
  m.highest_elevation_deg = 40;
  m.min_range = 0.1;
  const std::vector<Eigen::Isometry3d> poses = {sensor_at({2.5, 1.5, 1.2}, 37), sensor_at({8, 4.5, 2}, -100)};
  const auto scans = simulate_lidar(room, m, poses);
  for (const auto& s : scans) {
    ASSERT_EQ(s.cloud.size(), 16u * 360u);  // closed: every beam returns
    for (const auto& p : s.cloud.points) {
      const Eigen::Vector3d w = s.pose * p.cast<double>();
      const double off = std::min({std::abs(w.x()), std::abs(w.x() - 10), std::abs(w.y()), std::abs(w.y() - 6),
                                   std::abs(w.z()), std::abs(w.z() - 3)});
      ASSERT_LT(off, 1e-5) << w.transpose();
    }
  }
}

// 16 beams from -21 to +16.5 degrees (2.5 degree steps): 9 beams hit the floor, 7 see the sky.
LidarModel half_sky_model() {
  LidarModel m = downward_model();
  m.lowest_elevation_deg = -21;
  m.highest_elevation_deg = 16.5;
  return m;
}

TEST(LidarTest, NoReturnsAreExactZerosOrLeftOut) {
  LidarModel m = half_sky_model();
  m.no_return = NoReturn::kZeroPoint;
  m.keep_grid = true;
  const PointCloud zeros = simulate_lidar(floor_mesh(), m, {sensor_at({0, 0, kHeight})})[0].cloud;
  ASSERT_EQ(zeros.size(), 16u * 360u);  // one point per cell
  ASSERT_TRUE(zeros.grid.has_value());
  EXPECT_EQ(zeros.grid->rows, 16);
  EXPECT_EQ(zeros.grid->cols, 360);
  int zero_count = 0;
  for (int r = 0; r < m.beams; ++r) {
    const bool up = m.elevation_deg(m.beams - 1 - r) > 0;
    for (int a = 0; a < m.azimuth_steps; ++a) {
      const Eigen::Vector3f& p = zeros.points[static_cast<size_t>(r) * m.azimuth_steps + a];
      if (up) {
        ASSERT_EQ(p, Eigen::Vector3f::Zero()) << "row " << r;  // exactly, not nearly
        ASSERT_EQ(zeros.grid->at(r, a), -1);
        ++zero_count;
      } else {
        ASSERT_NEAR(p.z(), -kHeight, 1e-5);
        ASSERT_EQ(zeros.grid->at(r, a), r * m.azimuth_steps + a);
      }
    }
  }
  EXPECT_EQ(zero_count, 7 * 360);

  m.no_return = NoReturn::kOmit;
  const PointCloud omitted = simulate_lidar(floor_mesh(), m, {sensor_at({0, 0, kHeight})})[0].cloud;
  ASSERT_EQ(omitted.size(), 9u * 360u);
  size_t k = 0;
  for (const auto& p : zeros.points) {
    if (p.isZero()) continue;
    ASSERT_EQ(omitted.points[k], p) << k;  // the same returns in the same order
    ++k;
  }
  for (int c = 0; c < 16 * 360; ++c) {
    const int32_t i = omitted.grid->index[c];
    if (i >= 0) {
      ASSERT_EQ(omitted.points[i], zeros.points[zeros.grid->index[c]]);
    }
  }
}

TEST(LidarTest, RangeLimitsAreRespected) {
  LidarModel m = downward_model();
  m.max_range = 10;              // beams shallower than asin(1.5 / 10) = 8.63 degrees see nothing
  m.min_range = 2;               // beams steeper than asin(1.5 / 2) = 48.6: none here
  m.lowest_elevation_deg = -60;  // 16 beams, -60 .. -5
  m.no_return = NoReturn::kOmit;
  int expected_beams = 0;
  for (int b = 0; b < m.beams; ++b) {
    const double range = kHeight / std::sin(-m.elevation_deg(b) * kDeg);
    if (range >= m.min_range && range <= m.max_range) ++expected_beams;
  }
  ASSERT_GT(expected_beams, 4);
  ASSERT_LT(expected_beams, 14);
  const PointCloud cloud = simulate_lidar(floor_mesh(), m, {sensor_at({0, 0, kHeight})})[0].cloud;
  EXPECT_EQ(cloud.size(), static_cast<size_t>(expected_beams) * 360u);
  for (const auto& p : cloud.points) {
    ASSERT_LE(p.norm(), 10.0 + 1e-5);
    ASSERT_GE(p.norm(), 2.0 - 1e-5);
  }
}

TEST(LidarTest, NoiseStdGrowsWithRangeAsModelled) {
  LidarModel m = downward_model();
  m.noise_sigma = 0.01;
  m.noise_per_metre = 0.002;
  m.seed = 7;
  const std::vector<Eigen::Isometry3d> poses = {sensor_at({0, 0, kHeight}), sensor_at({3, 1, kHeight}, 40),
                                                sensor_at({-2, 5, kHeight}, 200)};
  const auto scans = simulate_lidar(floor_mesh(), m, poses);
  // Residual along the ray against the exact range; near (< 4.5 m) and far (> 8 m) beams apart.
  double sum_sq[2] = {0, 0}, sum_sigma_sq[2] = {0, 0}, sum_z[2] = {0, 0};
  int n[2] = {0, 0};
  for (const auto& s : scans) {
    for (int r = 0; r < m.beams; ++r) {
      const int beam = m.beams - 1 - r;
      const double exact = kHeight / std::sin(-m.elevation_deg(beam) * kDeg);
      const int group = exact < 4.5 ? 0 : exact > 8 ? 1 : -1;
      if (group < 0) continue;
      for (int a = 0; a < m.azimuth_steps; ++a) {
        const double residual =
            s.cloud.points[static_cast<size_t>(r) * m.azimuth_steps + a].cast<double>().norm() - exact;
        sum_sq[group] += residual * residual;
        sum_z[group] += residual / m.range_sigma(exact);
        sum_sigma_sq[group] += m.range_sigma(exact) * m.range_sigma(exact);
        ++n[group];
      }
    }
  }
  for (int g = 0; g < 2; ++g) {
    ASSERT_GT(n[g], 3000) << g;
    const double measured = std::sqrt(sum_sq[g] / n[g]), modelled = std::sqrt(sum_sigma_sq[g] / n[g]);
    EXPECT_NEAR(measured / modelled, 1.0, 0.04) << "group " << g << ": " << measured << " vs " << modelled;
    EXPECT_LT(std::abs(sum_z[g] / n[g]), 0.05) << "group " << g << ": biased";
  }
  // The far group's noise is markedly larger: sigma grows with range.
  EXPECT_GT(std::sqrt(sum_sq[1] / n[1]), 1.5 * std::sqrt(sum_sq[0] / n[0]));
}

TEST(LidarTest, DropoutShareMatchesTheProbability) {
  LidarModel m = downward_model();
  m.dropout = 0.3;
  m.no_return = NoReturn::kOmit;
  const PointCloud cloud = simulate_lidar(floor_mesh(), m, {sensor_at({0, 0, kHeight})})[0].cloud;
  const double kept = static_cast<double>(cloud.size()) / (16 * 360);
  EXPECT_NEAR(kept, 0.7, 0.02);  // binomial std 0.006
}

TEST(LidarTest, DeterministicForSeedAndThreadCount) {
  LidarModel m = half_sky_model();
  m.noise_sigma = 0.02;
  m.dropout = 0.1;
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < 5; ++i) poses.push_back(sensor_at({1.0 * i, 0.3 * i, kHeight}, 10 * i));
  const int before = omp_get_max_threads();
  omp_set_num_threads(1);
  const auto one = simulate_lidar(floor_mesh(), m, poses);
  omp_set_num_threads(2);
  const auto two = simulate_lidar(floor_mesh(), m, poses);
  omp_set_num_threads(before);
  m.seed = 2;
  const auto other = simulate_lidar(floor_mesh(), m, poses);
  ASSERT_EQ(one.size(), two.size());
  for (size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].name, two[i].name);
    EXPECT_EQ(one[i].cloud.points, two[i].cloud.points) << i;
    EXPECT_NE(one[i].cloud.points, other[i].cloud.points) << i;
  }
  EXPECT_EQ(one[0].name, "frame_000");
  EXPECT_EQ(one[4].name, "frame_004");
}

TEST(LidarTest, FrameNamesSortInSequenceOrder) {
  const auto names = frame_names(1200);
  EXPECT_EQ(names.front(), "frame_0000");
  EXPECT_EQ(names.back(), "frame_1199");
  EXPECT_TRUE(std::is_sorted(names.begin(), names.end()));
  EXPECT_EQ(frame_names(12)[11], "frame_011");
}

TEST(LidarTest, CheckNamesTheBadField) {
  auto message = [](LidarModel m) {
    try {
      m.check();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  LidarModel m;
  EXPECT_EQ(message(m), "no error");
  m.beams = 0;
  EXPECT_NE(message(m).find("beams"), std::string::npos);
  m = LidarModel();
  m.highest_elevation_deg = m.lowest_elevation_deg;
  EXPECT_NE(message(m).find("highest_elevation_deg"), std::string::npos);
  m = LidarModel();
  m.azimuth_steps = 0;
  EXPECT_NE(message(m).find("azimuth_steps"), std::string::npos);
  m = LidarModel();
  m.max_range = m.min_range;
  EXPECT_NE(message(m).find("max_range"), std::string::npos);
  m = LidarModel();
  m.noise_per_metre = -1;
  EXPECT_NE(message(m).find("noise_per_metre"), std::string::npos);
  m = LidarModel();
  m.dropout = 1;
  EXPECT_NE(message(m).find("dropout"), std::string::npos);
  EXPECT_THROW(simulate_lidar(TriangleMesh(), LidarModel(), {}), std::invalid_argument);
}

// Realistic size, not in the default run (--gtest_also_run_disabled_tests): a 64-beam,
// 1024-step LiDAR on 30 street frames. Every frame has one point per cell; the sky (beams above
// the roofs) gives zeros, the street (ground, facades, cars) the rest; no return beyond range.
TEST(LidarTest, DISABLED_RealisticStreetSequence) {
  LidarModel m;
  m.beams = 64;
  m.lowest_elevation_deg = -22.5;
  m.highest_elevation_deg = 22.5;
  m.azimuth_steps = 1024;
  const StreetParams street;
  const auto scans = simulate_lidar(make_street(street), m, street_trajectory(street, 30));
  ASSERT_EQ(scans.size(), 30u);
  for (const auto& s : scans) {
    ASSERT_EQ(s.cloud.size(), 64u * 1024u);
    size_t zeros = 0;
    for (const auto& p : s.cloud.points) {
      if (p.isZero()) {
        ++zeros;
        continue;
      }
      ASSERT_LE(p.norm(), m.max_range + 1);
      ASSERT_GE(p.norm(), m.min_range - 0.1);
    }
    EXPECT_GT(zeros, 0u) << s.name;               // some beams see the sky
    EXPECT_LT(zeros, 64u * 1024u / 4) << s.name;  // most of them see the street
  }
}

}  // namespace
}  // namespace s2m
