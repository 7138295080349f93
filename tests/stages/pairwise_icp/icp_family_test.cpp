// The ICP family on simulated range scans with a known answer: neighbouring views of a bumpy blob,
// started from 20 seeded perturbations (5 degrees about a random axis through the source's
// centroid, and 0.05 x the scan's extent along a random direction) of the true relative pose.
// The point metrics must recover the truth, generalized ICP and NDT must converge from every start
// point-to-plane converges from, and registration to a mesh must land on each scan's true pose.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "pipeline/core/conf.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/scan_io.h"
#include "stages/pairwise_icp/icp.h"
#include "stages/preprocess/preprocess.h"
#include "tests/bumpy_blob.h"
#include "tests/stages/pairwise_icp/surface.h"
#include "tests/stages/registration/scan_set.h"
#include "tests/test_support.h"
#include "tools/simulator/lidar.h"
#include "tools/simulator/scenes.h"
#include "tools/simulator/shapes.h"

namespace s2m::icp {
namespace {

using test::angle_error_deg;
using test::translation_error;

constexpr int kStarts = 20;
constexpr double kStartRotationDeg = 5.0;
constexpr double kStartTranslationShare = 0.05;  // of the source scan's bounding-box diagonal
constexpr double kMaxAngleDeg = 0.05;
constexpr double kMaxTranslationResolutions = 0.1;

// The scanned object: a blob with 120 bumps.
const TriangleMesh& object() {
  static const TriangleMesh mesh = test::bumpy_blob();
  return mesh;
}

// Eight ring views and one from above of it, range noise 0.1 x resolution.
const test::ScanSet& scans() {
  static const test::ScanSet set = [] {
    // make_scan_set sets the noise to 0.1 x the resolution the rig gives.
    return test::make_scan_set("bumpy_blob", object(), test::nine_view_rig(0), 0.1, 2);
  }();
  return set;
}

struct Pair {
  const PointCloud* source;
  const PointCloud* target;
  Eigen::Isometry3d truth;  // source -> target
  std::unique_ptr<KdTree> tree;
  double extent = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // of the source, in the target frame
};

Pair make_pair(int source, int target) {
  const test::ScanSet& s = scans();
  Pair p;
  p.source = &s.clouds[source];
  p.target = &s.clouds[target];
  p.truth = s.poses[target].inverse() * s.poses[source];
  p.tree = std::make_unique<KdTree>(p.target->points);
  Eigen::AlignedBox3d box;
  for (const auto& q : p.source->points) {
    box.extend(q.cast<double>());
    p.centroid += p.truth * q.cast<double>();
  }
  p.centroid /= static_cast<double>(p.source->size());
  p.extent = box.sizes().norm();
  return p;
}

// Start k: the truth moved by 5 degrees about a random axis through the source's centroid and by
// 0.05 x extent along a random direction.
Eigen::Isometry3d start(const Pair& p, int k) {
  std::mt19937_64 rng(1000 + static_cast<uint64_t>(k));
  std::normal_distribution<double> normal;
  const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
  const Eigen::Vector3d direction = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
  const Eigen::Isometry3d turn = Eigen::Translation3d(p.centroid) *
                                 Eigen::AngleAxisd(kStartRotationDeg * M_PI / 180, axis) *
                                 Eigen::Translation3d(-p.centroid);
  return Eigen::Translation3d(kStartTranslationShare * p.extent * direction) * turn * p.truth;
}

// The stage's defaults, with a correspondence distance that reaches from these starts (the
// perturbation moves points by up to ~10 resolutions) and decays to the default.
IcpOptions options(Metric metric) {
  IcpOptions o;
  o.metric = metric;
  o.max_iterations = 100;
  o.max_correspondence_distance = Length::Auto(15);
  o.correspondence_distance_decay = 0.85;
  return o;
}

bool recovered(const IcpResult& r, const Pair& p, double resolution) {
  return angle_error_deg(r.transform, p.truth) <= kMaxAngleDeg &&
         translation_error(r.transform, p.truth) <= kMaxTranslationResolutions * resolution;
}

std::string describe(const IcpResult& r, const Pair& p, double resolution) {
  return r.brief() + "; error " + std::to_string(angle_error_deg(r.transform, p.truth)) + " deg, " +
         std::to_string(translation_error(r.transform, p.truth) / resolution) + " x resolution";
}

// Whether a start led to the optimum ICP reaches from the truth itself (the same pose within
// 0.005 degrees and 0.01 x resolution): convergence, apart from the metric's own bias.
bool same_optimum(const IcpResult& r, const IcpResult& from_truth, double resolution) {
  return angle_error_deg(r.transform, from_truth.transform) <= 0.005 &&
         translation_error(r.transform, from_truth.transform) <= 0.01 * resolution;
}

class IcpFamily : public ::testing::TestWithParam<std::pair<int, int>> {};

TEST_P(IcpFamily, GeneralizedIcpRecoversTheTruthFromEveryStartPointToPlaneConvergesFrom) {
  const auto [source, target] = GetParam();
  const Pair p = make_pair(source, target);
  const double res = scans().resolution;
  const ResolvedIcpOptions plane = resolve(options(Metric::kPointToPlane), res, 2);
  const ResolvedIcpOptions gicp = resolve(options(Metric::kGeneralized), res, 2);
  const IcpResult plane_home = align(*p.source, *p.target, *p.tree, p.truth, plane);
  int plane_converged = 0;
  for (int k = 0; k < kStarts; ++k) {
    const Eigen::Isometry3d guess = start(p, k);
    const IcpResult a = align(*p.source, *p.target, *p.tree, guess, plane);
    const IcpResult b = align(*p.source, *p.target, *p.tree, guess, gicp);
    if (!same_optimum(a, plane_home, res)) continue;
    ++plane_converged;
    EXPECT_TRUE(recovered(b, p, res))
        << "start " << k << ": point_to_plane " << describe(a, p, res) << "; gicp " << describe(b, p, res);
  }
  EXPECT_EQ(plane_converged, kStarts);  // the starts are within the plane metric's reach
}

// NDT converges from every start point-to-plane converges from, to the pose it reaches from the
// truth itself; that pose is off the truth by the cells' discretisation: 0.03-0.09 degrees and
// 0.11-0.20 x resolution on these pairs at the default 4 x resolution cells, outside the 0.05
// degree / 0.1 x bound the point metrics meet (docs/stages/pairwise_icp.md).
constexpr double kNdtAngleDeg = 0.15;
constexpr double kNdtTranslationResolutions = 0.3;

TEST_P(IcpFamily, NdtConvergesFromEveryStartPointToPlaneConvergesFrom) {
  const auto [source, target] = GetParam();
  const Pair p = make_pair(source, target);
  const double res = scans().resolution;
  const ResolvedIcpOptions plane = resolve(options(Metric::kPointToPlane), res, 2);
  const ResolvedIcpOptions ndt = resolve(options(Metric::kNdt), res, 2);
  const IcpResult plane_home = align(*p.source, *p.target, *p.tree, p.truth, plane);
  const IcpResult ndt_home = align(*p.source, *p.target, *p.tree, p.truth, ndt);
  EXPECT_LE(angle_error_deg(ndt_home.transform, p.truth), kNdtAngleDeg) << describe(ndt_home, p, res);
  EXPECT_LE(translation_error(ndt_home.transform, p.truth), kNdtTranslationResolutions * res)
      << describe(ndt_home, p, res);
  for (int k = 0; k < kStarts; ++k) {
    const Eigen::Isometry3d guess = start(p, k);
    const IcpResult a = align(*p.source, *p.target, *p.tree, guess, plane);
    if (!same_optimum(a, plane_home, res)) continue;
    const IcpResult b = align(*p.source, *p.target, *p.tree, guess, ndt);
    EXPECT_TRUE(same_optimum(b, ndt_home, res)) << "start " << k << ": ndt " << describe(b, p, res)
                                                << "; from the truth " << describe(ndt_home, p, res);
  }
}

TEST_P(IcpFamily, NormalShootingRecoversTheTruthFromEveryStartClosestPointConvergesFrom) {
  const auto [source, target] = GetParam();
  const Pair p = make_pair(source, target);
  const double res = scans().resolution;
  // The default metric: point_to_plane's own bias on the curved top-view pair (0.11 x resolution)
  // would hide what the association does.
  const ResolvedIcpOptions closest = resolve(options(Metric::kSymmetric), res, 2);
  IcpOptions o = options(Metric::kSymmetric);
  o.association = Association::kNormalShooting;
  const ResolvedIcpOptions shooting = resolve(o, res, 2);
  const IcpResult closest_home = align(*p.source, *p.target, *p.tree, p.truth, closest);
  const IcpResult shooting_home = align(*p.source, *p.target, *p.tree, p.truth, shooting);
  for (int k = 0; k < kStarts; ++k) {
    const Eigen::Isometry3d guess = start(p, k);
    const IcpResult a = align(*p.source, *p.target, *p.tree, guess, closest);
    if (!same_optimum(a, closest_home, res)) continue;
    const IcpResult b = align(*p.source, *p.target, *p.tree, guess, shooting);
    EXPECT_TRUE(same_optimum(b, shooting_home, res)) << "start " << k << ": " << describe(b, p, res);
    EXPECT_TRUE(recovered(b, p, res)) << "start " << k << ": " << describe(b, p, res);
  }
}

// Projective association looks partners up in the target's range image (the projection preprocess
// fitted to the simulated pinhole grid) and must land within 0.02 degrees / 0.05 x resolution of
// closest-point association from the same start, and on the truth.
constexpr double kProjectiveAngleDeg = 0.02;
constexpr double kProjectiveTranslationResolutions = 0.05;

TEST_P(IcpFamily, ProjectiveLandsWhereClosestPointLandsFromEveryStart) {
  const auto [source, target] = GetParam();
  const Pair p = make_pair(source, target);
  ASSERT_TRUE(p.target->projection);
  EXPECT_EQ(p.target->projection->kind, SensorProjection::Kind::kRational);
  const double res = scans().resolution;
  const ResolvedIcpOptions closest = resolve(options(Metric::kSymmetric), res, 2);
  IcpOptions o = options(Metric::kSymmetric);
  o.association = Association::kProjective;
  const ResolvedIcpOptions projective = resolve(o, res, 2);
  int compared = 0;
  for (int k = 0; k < kStarts; ++k) {
    const Eigen::Isometry3d guess = start(p, k);
    const IcpResult a = align(*p.source, *p.target, *p.tree, guess, closest);
    if (!recovered(a, p, res)) continue;
    ++compared;
    const IcpResult b = align(*p.source, *p.target, *p.tree, guess, projective);
    EXPECT_LE(angle_error_deg(b.transform, a.transform), kProjectiveAngleDeg)
        << "start " << k << ": projective " << describe(b, p, res) << "; closest_point "
        << describe(a, p, res);
    EXPECT_LE(translation_error(b.transform, a.transform), kProjectiveTranslationResolutions * res)
        << "start " << k << ": projective " << describe(b, p, res) << "; closest_point "
        << describe(a, p, res);
    EXPECT_TRUE(recovered(b, p, res)) << "start " << k << ": " << describe(b, p, res);
  }
  EXPECT_EQ(compared, kStarts);  // closest-point association recovers the truth from every start
}

// Two frames of a 32-beam LiDAR 1.5 m apart in a street, delivered without their grid: preprocess
// finds the rings, and projective association lands within the same bound of closest-point
// association, from the truth and from 10 starts 1 degree / 0.2 m off it.
TEST(IcpProjective, LidarRingsWithoutAGridLandWhereClosestPointLands) {
  LidarModel lidar;
  lidar.no_return = NoReturn::kOmit;
  Eigen::Isometry3d a = Eigen::Isometry3d::Identity(), b = Eigen::Isometry3d::Identity();
  a.translation() = Eigen::Vector3d(40, 0, 1.8);
  b.translation() = Eigen::Vector3d(41.5, 0.2, 1.8);
  b.linear() = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const std::vector<SimulatedScan> frames = simulate_lidar(make_street(StreetParams()), lidar, {a, b});
  std::vector<PointCloud> clouds;
  for (const SimulatedScan& f : frames) {
    clouds.push_back(preprocess::preprocess_scan(f.cloud, preprocess::PreprocessOptions{}, 0, 2).cloud);
    ASSERT_TRUE(clouds.back().projection);
    EXPECT_EQ(clouds.back().projection->rows, lidar.beams);
  }
  const double res = preprocess::scan_resolution(clouds[1], 2);
  const Eigen::Isometry3d truth = b.inverse() * a;  // frame 0 -> frame 1
  const KdTree tree(clouds[1].points);
  const ResolvedIcpOptions closest = resolve(IcpOptions(), res, 2);
  IcpOptions o;
  o.association = Association::kProjective;
  const ResolvedIcpOptions projective = resolve(o, res, 2);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  for (int k = 0; k <= 10; ++k) {
    Eigen::Isometry3d guess = truth;
    if (k > 0) {
      const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
      const Eigen::Vector3d direction = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
      guess = Eigen::Translation3d(0.2 * direction) * Eigen::AngleAxisd(M_PI / 180, axis) * truth;
    }
    const IcpResult x = align(clouds[0], clouds[1], tree, guess, closest);
    const IcpResult y = align(clouds[0], clouds[1], tree, guess, projective);
    EXPECT_LE(angle_error_deg(y.transform, x.transform), kProjectiveAngleDeg) << "start " << k;
    EXPECT_LE(translation_error(y.transform, x.transform), kProjectiveTranslationResolutions * res)
        << "start " << k << ": projective " << y.brief() << "; closest_point " << x.brief();
  }
}

TEST(IcpProjective, TargetWithoutProjectionIsRefused) {
  const Pair p = make_pair(1, 0);
  PointCloud target = *p.target;
  target.projection.reset();
  IcpOptions o = options(Metric::kSymmetric);
  o.association = Association::kProjective;
  const ResolvedIcpOptions projective = resolve(o, scans().resolution, 2);
  EXPECT_THROW(align(*p.source, target, *p.tree, p.truth, projective), StageError);
}

TEST_P(IcpFamily, SymmetricRecoversTheTruthFromEveryStart) {
  const auto [source, target] = GetParam();
  const Pair p = make_pair(source, target);
  const double res = scans().resolution;
  const ResolvedIcpOptions symmetric = resolve(options(Metric::kSymmetric), res, 2);
  for (int k = 0; k < kStarts; ++k) {
    const IcpResult r = align(*p.source, *p.target, *p.tree, start(p, k), symmetric);
    EXPECT_TRUE(recovered(r, p, res)) << "start " << k << ": " << describe(r, p, res);
  }
}

// Neighbouring ring views (45 degrees apart) and a ring view against the view from above.
INSTANTIATE_TEST_SUITE_P(BumpyBlob, IcpFamily,
                         ::testing::Values(std::make_pair(1, 0), std::make_pair(4, 3), std::make_pair(2, 8)),
                         [](const auto& info) {
                           return "view" + std::to_string(info.param.first) + "_to_view" +
                                  std::to_string(info.param.second);
                         });

// Registration to a model: each scan against the mesh it was simulated from, point-to-plane to
// the closest points on the triangles. The partner is the true surface, so the fit is unbiased.
constexpr double kMeshAngleDeg = 0.02;
constexpr double kMeshTranslationResolutions = 0.05;

TEST(IcpToMesh, EveryScanLandsOnItsTruePoseAgainstTheMeshItWasSimulatedFrom) {
  const test::ScanSet& s = scans();
  const MeshClosestPoints mesh(object());
  const ResolvedIcpOptions o = resolve(options(Metric::kPointToPlane), s.resolution, 2);
  double worst_angle = 0, worst_translation = 0;
  int runs = 0;
  for (size_t v = 0; v < s.clouds.size(); ++v) {
    // Starts 0..19 for a ring view and the view from above, start 0 for the others.
    const int starts = (v == 1 || v == 8) ? kStarts : 1;
    Pair p;
    p.source = &s.clouds[v];
    p.truth = s.poses[v];
    Eigen::AlignedBox3d box;
    for (const auto& q : p.source->points) {
      box.extend(q.cast<double>());
      p.centroid += p.truth * q.cast<double>();
    }
    p.centroid /= static_cast<double>(p.source->size());
    p.extent = box.sizes().norm();
    for (int k = 0; k < starts; ++k) {
      const IcpResult r = align_to_mesh(*p.source, mesh, start(p, k), o);
      EXPECT_LE(angle_error_deg(r.transform, p.truth), kMeshAngleDeg)
          << s.names[v] << " start " << k << ": " << describe(r, p, s.resolution);
      EXPECT_LE(translation_error(r.transform, p.truth), kMeshTranslationResolutions * s.resolution)
          << s.names[v] << " start " << k << ": " << describe(r, p, s.resolution);
      EXPECT_GT(r.fitness, 0.95) << s.names[v];
      worst_angle = std::max(worst_angle, angle_error_deg(r.transform, p.truth));
      worst_translation = std::max(worst_translation, translation_error(r.transform, p.truth) / s.resolution);
      ++runs;
    }
  }
  std::printf("[ info ] %d registrations to the mesh: worst %.4f deg, %.4f x resolution\n", runs, worst_angle,
              worst_translation);
}

TEST(IcpToMesh, PartnersBeyondTheMeshBorderAreRejected) {
  // Half of a plane mesh: source points over the missing half find their closest point on the
  // border edge, and with reject_boundaries they pull nothing.
  TriangleMesh half;
  for (int y = 0; y <= 10; ++y)
    for (int x = 0; x <= 10; ++x) half.vertices.emplace_back(0.1 * x, 0.1 * y, 0);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 5; ++x) {
      const int a = y * 11 + x;
      half.faces.push_back({a, a + 1, a + 12});
      half.faces.push_back({a, a + 12, a + 11});
    }
  const MeshClosestPoints mesh(half);
  const Eigen::Vector3f queries[] = {{0.25f, 0.5f, 0.01f}, {0.8f, 0.5f, 0.0f}};
  std::vector<Eigen::Vector3f> points, normals;
  std::vector<float> d2;
  std::vector<uint8_t> border;
  mesh.closest(queries, 2, &points, &normals, &d2, &border);
  EXPECT_NEAR(points[0].x(), 0.25f, 1e-6f);
  EXPECT_NEAR(d2[0], 1e-4f, 1e-7f);
  EXPECT_NEAR(std::fabs(normals[0].z()), 1.0f, 1e-6f);
  EXPECT_EQ(border[0], 0);
  EXPECT_NEAR(points[1].x(), 0.5f, 1e-6f);  // on the border edge x = 0.5
  EXPECT_NEAR(d2[1], 0.09f, 1e-6f);
  EXPECT_EQ(border[1], 1);
}

// The real bunny scans against Stanford's own reconstruction, from bun.conf turned by 5 degrees
// about a random axis through each scan's centroid and moved by 5 mm: every scan lands within
// 0.05 degrees and 0.05 mm of where ICP started at bun.conf lands (bun.conf is itself a
// measurement, 0.1-0.2 degrees off the scans' best fit, so it is the reference start, not the
// truth).
TEST(IcpToMesh, BunnyScansReturnToWhereIcpFromBunConfLandsOnBunZipper) {
  const std::string bunny = test::bunny_dir();
  if (bunny.empty()) GTEST_SKIP() << "shared bunny data not found";
  const MeshClosestPoints zipper(read_mesh(bunny + "/reconstruction/bun_zipper.ply"));
  const ConfFile conf = read_conf(bunny + "/bun.conf");
  std::vector<PointCloud> raw;
  std::vector<Eigen::Isometry3d> poses;
  for (const auto& e : conf.entries) {
    raw.push_back(read_point_cloud(bunny + "/" + e.file));
    poses.push_back(e.pose);
  }
  const double resolution = test::project_resolution(raw, 2);
  const ResolvedIcpOptions o = resolve(options(Metric::kPointToPlane), resolution, 2);
  double worst_angle = 0, worst_mm = 0;
  for (size_t v = 0; v < raw.size(); ++v) {
    // Every 8th preprocessed point (~3,500 a scan): the closest-point queries on the 69,451
    // triangles are the cost, and this many pin the pose to well within the bounds.
    const PointCloud full =
        preprocess::preprocess_scan(raw[v], preprocess::PreprocessOptions{}, resolution, 2).cloud;
    PointCloud cloud;
    for (size_t i = 0; i < full.size(); i += 8) {
      cloud.points.push_back(full.points[i]);
      cloud.normals.push_back(full.normals[i]);
    }
    Pair p;
    p.source = &cloud;
    p.truth = poses[v];
    for (const auto& q : cloud.points) p.centroid += p.truth * q.cast<double>();
    p.centroid /= static_cast<double>(cloud.size());
    p.extent = 0.005 / kStartTranslationShare;  // start() moves by 5 mm
    const IcpResult home = align_to_mesh(cloud, zipper, poses[v], o);
    const IcpResult back = align_to_mesh(cloud, zipper, start(p, static_cast<int>(v)), o);
    const double angle = angle_error_deg(back.transform, home.transform);
    const double mm = 1000 * translation_error(back.transform, home.transform);
    EXPECT_LE(angle, 0.05) << conf.entries[v].file << ": " << back.brief();
    EXPECT_LE(mm, 0.05) << conf.entries[v].file << ": " << back.brief();
    worst_angle = std::max(worst_angle, angle);
    worst_mm = std::max(worst_mm, mm);
  }
  std::printf("[ info ] bunny scans to bun_zipper: worst %.4f deg, %.4f mm from ICP started at bun.conf\n",
              worst_angle, worst_mm);
}

}  // namespace
}  // namespace s2m::icp
