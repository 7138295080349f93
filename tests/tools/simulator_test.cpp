// Tests of the virtual range scanner against the analytic shapes: points on the surface, only the
// visible side, grid and optics consistent, noise statistics, determinism, rig geometry.
#include "tools/simulator/simulator.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <memory>
#include <set>

namespace s2m {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;

struct TestObject {
  Shape shape;
  ShapeParams params;
  TriangleMesh mesh;
  double sag;           // measured tessellation sag: how far mesh points may lie from the surface
  double normal_error;  // largest angle between a face's normal and the true normal at its corners
};

const TestObject& object(Shape shape) {
  static std::vector<std::unique_ptr<TestObject>> cache(4);
  auto& slot = cache[static_cast<int>(shape)];
  if (!slot) {
    slot = std::make_unique<TestObject>();
    slot->shape = shape;
    slot->params = ShapeParams();
    // Fine enough that the sag is far below the noise the tests add, coarse enough to be quick.
    slot->params.max_relative_sag = shape == Shape::kSphere ? 1e-4 : 5e-4;
    slot->mesh = make_shape(shape, slot->params);
    slot->sag = measure_sag(slot->mesh, shape, slot->params);
    slot->normal_error = 0;
    for (const auto& f : slot->mesh.faces) {
      const auto& v = slot->mesh.vertices;
      const Eigen::Vector3d n = (v[f[1]] - v[f[0]]).cross(v[f[2]] - v[f[0]]).normalized();
      for (int k = 0; k < 3; ++k) {
        const double c = std::min(1.0, n.dot(shape_true_normal(shape, slot->params, v[f[k]])));
        slot->normal_error = std::max(slot->normal_error, std::acos(c));
      }
    }
  }
  return *slot;
}

// Ten views (ring, top, bottom) of a small image: every side of the object, quickly.
ScannerRig small_rig() {
  ScannerRig rig;
  rig.rows = 60;
  rig.cols = 80;
  rig.top_view = true;
  rig.bottom_view = true;
  return rig;
}

// Fewer views, for the tests that compare whole runs with each other.
ScannerRig few_views_rig() {
  ScannerRig rig = small_rig();
  rig.ring_views = 3;
  rig.bottom_view = false;
  return rig;
}

Eigen::Vector3d world_point(const SimulatedScan& s, size_t i) {
  return s.pose * s.cloud.points[i].cast<double>();
}

// Exact range along a scan-frame ray (unit dir from the origin) to a sphere of radius r centred
// at c (scan frame), or -1 on a miss.
double sphere_range(const Eigen::Vector3d& dir, const Eigen::Vector3d& c, double r) {
  const double b = dir.dot(c);
  const double disc = b * b - c.squaredNorm() + r * r;
  return disc < 0 ? -1 : b - std::sqrt(disc);
}

class SimulatorShapeTest : public ::testing::TestWithParam<Shape> {};

TEST_P(SimulatorShapeTest, NoiselessPointsLieOnTheAnalyticSurface) {
  const TestObject& obj = object(GetParam());
  const double size = shape_size(obj.shape, obj.params);
  const auto scans = simulate_scans(obj.mesh, small_rig());
  ASSERT_EQ(scans.size(), 10u);
  for (const auto& s : scans) {
    // Enough of the image sees the object for the check to mean something.
    ASSERT_GT(s.cloud.size(), 300u) << s.name;
    double worst = 0;
    for (size_t i = 0; i < s.cloud.size(); ++i)
      worst = std::max(worst, shape_distance(obj.shape, obj.params, world_point(s, i)));
    EXPECT_LE(worst, 1e-6 * size + obj.sag) << s.name;
  }
}

TEST_P(SimulatorShapeTest, SeesOnlyTheFacingSideWithinTheIncidenceLimit) {
  const TestObject& obj = object(GetParam());
  const ScannerRig rig = small_rig();
  const auto scans = simulate_scans(obj.mesh, rig);
  for (const auto& s : scans) {
    const Eigen::Vector3d scanner = s.pose.translation();
    size_t positive_z_normals = 0;
    for (size_t i = 0; i < s.cloud.size(); ++i) {
      ASSERT_LT(s.cloud.points[i].z(), 0.0f);  // in front of the scanner, which looks along -z
      const Eigen::Vector3d p = world_point(s, i);
      const Eigen::Vector3d ray = (p - scanner).normalized();
      const Eigen::Vector3d n = shape_true_normal(obj.shape, obj.params, p);
      ASSERT_LT(n.dot(ray), 0.0) << s.name << " point " << i;
      // The triangle's normal decided the cut; it is within normal_error of the true one.
      ASSERT_LE(std::acos(-n.dot(ray)), rig.max_incidence_deg * kDeg + obj.normal_error + 1e-9);
      const Eigen::Vector3d n_scan = s.pose.linear().transpose() * n;
      if (n_scan.z() > 0) ++positive_z_normals;
    }
    // Normals facing the scanner have positive z in the scan frame (Stanford's convention); only
    // grazing points near the image border may tilt past the image plane.
    EXPECT_GT(positive_z_normals, 0.95 * s.cloud.size()) << s.name;
  }
}

// Sphere tracing needs a true distance bound, so this runs on the shapes whose distance is exact
// (the torus is the one that hides parts of itself).
TEST(SimulatorTest, NoPointIsHiddenBehindAnotherPartOfTheSurface) {
  for (Shape shape : {Shape::kTorus, Shape::kSphere, Shape::kRoundedBox}) {
    const TestObject& obj = object(shape);
    const auto scans = simulate_scans(obj.mesh, small_rig());
    for (const auto& s : scans) {
      const Eigen::Vector3d o = s.pose.translation();
      for (size_t i = 0; i < s.cloud.size(); i += 3) {
        const Eigen::Vector3d p = world_point(s, i);
        const double length = (p - o).norm();
        const Eigen::Vector3d d = (p - o) / length;
        // Sphere tracing never steps over a surface; reaching p's neighbourhood means a clear line.
        double t = 0;
        bool blocked = false;
        while (t < length - 2e-3) {
          const double sd = shape_signed_distance(obj.shape, obj.params, o + t * d);
          if (sd < 1e-5) {
            blocked = true;
            break;
          }
          t += sd;
        }
        ASSERT_FALSE(blocked) << shape_name(shape) << " " << s.name << " point " << i
                              << " is behind a surface at range " << t << " < " << length;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllShapes, SimulatorShapeTest,
                         ::testing::Values(Shape::kSphere, Shape::kTorus, Shape::kRoundedBox, Shape::kBlob),
                         [](const ::testing::TestParamInfo<Shape>& info) { return shape_name(info.param); });

TEST(SimulatorTest, GridAndOpticsAreConsistent) {
  const TestObject& obj = object(Shape::kBlob);
  ScannerRig rig = small_rig();
  rig.dropout = 0.2;  // holes inside the object's silhouette too
  const auto scans = simulate_scans(obj.mesh, rig);
  const double focal = 0.5 * rig.rows / std::tan(0.5 * rig.fov_deg * kDeg);
  for (const auto& s : scans) {
    ASSERT_TRUE(s.cloud.grid.has_value());
    const RangeGrid& g = *s.cloud.grid;
    ASSERT_EQ(g.rows, rig.rows);
    ASSERT_EQ(g.cols, rig.cols);
    ASSERT_EQ(g.index.size(), static_cast<size_t>(rig.rows * rig.cols));
    ASSERT_TRUE(s.cloud.sensor.origin.has_value());
    EXPECT_EQ(*s.cloud.sensor.origin, Eigen::Vector3d::Zero());
    ASSERT_TRUE(s.cloud.sensor.view_direction.has_value());
    EXPECT_EQ(*s.cloud.sensor.view_direction, Eigen::Vector3d::UnitZ());
    EXPECT_FALSE(s.cloud.has_normals());
    std::vector<int> seen(s.cloud.size(), 0);
    int32_t last = -1;
    for (int r = 0; r < g.rows; ++r) {
      for (int c = 0; c < g.cols; ++c) {
        const int32_t id = g.at(r, c);
        if (id < 0) {
          ASSERT_EQ(id, -1);
          continue;
        }
        ASSERT_LT(static_cast<size_t>(id), s.cloud.size());
        ASSERT_GT(id, last);  // points are stored in row-major grid order
        last = id;
        ++seen[id];
        // The point lies on its cell's ray: pinhole with vertical fov, row 0 at the top.
        const Eigen::Vector3f& p = s.cloud.points[id];
        const double col = p.x() / -p.z() * focal + 0.5 * rig.cols - 0.5;
        const double row = 0.5 * rig.rows - 0.5 - p.y() / -p.z() * focal;
        ASSERT_NEAR(col, c, 1e-3);
        ASSERT_NEAR(row, r, 1e-3);
      }
    }
    for (size_t i = 0; i < seen.size(); ++i) ASSERT_EQ(seen[i], 1) << "point " << i;
  }
}

TEST(SimulatorTest, RangeNoiseHasTheRequestedSigma) {
  const TestObject& obj = object(Shape::kSphere);
  ScannerRig rig = small_rig();
  const auto clean = simulate_scans(obj.mesh, rig);
  rig.noise_sigma = 0.002;
  const auto noisy = simulate_scans(obj.mesh, rig);
  std::vector<double> residuals;
  for (size_t v = 0; v < clean.size(); ++v) {
    // Noise moves points along their rays and never changes which cells return.
    ASSERT_EQ(clean[v].cloud.grid->index, noisy[v].cloud.grid->index);
    for (size_t i = 0; i < clean[v].cloud.size(); ++i) {
      const Eigen::Vector3d a = clean[v].cloud.points[i].cast<double>(),
                            b = noisy[v].cloud.points[i].cast<double>();
      ASSERT_NEAR(a.normalized().dot(b.normalized()), 1.0, 1e-12);
      residuals.push_back(b.norm() - a.norm());
    }
  }
  const double n = static_cast<double>(residuals.size());
  ASSERT_GT(n, 5000);
  double mean = 0, var = 0, within = 0;
  for (double r : residuals) mean += r / n;
  for (double r : residuals) {
    var += (r - mean) * (r - mean) / (n - 1);
    if (std::abs(r) <= rig.noise_sigma) ++within;
  }
  EXPECT_NEAR(std::sqrt(var), rig.noise_sigma, 0.05 * rig.noise_sigma);
  EXPECT_NEAR(mean, 0.0, 4 * rig.noise_sigma / std::sqrt(n));
  EXPECT_NEAR(within / n, 0.6827, 0.02);  // Gaussian: 68 % within one sigma
}

TEST(SimulatorTest, NoisyRangesScatterAroundTheAnalyticRange) {
  const TestObject& obj = object(Shape::kSphere);
  ScannerRig rig = small_rig();
  rig.noise_sigma = 0.01;
  const auto scans = simulate_scans(obj.mesh, rig);
  std::vector<double> residuals;
  for (const auto& s : scans) {
    const Eigen::Vector3d centre_scan = s.pose.inverse() * Eigen::Vector3d::Zero();
    for (const auto& p : s.cloud.points) {
      const Eigen::Vector3d d = p.cast<double>().normalized();
      const double truth = sphere_range(d, centre_scan, obj.params.radius);
      ASSERT_GT(truth, 0);
      residuals.push_back(p.cast<double>().norm() - truth);
    }
  }
  const double n = static_cast<double>(residuals.size());
  double mean = 0, var = 0;
  for (double r : residuals) mean += r / n;
  for (double r : residuals) var += (r - mean) * (r - mean) / (n - 1);
  EXPECT_NEAR(std::sqrt(var), rig.noise_sigma, 0.05 * rig.noise_sigma);
  EXPECT_NEAR(mean, 0.0, 4 * rig.noise_sigma / std::sqrt(n) + 1e-3);  // + the facets' inward bias
}

TEST(SimulatorTest, DropoutRemovesTheRequestedShareOfReturns) {
  const TestObject& obj = object(Shape::kRoundedBox);
  ScannerRig rig = small_rig();
  const auto full = simulate_scans(obj.mesh, rig);
  rig.dropout = 0.3;
  const auto thinned = simulate_scans(obj.mesh, rig);
  double kept = 0, total = 0;
  for (size_t v = 0; v < full.size(); ++v) {
    const auto& a = *full[v].cloud.grid;
    const auto& b = *thinned[v].cloud.grid;
    for (size_t cell = 0; cell < a.index.size(); ++cell) {
      if (a.index[cell] < 0) {
        ASSERT_LT(b.index[cell], 0);  // dropout never creates returns
        continue;
      }
      ++total;
      if (b.index[cell] >= 0) {
        ++kept;
        ASSERT_EQ(full[v].cloud.points[a.index[cell]], thinned[v].cloud.points[b.index[cell]]);
      }
    }
  }
  EXPECT_NEAR(1 - kept / total, 0.3, 0.02);
}

TEST(SimulatorTest, TighterIncidenceLimitDropsGrazingReturns) {
  const TestObject& obj = object(Shape::kSphere);
  ScannerRig rig = small_rig();
  rig.max_incidence_deg = 45;
  const auto scans = simulate_scans(obj.mesh, rig);
  const auto wide = simulate_scans(obj.mesh, small_rig());
  for (size_t v = 0; v < scans.size(); ++v) {
    EXPECT_LT(scans[v].cloud.size(), wide[v].cloud.size());
    const Eigen::Vector3d o = scans[v].pose.translation();
    for (size_t i = 0; i < scans[v].cloud.size(); ++i) {
      const Eigen::Vector3d p = world_point(scans[v], i);
      ASSERT_LE(std::acos(p.normalized().dot((o - p).normalized())), 45 * kDeg + obj.normal_error + 1e-9);
    }
  }
  // On a sphere seen from distance D = 3r the visible cap ends where the ray is tangent; the
  // 80-degree limit keeps a ring just inside it: every point satisfies p.s >= r^2.
  for (const auto& s : wide) {
    const Eigen::Vector3d o = s.pose.translation();
    for (size_t i = 0; i < s.cloud.size(); ++i) ASSERT_GE(world_point(s, i).dot(o), 1.0 - 1e-3);
  }
}

TEST(SimulatorTest, StoredNormalsFaceTheScannerAndMatchTheSurface) {
  const TestObject& obj = object(Shape::kTorus);
  ScannerRig rig = small_rig();
  rig.store_normals = true;
  const auto scans = simulate_scans(obj.mesh, rig);
  for (const auto& s : scans) {
    ASSERT_TRUE(s.cloud.has_normals());
    for (size_t i = 0; i < s.cloud.size(); ++i) {
      const Eigen::Vector3d n = s.cloud.normals[i].cast<double>();
      ASSERT_NEAR(n.norm(), 1.0, 1e-6);
      ASSERT_GT(n.dot(-s.cloud.points[i].cast<double>()), 0.0);
      const Eigen::Vector3d truth =
          s.pose.linear().transpose() * shape_true_normal(obj.shape, obj.params, world_point(s, i));
      ASSERT_GT(n.dot(truth), std::cos(obj.normal_error) - 1e-6);
    }
  }
}

bool same_scans(const std::vector<SimulatedScan>& a, const std::vector<SimulatedScan>& b) {
  if (a.size() != b.size()) return false;
  for (size_t v = 0; v < a.size(); ++v) {
    if (a[v].name != b[v].name || !a[v].pose.isApprox(b[v].pose, 0.0)) return false;
    if (a[v].cloud.points != b[v].cloud.points || a[v].cloud.grid->index != b[v].cloud.grid->index)
      return false;
  }
  return true;
}

TEST(SimulatorTest, SameSeedSameScansOtherSeedOtherScans) {
  const TestObject& obj = object(Shape::kBlob);
  ScannerRig rig = few_views_rig();
  rig.noise_sigma = 0.003;
  rig.dropout = 0.1;
  rig.yaw_jitter_deg = 3;
  const auto a = simulate_scans(obj.mesh, rig);
  const auto b = simulate_scans(obj.mesh, rig);
  EXPECT_TRUE(same_scans(a, b));
  rig.seed = 2;
  const auto c = simulate_scans(obj.mesh, rig);
  EXPECT_FALSE(same_scans(a, c));
  for (size_t v = 0; v < a.size(); ++v) {
    EXPECT_NE(a[v].cloud.grid->index, c[v].cloud.grid->index) << a[v].name;  // other dropouts
    EXPECT_FALSE(a[v].pose.isApprox(c[v].pose, 1e-9)) << a[v].name;          // other jitter
  }
}

TEST(SimulatorTest, IdenticalForOneAndTwoThreads) {
  const TestObject& obj = object(Shape::kTorus);
  ScannerRig rig = few_views_rig();
  rig.noise_sigma = 0.002;
  rig.dropout = 0.05;
  const int before = omp_get_max_threads();
  omp_set_num_threads(1);
  const auto one = simulate_scans(obj.mesh, rig);
  omp_set_num_threads(2);
  const auto two = simulate_scans(obj.mesh, rig);
  omp_set_num_threads(before);
  EXPECT_TRUE(same_scans(one, two));
}

TEST(SimulatorTest, RingViewsAreWhereTheyShouldBe) {
  // A unit sphere moved off the origin: the rig aims at its bounding-box centre.
  TriangleMesh mesh = object(Shape::kSphere).mesh;
  const Eigen::Vector3d centre(0.5, -0.2, 0.1);
  for (auto& v : mesh.vertices) v += centre;
  ScannerRig rig;  // 8 views at 20 degrees, distance 3 x bounding radius = 3
  rig.top_view = true;
  rig.bottom_view = true;
  const auto poses = rig_view_poses(mesh, rig);
  ASSERT_EQ(poses.size(), 10u);
  const double c20 = std::cos(20 * kDeg), s20 = std::sin(20 * kDeg);
  struct Expected {
    int view;
    Eigen::Vector3d position, x_axis;
  };
  const Expected expected[] = {
      {0, centre + Eigen::Vector3d(3 * c20, 0, 3 * s20), {0, 1, 0}},   // on +x, image right = +y
      {2, centre + Eigen::Vector3d(0, 3 * c20, 3 * s20), {-1, 0, 0}},  // a quarter turn on, on +y
      {8, centre + Eigen::Vector3d(0, 0, 3), {1, 0, 0}},               // top: image up = +y
      {9, centre + Eigen::Vector3d(0, 0, -3), {-1, 0, 0}},             // bottom: image up = +y
  };
  for (const auto& e : expected) {
    const Eigen::Isometry3d& pose = poses[e.view];
    EXPECT_NEAR((pose.translation() - e.position).norm(), 0.0, 1e-9) << "view " << e.view;
    // The scanner looks along its -z, straight at the centre.
    EXPECT_NEAR((pose.linear().col(2) - (e.position - centre) / 3).norm(), 0.0, 1e-9) << "view " << e.view;
    EXPECT_NEAR((pose.linear().col(0) - e.x_axis).norm(), 0.0, 1e-9) << "view " << e.view;
    EXPECT_NEAR((pose.linear() * pose.linear().transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(pose.linear().determinant(), 1.0, 1e-12);
  }
  // Ring image up tilts toward world +z; the first scan frame is not the world frame.
  EXPECT_NEAR((poses[0].linear().col(1) - Eigen::Vector3d(-s20, 0, c20)).norm(), 0.0, 1e-9);
  EXPECT_GT(poses[0].translation().norm(), 1.0);
  // The centre projects to the image centre: it lies on the scan frame's -z axis.
  const Eigen::Vector3d c_scan = poses[3].inverse() * centre;
  EXPECT_NEAR(c_scan.head<2>().norm(), 0.0, 1e-9);
  EXPECT_NEAR(c_scan.z(), -3.0, 1e-9);
  rig.distance = 5;
  EXPECT_NEAR((rig_view_poses(mesh, rig)[0].translation() - centre).norm(), 5.0, 1e-9);
  rig.distance = 0.5;  // inside the object
  EXPECT_THROW(rig_view_poses(mesh, rig), std::invalid_argument);
}

TEST(SimulatorTest, YawJitterTurnsViewsAboutTheVerticalAxisWithinTheBound) {
  const TriangleMesh& mesh = object(Shape::kSphere).mesh;
  ScannerRig rig;
  const auto nominal = rig_view_poses(mesh, rig);
  rig.yaw_jitter_deg = 4;
  const auto jittered = rig_view_poses(mesh, rig);
  double largest = 0;
  for (size_t v = 0; v < nominal.size(); ++v) {
    const Eigen::Vector3d a = nominal[v].translation(), b = jittered[v].translation();
    EXPECT_NEAR(a.z(), b.z(), 1e-12);  // elevation unchanged
    EXPECT_NEAR(a.norm(), b.norm(), 1e-12);
    const double yaw = std::atan2(a.x() * b.y() - a.y() * b.x(), a.x() * b.x() + a.y() * b.y());
    EXPECT_LE(std::abs(yaw), 4 * kDeg + 1e-12);
    largest = std::max(largest, std::abs(yaw));
    // Still aimed at the centre.
    EXPECT_NEAR((jittered[v].linear().col(2) - b.normalized()).norm(), 0.0, 1e-9);
  }
  EXPECT_GT(largest, 0.5 * kDeg);
}

TEST(SimulatorTest, NamesSortInViewOrder) {
  EXPECT_EQ(view_names(3), (std::vector<std::string>{"view_00", "view_01", "view_02"}));
  const auto many = view_names(150);
  EXPECT_EQ(many[7], "view_007");
  EXPECT_TRUE(std::is_sorted(many.begin(), many.end()));
  ScannerRig rig = few_views_rig();
  rig.rows = 8;
  rig.cols = 8;
  const auto scans = simulate_scans(object(Shape::kSphere).mesh, rig);
  ASSERT_EQ(scans.size(), 4u);
  for (size_t v = 0; v < scans.size(); ++v) EXPECT_EQ(scans[v].name, view_names(4)[v]);
}

TEST(SimulatorTest, ScansFromGivenPosesUseThem) {
  const TestObject& obj = object(Shape::kSphere);
  // One scanner on the -y axis at distance 4, image up = world +z.
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // columns: x = +x, y = +z, z = -y (toward scanner)
  pose.translation() = Eigen::Vector3d(0, -4, 0);
  ScannerRig rig = small_rig();
  const auto scans = simulate_scans_from_poses(obj.mesh, rig, {pose});
  ASSERT_EQ(scans.size(), 1u);
  EXPECT_TRUE(scans[0].pose.isApprox(pose, 0.0));
  // The central pixel's ray hits the sphere's nearest point, 3 in front of the scanner.
  const int32_t id = scans[0].cloud.grid->at(rig.rows / 2, rig.cols / 2);
  ASSERT_GE(id, 0);
  EXPECT_NEAR(scans[0].cloud.points[id].z(), -3.0, 1e-3);
}

TEST(SimulatorTest, BadRigIsRejectedNamingTheField) {
  const TriangleMesh& mesh = object(Shape::kSphere).mesh;
  auto message = [&](ScannerRig rig) {
    try {
      simulate_scans(mesh, rig);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  ScannerRig rig;
  rig.rows = 0;
  EXPECT_NE(message(rig).find("rows"), std::string::npos);
  rig = ScannerRig();
  rig.fov_deg = 180;
  EXPECT_NE(message(rig).find("fov_deg"), std::string::npos);
  rig = ScannerRig();
  rig.dropout = 1;
  EXPECT_NE(message(rig).find("dropout"), std::string::npos);
  rig = ScannerRig();
  rig.ring_views = 0;
  EXPECT_NE(message(rig).find("ring_views"), std::string::npos);
  EXPECT_THROW(simulate_scans(TriangleMesh(), ScannerRig()), std::invalid_argument);
}

}  // namespace
}  // namespace s2m
