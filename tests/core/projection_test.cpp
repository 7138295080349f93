// Tests of the projection recovered from a range grid: the virtual turntable scanner and depth
// camera (pinholes) give the rational kind and the virtual LiDAR the spherical kind, each putting
// every point back on its own cell, and a LiDAR without its grid gives its beams as rings; text
// round trip, offsets, and the refusals (a flat wall, a scrambled grid, points off the sensor).
#include "pipeline/core/projection.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "tests/bumpy_blob.h"
#include "tools/simulator/depth_camera.h"
#include "tools/simulator/lidar.h"
#include "tools/simulator/scenes.h"

namespace s2m {
namespace {

// Largest distance in pixels between a point's projection and its cell; columns wrap when the
// projection is periodic.
double worst_cell_error(const SensorProjection& proj, const PointCloud& cloud) {
  double worst = 0;
  for (int r = 0; r < cloud.grid->rows; ++r)
    for (int c = 0; c < cloud.grid->cols; ++c) {
      const int32_t i = cloud.grid->at(r, c);
      if (i < 0) continue;
      const std::optional<Eigen::Vector2d> uv = proj.project(cloud.points[i].cast<double>());
      if (!uv) return INFINITY;
      double du = uv->x() - c;
      if (proj.periodic) du -= proj.cols * std::round(du / proj.cols);
      worst = std::max(worst, std::hypot(du, uv->y() - r));
    }
  return worst;
}

ProjectionFit fit(const PointCloud& cloud) {
  return fit_projection(cloud.points, cloud.grid->rows, cloud.grid->cols, cloud.grid->index,
                        cloud.sensor.origin.value_or(Eigen::Vector3d::Zero()));
}

TEST(ProjectionTest, TurntableScansFitTheRationalKindToTheirCells) {
  // Range noise moves a point along its ray, so the pixel stays exact.
  const std::vector<SimulatedScan> scans = simulate_scans(test::bumpy_blob(), test::nine_view_rig(0.004));
  for (const SimulatedScan& scan : scans) {
    const ProjectionFit f = fit(scan.cloud);
    ASSERT_TRUE(f.projection) << scan.name << ": " << f.failure;
    EXPECT_EQ(f.projection->kind, SensorProjection::Kind::kRational) << scan.name;
    EXPECT_EQ(f.projection->cells, scan.cloud.size());
    EXPECT_LT(f.projection->rms_pixels, 1e-3) << scan.name;
    EXPECT_LT(worst_cell_error(*f.projection, scan.cloud), 5e-3) << scan.name;
  }
}

TEST(ProjectionTest, DepthCameraInARoomFitsTheRationalKind) {
  DepthCameraModel camera;
  camera.rows = 96;
  camera.cols = 128;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(1.0, 1.2, 1.4);
  // Looking along -z of the camera: turn it to look along +x of the room, slightly down.
  pose.linear() = (Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitZ()) *
                   Eigen::AngleAxisd(M_PI / 2 - 0.2, Eigen::Vector3d::UnitX()))
                      .toRotationMatrix();
  const std::vector<SimulatedScan> scans = simulate_depth_camera(make_room(RoomParams()), camera, {pose});
  ASSERT_GT(scans[0].cloud.size(), 5000u);
  const ProjectionFit f = fit(scans[0].cloud);
  ASSERT_TRUE(f.projection) << f.failure;
  EXPECT_EQ(f.projection->kind, SensorProjection::Kind::kRational);
  EXPECT_LT(worst_cell_error(*f.projection, scans[0].cloud), 5e-3);
  // A point behind the camera has no pixel.
  EXPECT_FALSE(f.projection->project(Eigen::Vector3d(0, 0, 1)));
}

TEST(ProjectionTest, LidarInAStreetFitsTheSphericalKindWithItsBeamTable) {
  LidarModel lidar;
  lidar.beams = 16;
  lidar.azimuth_steps = 512;
  lidar.keep_grid = true;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(5, 0, 1.8);
  const std::vector<SimulatedScan> scans = simulate_lidar(make_street(StreetParams()), lidar, {pose});
  const PointCloud& cloud = scans[0].cloud;
  ASSERT_TRUE(cloud.grid);
  const ProjectionFit f = fit(cloud);
  ASSERT_TRUE(f.projection) << f.failure;
  EXPECT_EQ(f.projection->kind, SensorProjection::Kind::kSpherical);
  EXPECT_TRUE(f.projection->periodic);
  EXPECT_NEAR(std::abs(f.projection->col_scale), 512 / (2 * M_PI), 1e-6 * 512);
  EXPECT_LT(worst_cell_error(*f.projection, cloud), 0.01);
  // Row 0 is the highest beam (15 degrees), the last row the lowest (-16).
  EXPECT_NEAR(f.projection->row_elevation.front(), 15 * M_PI / 180, 1e-4);
  EXPECT_NEAR(f.projection->row_elevation.back(), -16 * M_PI / 180, 1e-4);
}

// A LiDAR scan delivered without its grid (no-returns omitted, noise, dropout): the rings are
// its beams, each point on its own beam's row, and the columns one azimuth step each.
TEST(ProjectionTest, RingsOfALidarScanWithoutItsGridAreItsBeams) {
  LidarModel lidar;
  lidar.beams = 16;
  lidar.azimuth_steps = 900;
  lidar.no_return = NoReturn::kOmit;
  lidar.dropout = 0.2;
  lidar.keep_grid = true;  // to know each point's beam; the fit never sees the grid
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(5, 0, 1.8);
  const PointCloud cloud = simulate_lidar(make_street(StreetParams()), lidar, {pose})[0].cloud;
  const ProjectionFit f = fit_ring_projection(cloud.points, Eigen::Vector3d::Zero());
  ASSERT_TRUE(f.projection) << f.failure;
  const SensorProjection& p = *f.projection;
  EXPECT_EQ(p.kind, SensorProjection::Kind::kSpherical);
  EXPECT_EQ(p.rows, 16);
  EXPECT_EQ(p.cols, 900);
  EXPECT_LT(p.rms_pixels, 1e-3);
  for (int r = 0; r < cloud.grid->rows; ++r)
    for (int c = 0; c < cloud.grid->cols; ++c) {
      const int32_t i = cloud.grid->at(r, c);
      if (i < 0) continue;
      const std::optional<Eigen::Vector2d> uv = p.project(cloud.points[i].cast<double>());
      ASSERT_TRUE(uv);
      ASSERT_NEAR(uv->y(), r, 1e-3);
    }
  // The same points moved off the sensor, or a camera's, fall into no rings.
  std::vector<Eigen::Vector3f> moved = cloud.points;
  for (auto& q : moved) q += Eigen::Vector3f(0.7f, -0.4f, 0.9f);
  EXPECT_FALSE(fit_ring_projection(moved, Eigen::Vector3d::Zero()).projection);
  const std::vector<SimulatedScan> views = simulate_scans(test::bumpy_blob(), test::nine_view_rig(0.004));
  const ProjectionFit camera = fit_ring_projection(views[0].cloud.points, Eigen::Vector3d::Zero());
  EXPECT_FALSE(camera.projection);
  EXPECT_NE(camera.failure.find("rings"), std::string::npos) << camera.failure;
}

// Past 400,000 points the fits read every k-th: a 64 x 8192 LiDAR still gives its beams and steps.
TEST(ProjectionTest, RingsOfALargeScanFromEveryKthPoint) {
  LidarModel lidar;
  lidar.beams = 64;
  lidar.lowest_elevation_deg = -24;
  lidar.highest_elevation_deg = 2;
  lidar.azimuth_steps = 8192;
  lidar.no_return = NoReturn::kOmit;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(5, 0, 1.8);
  const PointCloud cloud = simulate_lidar(make_street(StreetParams()), lidar, {pose})[0].cloud;
  ASSERT_GT(cloud.size(), 400000u);
  const ProjectionFit f = fit_ring_projection(cloud.points, Eigen::Vector3d::Zero());
  ASSERT_TRUE(f.projection) << f.failure;
  EXPECT_EQ(f.projection->rows, 64);
  EXPECT_EQ(f.projection->cols, 8192);
  EXPECT_EQ(f.projection->cells, cloud.size());
}

TEST(ProjectionTest, TextRoundTripAndOffsetsKeepEveryPixel) {
  const std::vector<SimulatedScan> scans = simulate_scans(test::bumpy_blob(), test::nine_view_rig(0));
  const PointCloud& cloud = scans[0].cloud;
  const SensorProjection proj = *fit(cloud).projection;
  const SensorProjection back = SensorProjection::parse(proj.to_text());
  const Eigen::Vector3d offset(100.25, -3.5, 7);
  const SensorProjection moved = proj.shifted(offset);
  for (size_t i = 0; i < cloud.size(); i += 97) {
    const Eigen::Vector3d p = cloud.points[i].cast<double>();
    const Eigen::Vector2d a = *proj.project(p);
    EXPECT_EQ(*back.project(p), a);
    EXPECT_LT((*moved.project(p - offset) - a).norm(), 1e-9);
  }
  EXPECT_THROW(SensorProjection::parse("projection conic 1 1 1 0"), std::invalid_argument);
  EXPECT_THROW(SensorProjection::parse(proj.to_text() + " 3"), std::invalid_argument);
  EXPECT_THROW(SensorProjection::parse("projection rational 4 4 16 0 1 2 x"), std::invalid_argument);
}

TEST(ProjectionTest, FlatWallAndScrambledGridGiveNoProjection) {
  TriangleMesh wall;
  add_box_between(&wall, Eigen::Vector3d(-100, -100, -3), Eigen::Vector3d(100, 100, -2));
  DepthCameraModel camera;
  camera.rows = 48;
  camera.cols = 64;
  const PointCloud flat = simulate_depth_camera(wall, camera, {Eigen::Isometry3d::Identity()})[0].cloud;
  const ProjectionFit f = fit(flat);
  EXPECT_FALSE(f.projection);
  EXPECT_NE(f.failure.find("plane"), std::string::npos) << f.failure;
  // The grid's cells shuffled: no projection puts the points back.
  PointCloud scrambled = simulate_scans(test::bumpy_blob(), test::nine_view_rig(0))[0].cloud;
  std::vector<int32_t>& index = scrambled.grid->index;
  for (size_t i = 0; i + 7 < index.size(); i += 7) std::swap(index[i], index[index.size() - 1 - i]);
  const ProjectionFit g = fit(scrambled);
  EXPECT_FALSE(g.projection);
  EXPECT_FALSE(g.failure.empty());
}

}  // namespace
}  // namespace s2m
