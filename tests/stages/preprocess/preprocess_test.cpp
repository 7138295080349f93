// Tests of the preprocess algorithms and stage: hand-made clouds with hand-computed answers,
// simulated scans of a sphere against its analytic normals, and the real bunny against the
// Stanford reconstruction.
#include "stages/preprocess/preprocess.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>

#include "config/schema.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/ply.h"
#include "pipeline/core/scan_io.h"
#include "stages/preprocess/preprocess_stage.h"
#include "tests/test_support.h"
#include "tools/simulator/shapes.h"
#include "tools/simulator/simulator.h"

namespace s2m::preprocess {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

// An organised rows x cols grid of points f(row, col); cells where f gives NaN stay in the cloud
// (as a reader would leave them).
template <class F>
PointCloud grid_cloud(int rows, int cols, F f) {
  PointCloud cloud;
  RangeGrid grid;
  grid.rows = rows;
  grid.cols = cols;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      grid.index.push_back(static_cast<int32_t>(cloud.points.size()));
      cloud.points.push_back(f(r, c));
    }
  }
  cloud.grid = grid;
  return cloud;
}

// A plane z = 0 sampled on a jittered square grid of spacing 1.
PointCloud jittered_plane(int side, uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<float> jitter(-0.1f, 0.1f);
  PointCloud cloud;
  for (int i = 0; i < side; ++i)
    for (int j = 0; j < side; ++j)
      cloud.points.emplace_back(i + jitter(gen), j + jitter(gen), 0.01f * jitter(gen));
  return cloud;
}

bool same_bytes(const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0);
}

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / kPi;
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// ---- options ------------------------------------------------------------------------------------

TEST(PreprocessOptions, SchemaDecodesAndRejects) {
  const YAML::Node node = YAML::Load(
      "voxel_size: auto*2\norientation: view_direction\nview_direction: [0, 1, 0]\nmax_edge: 0.004\n");
  IssueList issues("p.yaml");
  const PreprocessOptions o = preprocess_schema().decode(node, "stages.preprocess", &issues);
  ASSERT_TRUE(issues.empty());
  EXPECT_EQ(o.voxel_size, Length::Auto(2.0));
  EXPECT_EQ(o.orientation, NormalOrientation::kViewDirection);
  EXPECT_EQ(o.view_direction, Eigen::Vector3d(0, 1, 0));
  EXPECT_EQ(o.max_edge, Length::Absolute(0.004));
  EXPECT_EQ(o.normal_neighbors, PreprocessOptions().normal_neighbors);  // untouched default

  IssueList bad("p.yaml");
  preprocess_schema().decode(YAML::Load("orientation: gird\noutlier_neighbors: 0\nvoxel_sise: 1\n"),
                             "stages.preprocess", &bad);
  ASSERT_EQ(bad.issues().size(), 3u);
  EXPECT_NE(bad.issues()[0].message.find("did you mean 'grid'"), std::string::npos)
      << bad.issues()[0].message;
  EXPECT_NE(bad.issues()[1].message.find("outlier_neighbors"), std::string::npos);
  EXPECT_NE(bad.issues()[2].message.find("did you mean 'voxel_size'"), std::string::npos);

  PreprocessOptions cross;
  cross.min_neighbors_for_normal = cross.normal_neighbors + 1;
  EXPECT_THROW(check_options(cross), StageError);
  EXPECT_NO_THROW(check_options(PreprocessOptions()));
}

// ---- single steps on hand-made clouds ------------------------------------------------------------

TEST(DropInvalid, CountsAndRemapsGrid) {
  // 3 x 4 grid, point (r, c) = (c, r, 1); cells (0, 1) and (2, 3) are NaN.
  PointCloud cloud = grid_cloud(3, 4, [](int r, int c) {
    if ((r == 0 && c == 1) || (r == 2 && c == 3)) return Eigen::Vector3f(kNaN, 0, 0);
    return Eigen::Vector3f(c, r, 1);
  });
  cloud.intensity.assign(cloud.size(), 0.f);
  for (size_t i = 0; i < cloud.size(); ++i) cloud.intensity[i] = static_cast<float>(i);
  cloud.grid->index[5] = -1;  // a cell the scanner saw nothing in (its point stays, ungridded)

  const DropInvalidResult r = drop_invalid(cloud);
  EXPECT_EQ(r.dropped, 2u);
  EXPECT_EQ(r.kept, 10u);
  ASSERT_EQ(cloud.size(), 10u);
  ASSERT_EQ(cloud.intensity.size(), 10u);
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 4; ++col) {
      const int32_t i = cloud.grid->at(row, col);
      if ((row == 0 && col == 1) || (row == 2 && col == 3) || row * 4 + col == 5) {
        EXPECT_EQ(i, -1) << row << "," << col;
        continue;
      }
      ASSERT_GE(i, 0);
      EXPECT_EQ(cloud.points[i], Eigen::Vector3f(col, row, 1)) << row << "," << col;
      // The per-point arrays moved with their points: intensity was the original index.
      const int original = row * 4 + col;
      EXPECT_EQ(cloud.intensity[i], static_cast<float>(original));
    }
  }
}

TEST(RangeLimits, DropPointsByTheirDistanceFromTheSensor) {
  PointCloud c;
  for (float x : {0.5f, 1.0f, 2.0f, 5.0f, 9.0f}) c.points.emplace_back(x, 0.0f, 0.0f);
  c.intensity = {1, 2, 3, 4, 5};
  PointCloud from_origin = c;
  EXPECT_EQ(drop_out_of_range(from_origin, 1.0, 5.0), 2u);  // 0.5 and 9 go; the limits are inclusive
  ASSERT_EQ(from_origin.size(), 3u);
  EXPECT_EQ(from_origin.intensity, (std::vector<float>{2, 3, 4}));
  // Distances from the sensor the file names: at x = 8, only 5 and 9 lie within 4.
  PointCloud from_sensor = c;
  from_sensor.sensor.origin = Eigen::Vector3d(8, 0, 0);
  EXPECT_EQ(drop_out_of_range(from_sensor, 0.0, 4.0), 3u);
  EXPECT_EQ(from_sensor.intensity, (std::vector<float>{4, 5}));
  PointCloud unlimited = c;
  EXPECT_EQ(drop_out_of_range(unlimited, 0.0, 0.0), 0u);

  PreprocessOptions o;
  o.min_range = Length::Auto(2.0);
  EXPECT_THROW(check_options(o), StageError);  // relative to a resolution measured after it
  o.min_range = Length::Absolute(3.0);
  o.max_range = Length::Absolute(2.0);
  EXPECT_THROW(check_options(o), StageError);
  o.max_range = Length::Absolute(0.0);  // no upper limit
  EXPECT_NO_THROW(check_options(o));
}

TEST(CropBox, KeepsThePointsInsideTheBoxBoundsIncluded) {
  // Points of a 4 x 4 x 4 lattice (0..3 on each axis); the box [1, 2] x [0, 3] x [2, 2.5] holds
  // x in {1, 2}, any y, z = 2: 2 * 4 * 1 = 8 points, the faces of the box included.
  PointCloud c;
  for (int x = 0; x < 4; ++x)
    for (int y = 0; y < 4; ++y)
      for (int z = 0; z < 4; ++z) {
        c.points.emplace_back(float(x), float(y), float(z));
        c.intensity.push_back(float(100 * x + 10 * y + z));
      }
  AxisBox box;
  box.enabled = true;
  box.min = Eigen::Vector3d(1, 0, 2);
  box.max = Eigen::Vector3d(2, 3, 2.5);
  PointCloud cropped = c;
  EXPECT_EQ(drop_outside_box(cropped, box), 64u - 8u);
  EXPECT_EQ(cropped.intensity, (std::vector<float>{102, 112, 122, 132, 202, 212, 222, 232}));
  PointCloud uncropped = c;
  EXPECT_EQ(drop_outside_box(uncropped, AxisBox{}), 0u);  // none: every point stays
  EXPECT_EQ(uncropped.size(), 64u);

  // Through the schema and the whole chain: counted apart from the range limits.
  IssueList issues("p.yaml");
  PreprocessOptions o = preprocess_schema().decode(
      YAML::Load("crop_box: {min: [1, 0, 2], max: [2, 3, 2.5]}\nremove_outliers: false\nvoxel_size: 0\n"
                 "min_neighbors_for_normal: 3\nmax_range: 3.5\n"),
      "stages.preprocess", &issues);
  ASSERT_TRUE(issues.empty()) << issues.issues()[0].format();
  EXPECT_TRUE(o.crop_box.enabled);
  EXPECT_EQ(o.crop_box.min, box.min);
  EXPECT_EQ(o.crop_box.max, box.max);
  // max_range 3.5 from the origin drops the lattice points with x^2 + y^2 + z^2 > 12.25 first; of
  // the box's 8, (1, 3, 2) (r^2 = 14) and (2, 3, 2) (r^2 = 17) go: the crop drops the rest but 6.
  size_t far = 0;
  for (const auto& p : c.points) far += p.squaredNorm() > 12.25f;
  const PreprocessResult r = preprocess_scan(c, o, 1.0, 1);
  EXPECT_EQ(r.summary.out_of_range, far);
  EXPECT_EQ(r.summary.invalid, 1u);  // (0, 0, 0), a lattice point, is a no-return
  EXPECT_EQ(r.summary.cropped, 64u - 1u - far - 6u);
  EXPECT_EQ(r.summary.points_in, 64u);
  EXPECT_EQ(r.summary.points_out, 6u);
  for (const auto& p : r.cloud.points)
    EXPECT_TRUE(box.contains(p.cast<double>()) && p.squaredNorm() <= 12.25f);
}

TEST(CropBox, BadValuesAreConfigIssuesNamingTheField) {
  auto issue = [](const std::string& yaml) {
    IssueList issues("p.yaml");
    preprocess_schema().decode(YAML::Load(yaml), "stages.preprocess", &issues);
    std::string all;  // every issue, " | " between them
    for (const auto& i : issues.issues()) all += (all.empty() ? "" : " | ") + i.format();
    return all;
  };
  EXPECT_EQ(issue("crop_box: {min: [0, 2, 0], max: [1, 1, 1]}"),
            "p.yaml:1:11: stages.preprocess.crop_box: min > max on y (2 > 1)");
  EXPECT_EQ(issue("crop_box: {min: [0, 0], max: [1, 1, 1]}"),
            "p.yaml:1:17: stages.preprocess.crop_box.min: expected a list of 3 numbers [x, y, z], got a list "
            "of 2 items");
  EXPECT_EQ(issue("crop_box:\n  min: [0, 0, 0]\n  max: [1, one, 1]\n"),
            "p.yaml:3:12: stages.preprocess.crop_box.max: expected a list of 3 numbers [x, y, z], got 'one' "
            "for y");
  EXPECT_EQ(
      issue("crop_box: {min: [0, 0, 0]}"),
      "p.yaml:1:11: stages.preprocess.crop_box: missing 'max' (expected {min: [x, y, z], max: [x, y, z]} "
      "or none, got a mapping)");
  EXPECT_EQ(
      issue("crop_box: {min: [0, 0, 0], mx: [1, 1, 1]}"),
      "p.yaml:1:28: unknown key 'mx' in stages.preprocess.crop_box (did you mean 'max'?) | p.yaml:1:11: "
      "stages.preprocess.crop_box: missing 'max' (expected {min: [x, y, z], max: [x, y, z]} or none, got a "
      "mapping)");
  EXPECT_EQ(
      issue("crop_box: [0, 0, 0, 1, 1, 1]"),
      "p.yaml:1:11: stages.preprocess.crop_box: expected {min: [x, y, z], max: [x, y, z]} or none, got a "
      "list");
  // `none` (what `init` writes) and a flat box (min = max on an axis) are fine.
  EXPECT_EQ(issue("crop_box: none"), "");
  EXPECT_EQ(issue("crop_box: {min: [0, 0, 1], max: [1, 1, 1]}"), "");
  // The canonical text (the config digest) tells boxes apart.
  EXPECT_NE(preprocess_schema().canonical(YAML::Load("crop_box: {min: [0, 0, 0], max: [1, 1, 1]}")),
            preprocess_schema().canonical(YAML::Load("crop_box: {min: [0, 0, 0], max: [1, 1, 2]}")));
  EXPECT_EQ(preprocess_schema().canonical(YAML::Load("crop_box: none")),
            preprocess_schema().canonical(YAML::Node()));
}

TEST(StatisticalOutliers, RemovesPlantedFarPointsOnly) {
  PointCloud cloud = jittered_plane(40, 7);
  const size_t plane = cloud.size();
  const std::vector<Eigen::Vector3f> planted = {{20, 20, 15}, {-30, 5, 2}, {60, 60, -10}, {10, 80, 0}};
  for (const auto& p : planted) cloud.points.push_back(p);
  cloud.intensity.assign(cloud.size(), 0.f);
  for (size_t i = plane; i < cloud.size(); ++i) cloud.intensity[i] = 1.f;  // marks the planted points

  const OutlierResult r = remove_statistical_outliers(cloud, 16, 3.0, 3.0, 2);
  EXPECT_EQ(r.removed, planted.size());
  EXPECT_EQ(cloud.size(), plane);
  EXPECT_EQ(std::count(cloud.intensity.begin(), cloud.intensity.end(), 1.f), 0);
  EXPECT_GT(r.threshold, r.mean_distance);
}

TEST(StatisticalOutliers, KeepsEveryPointOfACleanPlane) {
  PointCloud cloud = jittered_plane(40, 11);
  const OutlierResult r = remove_statistical_outliers(cloud, 16, 3.0, 3.0, 2);
  EXPECT_EQ(r.removed, 0u);
  EXPECT_EQ(cloud.size(), 1600u);
  // Grid spacing 1: the 16 nearest lie between 1 and ~2.3 away, a mean near 1.6.
  EXPECT_GT(r.median_distance, 1.3);
  EXPECT_LT(r.median_distance, 1.9);
}

TEST(StatisticalOutliers, PclRuleAloneEatsTheBordersOfACleanPlane) {
  // Why outlier_min_ratio exists: with mean + 3 std alone, points along the border of a clean
  // plane (their neighbours all on one side, up to twice as far) are dropped.
  PointCloud cloud = jittered_plane(40, 11);
  cloud.intensity.resize(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) cloud.intensity[i] = static_cast<float>(i);
  const OutlierResult r = remove_statistical_outliers(cloud, 16, 3.0, 0.0, 2);
  EXPECT_GT(r.removed, 0u);
  std::vector<bool> kept(1600, false);
  for (float v : cloud.intensity) kept[static_cast<size_t>(v)] = true;
  for (int i = 0; i < 40; ++i) {
    for (int j = 0; j < 40; ++j) {
      const bool border = std::min({i, 39 - i, j, 39 - j}) < 2;
      if (!border) {
        EXPECT_TRUE(kept[i * 40 + j]) << i << "," << j;
      }
    }
  }
}

// A factorial design around (10, 20, 30) whose intrinsic frame is the identity axes at that centre
// (x has the widest spread, then y, then z; x and y have their long tail on the positive side):
// x in {-1.1, -1.0, -0.9, 3.0}, y in {-0.55, -0.5, -0.45, 1.5}, z in {-0.25, 0.25}, x fastest.
PointCloud factorial_cloud() {
  const double xs[] = {-1.1, -1.0, -0.9, 3.0}, ys[] = {-0.55, -0.5, -0.45, 1.5}, zs[] = {-0.25, 0.25};
  PointCloud cloud;
  for (double z : zs)
    for (double y : ys)
      for (double x : xs) {
        cloud.points.push_back(Eigen::Vector3d(10 + x, 20 + y, 30 + z).cast<float>());
        cloud.normals.push_back(x < 0 ? Eigen::Vector3f(0, 0, 1) : Eigen::Vector3f(0, 1, 0));
        cloud.intensity.push_back(static_cast<float>(cloud.intensity.size()));
      }
  cloud.grid = RangeGrid{4, 8, std::vector<int32_t>(32)};
  std::iota(cloud.grid->index.begin(), cloud.grid->index.end(), 0);
  return cloud;
}

TEST(VoxelDownsample, HandComputedCentroidsOfTheIntrinsicCellsInFirstPointOrder) {
  PointCloud cloud = factorial_cloud();
  // Cells of 0.8 from the centre: x -> {-2 (three values), 3}, y -> {-1 (three values), 1},
  // z -> {-1, 0}: eight voxels of 9, 3, 3 and 1 points per z layer.
  const VoxelResult r = voxel_downsample(cloud, 0.8, 2);
  EXPECT_EQ(r.points_in, 32u);
  EXPECT_EQ(r.voxels, 8u);
  ASSERT_EQ(cloud.size(), 8u);
  EXPECT_FALSE(cloud.grid.has_value());
  // In the order of each voxel's first point (indices 0, 3, 12, 15, 16, 19, 28, 31), not by key.
  const Eigen::Vector3d expected[] = {{-1, -0.5, -0.25}, {3, -0.5, -0.25}, {-1, 1.5, -0.25}, {3, 1.5, -0.25},
                                      {-1, -0.5, 0.25},  {3, -0.5, 0.25},  {-1, 1.5, 0.25},  {3, 1.5, 0.25}};
  // Mean indices: the x values of a cell are 0..2 or 3 apart, the y rows 4 apart, the layers 16.
  const float intensity[] = {5, 7, 13, 15, 21, 23, 29, 31};
  for (int v = 0; v < 8; ++v) {
    EXPECT_LT((cloud.points[v].cast<double>() - (Eigen::Vector3d(10, 20, 30) + expected[v])).norm(), 1e-5) << v;
    EXPECT_TRUE(cloud.normals[v].isApprox(expected[v].x() < 0 ? Eigen::Vector3f(0, 0, 1) : Eigen::Vector3f(0, 1, 0)))
        << v;
    EXPECT_FLOAT_EQ(cloud.intensity[v], intensity[v]) << v;
  }
}

TEST(VoxelDownsample, AveragesNormalsAndLeavesNoneWhereTheyCancelOrAreMissing) {
  PointCloud cloud;
  // Two tight clusters far apart along x (one voxel each at edge 1): normals (0,0,1) + (0,1,0),
  // and (1,0,0) + (-1,0,0), which cancel; plus a lone point without a normal.
  cloud.points = {{0, 0, 0}, {0.01f, 0, 0}, {5, 0, 0}, {5.01f, 0, 0}, {9, 0.01f, 0}};
  cloud.normals = {{0, 0, 1}, {0, 1, 0}, {1, 0, 0}, {-1, 0, 0}, {0, 0, 0}};
  voxel_downsample(cloud, 1.0, 1);
  ASSERT_EQ(cloud.size(), 3u);
  EXPECT_TRUE(cloud.normals[0].isApprox(Eigen::Vector3f(0, 1, 1).normalized(), 1e-6f));
  EXPECT_EQ(cloud.normals[1], Eigen::Vector3f::Zero());
  EXPECT_EQ(cloud.normals[2], Eigen::Vector3f::Zero());
  EXPECT_TRUE(cloud.points[1].isApprox(Eigen::Vector3f(5.005f, 0, 0), 1e-6f));
}

TEST(VoxelDownsample, AMovedCloudGivesTheSamePointsMovedInTheSameOrder) {
  const PointCloud base = factorial_cloud();
  PointCloud reference = base;
  voxel_downsample(reference, 0.8, 1);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
    const Eigen::Vector3d t(100 * g(rng), 100 * g(rng), 100 * g(rng));
    PointCloud moved = base;
    for (auto& p : moved.points) p = (q * p.cast<double>() + t).cast<float>();
    for (auto& n : moved.normals) n = (q * n.cast<double>()).cast<float>();
    voxel_downsample(moved, 0.8, 2);
    ASSERT_EQ(moved.size(), reference.size()) << trial;
    for (size_t v = 0; v < moved.size(); ++v) {
      EXPECT_LT((moved.points[v].cast<double>() - (q * reference.points[v].cast<double>() + t)).norm(), 1e-4)
          << trial << " " << v;
      EXPECT_LT((moved.normals[v].cast<double>() - q * reference.normals[v].cast<double>()).norm(), 1e-5);
    }
  }
}

TEST(EstimateNormals, PlaneNormalOrientedTowardViewDirection) {
  // Random points on the plane through (1, 2, 3) with normal (1, 2, 2) / 3.
  const Eigen::Vector3d n(1.0 / 3, 2.0 / 3, 2.0 / 3);
  const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
  std::mt19937_64 gen(3);
  std::uniform_real_distribution<double> coord(-5, 5);
  PointCloud cloud;
  for (int i = 0; i < 500; ++i)
    cloud.points.push_back((Eigen::Vector3d(1, 2, 3) + coord(gen) * u + coord(gen) * v).cast<float>());

  NormalOptions options;
  options.use_reference = false;
  options.use_sensor = false;
  options.view_direction = Eigen::Vector3d(0, 0, -1);  // the scanner is below: normals must be -n
  const NormalResult r = estimate_normals(cloud, options, 2);
  EXPECT_EQ(r.estimated, 500u);
  EXPECT_EQ(r.oriented_by_view, 500u);
  ASSERT_EQ(cloud.normals.size(), 500u);
  for (const auto& nrm : cloud.normals) {
    EXPECT_NEAR(nrm.norm(), 1.0f, 1e-5f);
    EXPECT_LT(angle_deg(nrm.cast<double>(), -n), 1e-3);
  }
}

TEST(EstimateNormals, ReferenceDecidesSignAndIsolatedPointsFallBack) {
  PointCloud cloud = jittered_plane(10, 5);  // normal +-z
  cloud.points.push_back({100, 100, 100});   // alone: no PCA normal within the radius
  cloud.points.push_back({200, 200, 200});
  cloud.normals.assign(cloud.size(), Eigen::Vector3f(0, 0, -1));  // reference: -z everywhere...
  cloud.normals[101] = Eigen::Vector3f::Zero();                   // ...except the last point
  NormalOptions options;
  options.radius = 3.0;
  options.min_neighbors = 5;
  options.view_direction = Eigen::Vector3d(0, 0, 1);  // would say +z: the reference wins
  const NormalResult r = estimate_normals(cloud, options, 1);
  EXPECT_EQ(r.estimated, 100u);
  EXPECT_EQ(r.kept_reference, 1u);
  EXPECT_EQ(r.dropped, 1u);
  EXPECT_EQ(r.oriented_by_reference, 101u);
  EXPECT_EQ(r.flipped_by_reference, 101u);
  ASSERT_EQ(cloud.size(), 101u);
  for (const auto& nrm : cloud.normals) EXPECT_GT(-nrm.z(), 0.99f);
  EXPECT_EQ(cloud.points[100], Eigen::Vector3f(100, 100, 100));
}

TEST(GridNormals, TiltedPlaneFacesScannerAndDepthJumpsAreSkipped) {
  // A 6 x 8 grid seen from the origin along -z: the left half at depth 10, the right half at
  // depth 30 (a discontinuity between columns 3 and 4); both halves tilted: z = -d + 0.5 x.
  PointCloud cloud = grid_cloud(6, 8, [](int r, int c) {
    const float x = static_cast<float>(c), y = static_cast<float>(-r);
    const float depth = c < 4 ? 10.f : 30.f;
    return Eigen::Vector3f(x, y, -depth + 0.5f * x);
  });
  cloud.sensor.origin = Eigen::Vector3d::Zero();
  const GridNormalResult r = compute_grid_normals(cloud, 3.0, Eigen::Vector3d::UnitZ(), 2);
  // 5 x 7 quads, 2 triangles each; the quads of column 3 (5 of them) span the jump.
  EXPECT_EQ(r.triangles, 2u * 5 * 6);
  EXPECT_EQ(r.long_triangles, 2u * 5);
  EXPECT_EQ(r.with_normal, 48u);
  EXPECT_EQ(r.facing_scanner, 48u);
  // The grid's winding puts normals on the far side here (row 0 is the top row): flipped as a whole.
  EXPECT_TRUE(r.flipped);
  const Eigen::Vector3d expected = Eigen::Vector3d(-0.5, 0, 1).normalized();
  for (const auto& nrm : cloud.normals) EXPECT_LT(angle_deg(nrm.cast<double>(), expected), 1e-3);
}

// ---- simulated scans of a sphere -----------------------------------------------------------------

struct SphereScans {
  ShapeParams params;
  std::vector<SimulatedScan> scans;
  double resolution = 0;
};

// Four ring views and one top view of a unit sphere, with range noise of 0.2 x resolution.
const SphereScans& sphere_scans() {
  static const SphereScans data = [] {
    SphereScans d;
    d.params = shape_params_for_size(Shape::kSphere, 1.0);
    const TriangleMesh mesh = make_shape(Shape::kSphere, d.params);
    ScannerRig rig;
    rig.ring_views = 4;
    rig.top_view = true;
    rig.rows = 120;
    rig.cols = 160;
    rig.seed = 42;
    const std::vector<SimulatedScan> clean = simulate_scans(mesh, rig);
    d.resolution = scan_resolution(clean.front().cloud, 2);
    rig.noise_sigma = 0.2 * d.resolution;
    d.scans = simulate_scans(mesh, rig);
    return d;
  }();
  return data;
}

// Share of a scan's preprocessed normals that point away from the sphere's centre.
double outward_share(const SimulatedScan& scan, const PointCloud& out) {
  size_t outward = 0;
  for (size_t i = 0; i < out.size(); ++i) {
    const Eigen::Vector3d p = scan.pose * out.points[i].cast<double>();
    outward += (scan.pose.linear() * out.normals[i].cast<double>()).dot(p) > 0;
  }
  return static_cast<double>(outward) / out.size();
}

TEST(PreprocessSphere, NormalsOutwardAndAccurate) {
  const SphereScans& data = sphere_scans();
  ASSERT_GT(data.resolution, 0);
  for (const SimulatedScan& scan : data.scans) {
    const PreprocessResult result = preprocess_scan(scan.cloud, PreprocessOptions(), data.resolution, 2);
    const PointCloud& out = result.cloud;
    ASSERT_TRUE(out.has_normals());
    EXPECT_EQ(result.summary.orientation, "grid");
    EXPECT_GT(out.size(), scan.cloud.size() / 4);
    size_t outward = 0;
    std::vector<double> angles;
    for (size_t i = 0; i < out.size(); ++i) {
      const Eigen::Vector3d p = scan.pose * out.points[i].cast<double>();
      const Eigen::Vector3d nrm = scan.pose.linear() * out.normals[i].cast<double>();
      if (nrm.dot(p) > 0) ++outward;  // centre at the origin
      angles.push_back(angle_deg(nrm, shape_true_normal(Shape::kSphere, data.params, p)));
    }
    const double share = static_cast<double>(outward) / out.size();
    const double median_angle = median(angles);
    EXPECT_GE(share, 0.995) << scan.name;
    EXPECT_LT(median_angle, 2.0) << scan.name;
    std::printf("[ sphere   ] %s: %zu -> %zu points, %.2f %% outward, median angle %.3f deg\n",
                scan.name.c_str(), result.summary.points_in, out.size(), 100.0 * share, median_angle);
  }
}

TEST(PreprocessSphere, EveryOrientationRuleWorksOnAConvexShape) {
  const SphereScans& data = sphere_scans();
  const SimulatedScan& scan = data.scans[1];
  for (NormalOrientation rule :
       {NormalOrientation::kGrid, NormalOrientation::kSensor, NormalOrientation::kViewDirection}) {
    PreprocessOptions options;
    options.orientation = rule;
    const PreprocessResult result = preprocess_scan(scan.cloud, options, data.resolution, 1);
    EXPECT_GE(outward_share(scan, result.cloud), 0.995) << result.summary.orientation;
  }
  // A rule that needs what the scan does not have is an error, not a silent fallback.
  PointCloud no_grid = scan.cloud;
  no_grid.grid.reset();
  no_grid.sensor = SensorInfo();
  PreprocessOptions grid_rule;
  grid_rule.orientation = NormalOrientation::kGrid;
  EXPECT_THROW(preprocess_scan(no_grid, grid_rule, data.resolution, 1), StageError);
  PreprocessOptions sensor_rule;
  sensor_rule.orientation = NormalOrientation::kSensor;
  EXPECT_THROW(preprocess_scan(no_grid, sensor_rule, data.resolution, 1), StageError);
}

TEST(PreprocessMeshScan, TheWindingOrientsAScanDeliveredAsAMesh) {
  // A closed sphere delivered as a PLY mesh, its origin at the centre (as object-frame exports
  // are): the winding orients the normals outward; without it the scan-origin rule would turn
  // every one inward.
  const std::string dir = test::scratch_dir("preprocess_mesh_scan");
  const TriangleMesh mesh = make_shape(Shape::kSphere, shape_params_for_size(Shape::kSphere, 1.0));
  write_mesh_ply(dir + "/sphere.ply", mesh);
  const PointCloud scan = read_point_cloud(dir + "/sphere.ply");
  ASSERT_TRUE(scan.mesh_normals);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : scan.points) centre += p.cast<double>();
  centre /= static_cast<double>(scan.size());
  auto outward = [&](const PointCloud& out) {
    size_t n = 0;
    for (size_t i = 0; i < out.size(); ++i) n += out.normals[i].cast<double>().dot(out.points[i].cast<double>() - centre) > 0;
    return static_cast<double>(n) / out.size();
  };
  const double resolution = scan_resolution(scan, 1);
  const PreprocessResult by_winding = preprocess_scan(scan, PreprocessOptions{}, resolution, 1);
  EXPECT_EQ(by_winding.summary.orientation, "mesh");
  EXPECT_GE(outward(by_winding.cloud), 0.999);
  PointCloud points_only = scan;
  points_only.mesh_normals = false;
  const PreprocessResult by_origin = preprocess_scan(points_only, PreprocessOptions{}, resolution, 1);
  EXPECT_EQ(by_origin.summary.orientation, "sensor");
  EXPECT_LE(outward(by_origin.cloud), 0.001);
}

TEST(PreprocessSphere, GridOrientationSurvivesAWrongViewDirection) {
  // Without sensor information and with a view direction 70 degrees off, orienting each normal
  // toward the view direction fails on a large part of the scan; the grid's winding needs the
  // view direction only for one majority vote per scan.
  const SphereScans& data = sphere_scans();
  SimulatedScan scan = data.scans[2];
  scan.cloud.sensor = SensorInfo();
  PreprocessOptions options;
  const double a = 70.0 * kPi / 180.0;
  options.view_direction = Eigen::Vector3d(std::sin(a), 0, std::cos(a));
  const PreprocessResult grid = preprocess_scan(scan.cloud, options, data.resolution, 2);
  EXPECT_EQ(grid.summary.orientation, "grid");
  EXPECT_GE(outward_share(scan, grid.cloud), 0.995);
  options.orientation = NormalOrientation::kViewDirection;
  const PreprocessResult view = preprocess_scan(scan.cloud, options, data.resolution, 2);
  EXPECT_EQ(view.summary.orientation, "view_direction");
  EXPECT_LT(outward_share(scan, view.cloud), 0.95);
}

TEST(PreprocessSphere, VoxelSizeZeroKeepsEveryPointAndTheGrid) {
  const SphereScans& data = sphere_scans();
  PreprocessOptions options;
  options.voxel_size = Length::Absolute(0);
  const PreprocessResult r = preprocess_scan(data.scans[0].cloud, options, data.resolution, 2);
  const PreprocessSummary& s = r.summary;
  EXPECT_EQ(s.points_out, s.points_in - s.invalid - s.outliers - s.no_normal);
  ASSERT_TRUE(r.cloud.grid.has_value());
  size_t cells = 0;
  for (int32_t i : r.cloud.grid->index) {
    if (i < 0) continue;
    ASSERT_LT(static_cast<size_t>(i), r.cloud.size());
    ++cells;
  }
  EXPECT_EQ(cells, r.cloud.size());
}

TEST(PreprocessSphere, SameOutputForOneAndTwoThreads) {
  const SphereScans& data = sphere_scans();
  PointCloud input = data.scans[0].cloud;
  // A few invalid and far points, so that every step has work to do.
  input.points[input.size() / 3] = Eigen::Vector3f(kNaN, kNaN, kNaN);
  input.points[input.size() / 2] += Eigen::Vector3f(0, 0, 0.5f);
  const PreprocessResult one = preprocess_scan(input, PreprocessOptions(), data.resolution, 1);
  const PreprocessResult two = preprocess_scan(input, PreprocessOptions(), data.resolution, 2);
  EXPECT_EQ(one.summary.invalid, 1u);
  EXPECT_GE(one.summary.outliers, 1u);
  EXPECT_TRUE(same_bytes(one.cloud.points, two.cloud.points));
  EXPECT_TRUE(same_bytes(one.cloud.normals, two.cloud.normals));
  EXPECT_EQ(one.summary.brief(), two.summary.brief());
}

// ---- the stage ---------------------------------------------------------------------------------

Project simulated_project(const std::string& dir, const std::vector<SimulatedScan>& scans) {
  Project project;
  project.file = dir + "/project.yaml";
  project.directory = dir;
  project.name = "sphere";
  project.workspace = dir + "/work";
  for (const auto& scan : scans) {
    const std::string path = dir + "/scans/" + scan.name + ".ply";
    write_point_cloud(path, scan.cloud);
    project.scans.push_back(ScanEntry{scan.name, path, std::nullopt});
  }
  project.stages = YAML::Load("preprocess:\n  voxel_size: auto*2\n");
  return project;
}

TEST(PreprocessStage, WritesByteIdenticalOutputsAndSummary) {
  const SphereScans& data = sphere_scans();
  const std::string dir = test::scratch_dir("preprocess_stage");
  const std::vector<SimulatedScan> scans(data.scans.begin(), data.scans.begin() + 3);
  const Project project = simulated_project(dir, scans);
  const Workspace ws(project.workspace);
  const auto stage = make_preprocess_stage();
  EXPECT_EQ(stage->name(), "preprocess");
  ASSERT_EQ(stage->inputs(project, ws).size(), 3u);
  // What later stages read (the clouds, the summary), then each scan's survey and record.
  const std::vector<std::string> outputs = stage->outputs(project, ws);
  ASSERT_EQ(outputs.size(), 10u);
  EXPECT_EQ(outputs[3], ws.file("preprocess", "summary.yaml"));
  EXPECT_EQ(outputs[4], ws.file("preprocess", "survey/" + scans[0].name + ".yaml"));
  EXPECT_EQ(outputs[5], ws.file("preprocess", "scans/" + scans[0].name + ".yaml"));

  std::vector<std::string> digests[2];
  for (int run = 0; run < 2; ++run) {
    std::filesystem::remove_all(ws.root());  // nothing of the first run to reuse
    StageContext context;
    context.project = &project;
    context.workspace = &ws;
    context.threads = run + 1;
    stage->run(context);
    for (const auto& out : outputs) digests[run].push_back(sha256_file(out));
    EXPECT_EQ(context.metrics["scans"].as<int>(), 3);
    ASSERT_EQ(context.summary.size(), 2u);
    EXPECT_NE(context.summary[0].find("3 scans"), std::string::npos) << context.summary[0];
  }
  EXPECT_EQ(digests[0], digests[1]);

  const YAML::Node summary = YAML::LoadFile(outputs[3]);
  ASSERT_EQ(summary["scans"].size(), 3u);
  std::vector<double> resolutions;
  for (const auto& s : summary["scans"]) resolutions.push_back(s["resolution"].as<double>());
  std::sort(resolutions.begin(), resolutions.end());
  EXPECT_DOUBLE_EQ(summary["resolution"].as<double>(), resolutions[1]);  // the median of three
  EXPECT_EQ(summary["units"].as<std::string>(), "m");
  for (size_t i = 0; i < 3; ++i) {
    const YAML::Node s = summary["scans"][i];
    EXPECT_EQ(s["name"].as<std::string>(), scans[i].name);
    EXPECT_DOUBLE_EQ(s["voxel_size"].as<double>(), 2 * summary["resolution"].as<double>());
    const PointCloud written = read_point_cloud(outputs[i]);
    EXPECT_EQ(written.size(), s["points_out"].as<size_t>());
    EXPECT_TRUE(written.has_normals());
    EXPECT_EQ(s["points_in"].as<size_t>(), scans[i].cloud.size());
  }
}

// Sphere scans noisier than their sampling: the project's resolution is the noise's scale, so
// preprocess makes a second pass.
std::vector<SimulatedScan> noisy_sphere_scans() {
  const SphereScans& data = sphere_scans();
  const TriangleMesh mesh = make_shape(Shape::kSphere, data.params);
  ScannerRig rig;
  rig.ring_views = 4;
  rig.rows = 120;
  rig.cols = 160;
  rig.seed = 7;
  rig.noise_sigma = 1.5 * data.resolution;
  return simulate_scans(mesh, rig);
}

// What a stage's run or job gets here.
StageContext context_for(const Project& project, const Workspace& ws, int threads,
                         const ProgressSink* progress = nullptr) {
  StageContext context;
  context.project = &project;
  context.workspace = &ws;
  context.threads = threads;
  context.progress = progress;
  return context;
}

std::vector<std::string> file_digests(const std::vector<std::string>& files) {
  std::vector<std::string> out;
  for (const auto& f : files) out.push_back(sha256_file(f));
  return out;
}

TEST(PreprocessStage, JobsPerScanAndTheirJoinWriteWhatRunWrites) {
  const std::vector<SimulatedScan> scans = noisy_sphere_scans();
  const std::string dir = test::scratch_dir("preprocess_jobs");
  Project project = simulated_project(dir, scans);
  const auto stage = make_preprocess_stage();
  const auto steps = stage->scan_steps(project);
  ASSERT_EQ(steps.size(), 3u);

  const Workspace ws(project.workspace);
  StageContext context = context_for(project, ws, 2);
  stage->run(context);
  const std::vector<std::string> outputs = stage->outputs(project, ws);
  const std::vector<std::string> expected = file_digests(outputs);
  const YAML::Node summary = YAML::LoadFile(outputs[scans.size()]);
  ASSERT_GT(summary["resolution"].as<double>(), 1.5 * summary["spacing"].as<double>())
      << "the scans must be noisy enough for the pass at the noise's scale";

  // The same project as jobs: each step for every scan (scans in another order each time, one
  // thread), then the join.
  Project jobs = project;
  jobs.workspace = dir + "/jobs";
  const Workspace jws(jobs.workspace);
  StageContext job = context_for(jobs, jws, 1);
  for (size_t step = 0; step < steps.size(); ++step) {
    if (steps[step].reads_every_scan) stage->gather_scan_step(job, step);
    for (size_t k = 0; k < scans.size(); ++k) {
      const size_t i = (k * 3 + step) % scans.size();
      stage->run_scan_step(job, step, jobs.scans[i]);
    }
  }
  // The pass at the spacing is kept for the next step only: not an output.
  EXPECT_TRUE(file_exists(jws.file("preprocess", "at_spacing/" + scans[0].name + ".ply")));
  const std::vector<std::string> job_outputs = stage->outputs(jobs, jws);
  for (const auto& o : job_outputs) EXPECT_EQ(o.find("at_spacing"), std::string::npos) << o;
  stage->join_scans(job);
  EXPECT_EQ(file_digests(job_outputs), expected);
  EXPECT_EQ(job.metrics["resolution"].as<double>(), context.metrics["resolution"].as<double>());
  EXPECT_EQ(job.summary, context.summary);

  // A join after an option changed, without the jobs run again, names the stale record.
  jobs.stages = YAML::Load("preprocess:\n  voxel_size: auto*2\n  outlier_std_ratio: 2.5\n");
  try {
    stage->join_scans(job);
    ADD_FAILURE() << "a join of stale records succeeded";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("scans/" + scans[0].name + ".yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("run its steps again"), std::string::npos) << e.what();
  }
}

TEST(PreprocessStage, ARunReusesTheScansWhoseInputsDidNotChange) {
  const std::vector<SimulatedScan> scans = noisy_sphere_scans();
  const std::string dir = test::scratch_dir("preprocess_reuse");
  Project project = simulated_project(dir, scans);
  const auto stage = make_preprocess_stage();
  const Workspace ws(project.workspace);
  std::vector<ProgressEvent> events;
  const ProgressSink sink = [&](const ProgressEvent& e) { events.push_back(e); };
  const auto run = [&] {
    events.clear();
    StageContext context = context_for(project, ws, 2, &sink);
    stage->run(context);
    return file_digests(stage->outputs(project, ws));
  };
  const auto reused = [&] {
    for (const auto& e : events)
      if (e.task == "scans reused from the last run") return e.done;
    return size_t{0};
  };
  const std::vector<std::string> first = run();
  EXPECT_EQ(reused(), 0u);
  EXPECT_EQ(run(), first);
  EXPECT_EQ(reused(), scans.size());

  // Another outlier threshold: no cloud is reused; the surveys are, unchanged.
  const std::string survey = ws.file("preprocess", "survey/" + scans[0].name + ".yaml");
  const std::string before = read_text_file(survey);
  project.stages = YAML::Load("preprocess:\n  voxel_size: auto*2\n  outlier_std_ratio: 2.5\n");
  const std::vector<std::string> changed = run();
  EXPECT_EQ(reused(), 0u);
  EXPECT_EQ(read_text_file(survey), before);
  // And what it wrote is what a run from nothing writes.
  std::filesystem::remove_all(ws.root());
  EXPECT_EQ(run(), changed);
}

TEST(PreprocessStage, AFixedResolutionMakesEachScanDependOnItselfAlone) {
  const std::vector<SimulatedScan> scans = noisy_sphere_scans();
  const std::string dir = test::scratch_dir("preprocess_fixed");
  const std::string stages = "preprocess:\n  voxel_size: auto*2\n  resolution: 0.03\n";
  Project project = simulated_project(dir, scans);
  project.stages = YAML::Load(stages);
  const auto stage = make_preprocess_stage();
  const auto steps = stage->scan_steps(project);
  ASSERT_EQ(steps.size(), 3u);
  EXPECT_FALSE(steps[1].reads_every_scan);  // nor gathers every scan's files first
  EXPECT_FALSE(steps[2].reads_every_scan);
  EXPECT_TRUE(stage->scan_steps(simulated_project(dir + "/auto", scans))[1].reads_every_scan);

  // Every step of one scan before any of the next: each job reads its scan's files alone.
  Project jobs = project;
  jobs.workspace = dir + "/jobs";
  const Workspace jws(jobs.workspace);
  StageContext job = context_for(jobs, jws, 1);
  for (const auto& scan : jobs.scans)
    for (size_t step = 0; step < steps.size(); ++step) stage->run_scan_step(job, step, scan);
  stage->join_scans(job);
  const YAML::Node summary = YAML::LoadFile(jws.file("preprocess", "summary.yaml"));
  EXPECT_EQ(summary["resolution"].as<double>(), 0.03);
  EXPECT_DOUBLE_EQ(summary["scans"][0]["voxel_size"].as<double>(), 0.06);

  // run() writes the same bytes; a scan added afterwards leaves every other scan's cloud as it was.
  Project fewer = project;
  fewer.scans.pop_back();
  const Workspace ws(project.workspace);
  std::vector<ProgressEvent> events;
  const ProgressSink sink = [&](const ProgressEvent& e) { events.push_back(e); };
  StageContext context = context_for(fewer, ws, 2, &sink);
  stage->run(context);
  events.clear();
  context.project = &project;
  stage->run(context);
  EXPECT_EQ(file_digests(stage->outputs(project, ws)), file_digests(stage->outputs(jobs, jws)));
  size_t reused = 0;
  for (const auto& e : events)
    if (e.task == "scans reused from the last run") reused = e.done;
  EXPECT_EQ(reused, scans.size() - 1);
}

TEST(PreprocessStage, CropBoxCountsTheDroppedPointsInTheSummary) {
  const SphereScans& data = sphere_scans();
  const std::string dir = test::scratch_dir("preprocess_stage_crop");
  const std::vector<SimulatedScan> scans(data.scans.begin(), data.scans.begin() + 1);
  Project project = simulated_project(dir, scans);
  // The half of the scan (in its file frame) with x at least the mean x of its valid points.
  const PointCloud raw = read_point_cloud(project.scans[0].path);
  double mean_x = 0;
  size_t valid = 0;
  for (const auto& p : raw.points)
    if (is_valid_point(p)) mean_x += p.x(), ++valid;
  mean_x /= valid;
  size_t left = 0;  // valid points with x < mean_x: what the crop must drop
  for (const auto& p : raw.points) left += is_valid_point(p) && p.x() < mean_x;
  ASSERT_GT(left, 100u);
  ASSERT_LT(left, valid - 100);
  project.stages = YAML::Load("preprocess:\n  voxel_size: auto*2\n  crop_box: {min: [" +
                              format_number(mean_x) + ", -1e9, -1e9], max: [1e9, 1e9, 1e9]}\n");
  const Workspace ws(project.workspace);
  StageContext context;
  context.project = &project;
  context.workspace = &ws;
  make_preprocess_stage()->run(context);
  const YAML::Node summary = YAML::LoadFile(ws.file("preprocess", "summary.yaml"));
  EXPECT_EQ(summary["scans"][0]["cropped"].as<size_t>(), left);
  EXPECT_EQ(context.metrics["cropped"].as<size_t>(), left);
  for (const auto& p : read_point_cloud(ws.file("preprocess", scans[0].name + ".ply")).points)
    EXPECT_GE(p.x(), mean_x - 1e-6);  // voxel centroids of points with x >= mean_x
  // The same scan at georeferenced coordinates, read with a coordinate offset: the box is still
  // given in the file's coordinates, and crops the same points.
  const Eigen::Vector3d utm(558312.218, 5210000, 300);
  PlyData ply = cloud_to_ply(raw);
  for (int k = 0; k < 3; ++k) {
    PlyProperty& p = *ply.find("vertex")->find(std::string(1, "xyz"[k]));
    p.type = PlyType::kFloat64;
    for (double& v : p.values) v += utm[k];
  }
  for (auto& line : ply.obj_info)
    if (line.rfind("sensor_origin", 0) == 0) line = "sensor_origin 558312.218 5210000 300";  // was 0 0 0
  ASSERT_EQ(*raw.sensor.origin, Eigen::Vector3d::Zero());
  Project shifted = project;
  shifted.workspace = dir + "/work_utm";
  shifted.scans[0].path = dir + "/utm.ply";
  write_ply(shifted.scans[0].path, ply, PlyFormat::kBinaryLittleEndian);
  shifted.coordinate_offset.given = true;
  shifted.coordinate_offset.value = Eigen::Vector3d(558300, 5210000, 0);
  shifted.stages = YAML::Load("preprocess:\n  voxel_size: auto*2\n  crop_box: {min: [" +
                              format_number(mean_x + utm.x()) + ", -1e9, -1e9], max: [1e9, 1e9, 1e9]}\n");
  const Workspace ws_utm(shifted.workspace);
  StageContext utm_context;
  utm_context.project = &shifted;
  utm_context.workspace = &ws_utm;
  make_preprocess_stage()->run(utm_context);
  const YAML::Node utm_summary = YAML::LoadFile(ws_utm.file("preprocess", "summary.yaml"));
  EXPECT_EQ(utm_summary["scans"][0]["cropped"].as<size_t>(), left);
  EXPECT_EQ(utm_summary["coordinate_offset"][0].as<double>(), 558300.0);
  EXPECT_EQ(read_preprocess_offset(ws_utm), Eigen::Vector3d(558300, 5210000, 0));

  // Without a crop box the summary has no `cropped` key (summaries of such projects are unchanged).
  project.stages = YAML::Load("preprocess:\n  voxel_size: auto*2\n");
  make_preprocess_stage()->run(context);
  EXPECT_FALSE(YAML::LoadFile(ws.file("preprocess", "summary.yaml"))["scans"][0]["cropped"]);
}

TEST(PreprocessStage, EmptyScanIsAnErrorNamingTheFile) {
  const SphereScans& data = sphere_scans();
  const std::string dir = test::scratch_dir("preprocess_stage_empty");
  std::vector<SimulatedScan> scans(data.scans.begin(), data.scans.begin() + 2);
  for (auto& p : scans[1].cloud.points) p = Eigen::Vector3f(kNaN, kNaN, kNaN);
  const Project project = simulated_project(dir, scans);
  const Workspace ws(project.workspace);
  StageContext context;
  context.project = &project;
  context.workspace = &ws;
  try {
    make_preprocess_stage()->run(context);
    FAIL() << "expected a StageError";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find(project.scans[1].path), std::string::npos) << e.what();
  }
  EXPECT_FALSE(file_exists(ws.file("preprocess", "summary.yaml")));
}

// ---- the real bunny ------------------------------------------------------------------------------

// Area-weighted vertex normals of the reference mesh (faces as listed; the zipper mesh is
// oriented outward). Vertices no face uses (about 3 % of bun_zipper.ply) have no normal and are
// left out: as nearest neighbours they would count as disagreements.
void reference_normals(const PlyData& ply, std::vector<Eigen::Vector3f>* points,
                       std::vector<Eigen::Vector3f>* normals) {
  const PlyElement* v = ply.find("vertex");
  const PlyElement* f = ply.find("face");
  ASSERT_NE(v, nullptr);
  ASSERT_NE(f, nullptr);
  const PlyProperty *x = v->find("x"), *y = v->find("y"), *z = v->find("z");
  const PlyProperty* idx = f->find("vertex_indices");
  ASSERT_TRUE(x && y && z && idx);
  points->resize(v->count);
  for (size_t i = 0; i < v->count; ++i)
    (*points)[i] = Eigen::Vector3f(x->values[i], y->values[i], z->values[i]);
  std::vector<Eigen::Vector3d> sums(v->count, Eigen::Vector3d::Zero());
  for (size_t fi = 0; fi < f->count; ++fi) {
    const uint32_t b = idx->list_offsets[fi], e = idx->list_offsets[fi + 1];
    for (uint32_t k = b + 1; k + 1 < e; ++k) {  // fan triangulation of each polygon
      const int i0 = static_cast<int>(idx->values[b]), i1 = static_cast<int>(idx->values[k]),
                i2 = static_cast<int>(idx->values[k + 1]);
      const Eigen::Vector3d p0 = (*points)[i0].cast<double>();
      const Eigen::Vector3d c = ((*points)[i1].cast<double>() - p0).cross((*points)[i2].cast<double>() - p0);
      sums[i0] += c;
      sums[i1] += c;
      sums[i2] += c;
    }
  }
  std::vector<Eigen::Vector3f> used;
  normals->clear();
  for (size_t i = 0; i < v->count; ++i) {
    if (sums[i].norm() == 0) continue;
    used.push_back((*points)[i]);
    normals->push_back(sums[i].normalized().cast<float>());
  }
  *points = std::move(used);
}

TEST(PreprocessBunny, NormalsAgreeWithTheReconstruction) {
  const std::string bunny = test::bunny_dir();
  if (bunny.empty()) GTEST_SKIP() << "no bunny data (set SCAN2MESH_DATA)";
  const ConfFile conf = read_conf(bunny + "/bun.conf");
  ASSERT_EQ(conf.entries.size(), 10u);
  std::vector<Eigen::Vector3f> ref_points, ref_normals;
  reference_normals(read_ply(bunny + "/reconstruction/bun_zipper.ply"), &ref_points, &ref_normals);
  ASSERT_GT(ref_points.size(), 30000u);
  const KdTree tree(ref_points);

  std::vector<PointCloud> scans;
  std::vector<double> resolutions;
  for (const auto& entry : conf.entries) {
    scans.push_back(read_point_cloud(bunny + "/" + entry.file));
    ASSERT_TRUE(scans.back().grid.has_value()) << entry.file;
    resolutions.push_back(scan_resolution(scans.back(), 2));
  }
  std::sort(resolutions.begin(), resolutions.end());
  const double resolution = 0.5 * (resolutions[4] + resolutions[5]);  // as the stage takes it
  EXPECT_GT(resolution, 2e-4);
  EXPECT_LT(resolution, 1e-3);

  size_t total_in = 0, total_out = 0, total_agree = 0;
  for (size_t s = 0; s < scans.size(); ++s) {
    const PreprocessResult result = preprocess_scan(std::move(scans[s]), PreprocessOptions(), resolution, 2);
    const PointCloud& out = result.cloud;
    std::vector<Eigen::Vector3f> world(out.size());
    for (size_t i = 0; i < out.size(); ++i)
      world[i] = (conf.entries[s].pose * out.points[i].cast<double>()).cast<float>();
    std::vector<int> nearest;
    std::vector<float> d2;
    tree.knn(world.data(), world.size(), 1, &nearest, &d2, 2);
    size_t agree = 0;
    for (size_t i = 0; i < out.size(); ++i) {
      const Eigen::Vector3d n = conf.entries[s].pose.linear() * out.normals[i].cast<double>();
      agree += n.dot(ref_normals[nearest[i]].cast<double>()) > 0;
    }
    const double share = static_cast<double>(agree) / out.size();
    EXPECT_GE(share, 0.98) << conf.entries[s].file;
    std::printf(
        "[ bunny    ] %-12s %6zu -> %6zu points (%zu outliers), %.2f %% agree, %zu turned by grid, %.3f s\n",
        conf.entries[s].file.c_str(), result.summary.points_in, out.size(), result.summary.outliers,
        100.0 * share, result.summary.normals.flipped_by_reference, result.summary.seconds);
    total_in += result.summary.points_in;
    total_out += out.size();
    total_agree += agree;
  }
  std::printf("[ bunny    ] all: %zu -> %zu points, %.2f %% agree, resolution %.6g\n", total_in, total_out,
              100.0 * total_agree / total_out, resolution);
  EXPECT_GE(static_cast<double>(total_agree) / total_out, 0.98);
}

}  // namespace
}  // namespace s2m::preprocess
