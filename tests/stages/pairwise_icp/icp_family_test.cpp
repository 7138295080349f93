// The ICP family on simulated range scans with a known answer: neighbouring views of a bumpy blob,
// started from 20 seeded perturbations (5 degrees about a random axis through the source's
// centroid, and 0.05 x the scan's extent along a random direction) of the true relative pose.
// Each metric must recover the truth, and generalized ICP must converge from every start
// point-to-plane converges from.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "stages/pairwise_icp/icp.h"
#include "tests/stages/pairwise_icp/surface.h"
#include "tests/stages/registration/scan_set.h"
#include "tests/test_support.h"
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

// Eight ring views and one from above of a blob with 120 bumps, range noise 0.1 x resolution.
const test::ScanSet& scans() {
  static const test::ScanSet set = [] {
    TriangleMesh mesh = make_shape(Shape::kBlob, shape_params_for_size(Shape::kBlob, 1.0));
    add_radial_bumps(&mesh, random_bumps(120, 0.06, 0.05, 0.12, 3));
    ScannerRig rig;
    rig.ring_views = 8;
    rig.elevation_deg = 25;
    rig.top_view = true;
    rig.rows = 120;
    rig.cols = 160;
    rig.seed = 5;
    return test::make_scan_set("bumpy_blob", mesh, rig, 0.1, 2);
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

}  // namespace
}  // namespace s2m::icp
