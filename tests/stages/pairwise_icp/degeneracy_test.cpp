// Tests of the degeneracy measure on analytic scenes with known answers: a plane (two slides and
// a spin free), a square tunnel (the slide along its axis free), a round pipe (slide and roll
// free), a room corner and simulated object scans (nothing free), its invariance to units and
// frames, and the pairwise_icp results that carry it.
#include "stages/pairwise_icp/degeneracy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "stages/pairwise_icp/icp.h"
#include "stages/pairwise_icp/pairwise_icp_stage.h"
#include "tools/simulator/shapes.h"
#include "tools/simulator/simulator.h"

namespace s2m::icp {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Adds jittered samples of the rectangle origin + a u + b v (a in [0, lu], b in [0, lv]) at
// `spacing`, with Gaussian noise of `noise` along the normal.
void add_rectangle(PointCloud* cloud, const Eigen::Vector3d& origin, const Eigen::Vector3d& u, double lu,
                   const Eigen::Vector3d& v, double lv, const Eigen::Vector3d& normal, double spacing,
                   double noise, std::mt19937* rng) {
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const int nu = static_cast<int>(std::round(lu / spacing)), nv = static_cast<int>(std::round(lv / spacing));
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      const Eigen::Vector3d p = origin + (i + 0.5 + jitter(*rng)) * spacing * u +
                                (j + 0.5 + jitter(*rng)) * spacing * v + noise * gauss(*rng) * normal;
      cloud->points.push_back(p.cast<float>());
      cloud->normals.push_back(normal.cast<float>());
    }
  }
}

enum class Scene { kPlane, kTunnel, kPipe, kCorner };

// A scene sampled at spacing 0.04 (noise 0.004); `shrink` trims the extent (the source lies inside
// the target); `frame` moves the whole scene, `scale` multiplies every length.
PointCloud make_scene(Scene scene, unsigned seed, double shrink,
                      const Eigen::Isometry3d& frame = Eigen::Isometry3d::Identity(), double scale = 1.0,
                      double normal_tilt = 0.0) {
  std::mt19937 rng(seed);
  const double h = 0.04, noise = 0.004;
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(), y = Eigen::Vector3d::UnitY(),
                        z = Eigen::Vector3d::UnitZ();
  PointCloud c;
  switch (scene) {
    case Scene::kPlane:  // z = 0, [-1, 1]^2
      add_rectangle(&c, Eigen::Vector3d(-1 + shrink, -1 + shrink, 0), x, 2 - 2 * shrink, y, 2 - 2 * shrink, z,
                    h, noise, &rng);
      break;
    case Scene::kTunnel: {  // square cross-section 1 x 1 about the x axis, x in [-3, 3]; normals inward
      const double x0 = -3 + 3 * shrink, len = 6 - 6 * shrink;
      add_rectangle(&c, Eigen::Vector3d(x0, -0.5, -0.5), x, len, z, 1, y, h, noise, &rng);
      add_rectangle(&c, Eigen::Vector3d(x0, 0.5, -0.5), x, len, z, 1, -y, h, noise, &rng);
      add_rectangle(&c, Eigen::Vector3d(x0, -0.5, -0.5), x, len, y, 1, z, h, noise, &rng);
      add_rectangle(&c, Eigen::Vector3d(x0, -0.5, 0.5), x, len, y, 1, -z, h, noise, &rng);
      break;
    }
    case Scene::kPipe: {  // radius 0.5 about the x axis, x in [-3, 3]
      std::uniform_real_distribution<double> jitter(-0.3, 0.3);
      std::normal_distribution<double> gauss(0.0, 1.0);
      const double x0 = -3 + 3 * shrink, len = 6 - 6 * shrink, r = 0.5;
      const int na = static_cast<int>(2 * kPi * r / h), nx = static_cast<int>(len / h);
      for (int i = 0; i < nx; ++i) {
        for (int j = 0; j < na; ++j) {
          const double a = (j + 0.5 + jitter(rng)) * 2 * kPi / na;
          const Eigen::Vector3d n(0, -std::cos(a), -std::sin(a));  // inward
          const Eigen::Vector3d p =
              Eigen::Vector3d(x0 + (i + 0.5 + jitter(rng)) * h, 0, 0) - r * n + noise * gauss(rng) * n;
          c.points.push_back(p.cast<float>());
          c.normals.push_back(n.cast<float>());
        }
      }
      break;
    }
    case Scene::kCorner: {  // floor and two walls of a room, 2 x 2 x 2, meeting at the origin
      const double a = shrink * 2, l = 2 - 2 * a;
      add_rectangle(&c, Eigen::Vector3d(a, a, 0), x, l, y, l, z, h, noise, &rng);
      add_rectangle(&c, Eigen::Vector3d(0, a, a), y, l, z, l, x, h, noise, &rng);
      add_rectangle(&c, Eigen::Vector3d(a, 0, a), x, l, z, l, y, h, noise, &rng);
      break;
    }
  }
  // Estimated normals are off by a small random tilt (std `normal_tilt` radians per axis).
  std::normal_distribution<double> tilt(0.0, normal_tilt > 0 ? normal_tilt : 1.0);
  for (size_t i = 0; i < c.size() && normal_tilt > 0; ++i) {
    const Eigen::Vector3d n = c.normals[i].cast<double>();
    c.normals[i] = (n + Eigen::Vector3d(tilt(rng), tilt(rng), tilt(rng))).normalized().cast<float>();
  }
  for (size_t i = 0; i < c.size(); ++i) {
    c.points[i] = (frame * (scale * c.points[i].cast<double>())).cast<float>();
    c.normals[i] = (frame.linear() * c.normals[i].cast<double>()).cast<float>();
  }
  return c;
}

const char* scene_name(Scene s) {
  switch (s) {
    case Scene::kPlane:
      return "plane";
    case Scene::kTunnel:
      return "tunnel";
    case Scene::kPipe:
      return "pipe";
    case Scene::kCorner:
      return "corner";
  }
  return "?";
}

// ICP of an independently sampled, smaller copy of the scene against it (the truth is the
// identity), and the constraint analysis of the result at the default threshold.
PairConstraint refine_and_analyse(const PointCloud& source, const PointCloud& target,
                                  const Eigen::Isometry3d& guess, IcpResult* result = nullptr) {
  const KdTree tree(target.points);
  const double resolution = median_spacing(target.points);
  const IcpOptions options;
  const IcpResult r = align(source, target, tree, guess, resolve(options, resolution));
  EXPECT_TRUE(r.has_plane_information);
  if (result) *result = r;
  return analyse_constraint(r.plane_information, r.information, options.degeneracy_ratio);
}

PairConstraint scene_constraint(Scene scene, const Eigen::Isometry3d& frame = Eigen::Isometry3d::Identity(),
                                double scale = 1.0, double normal_tilt = 0.0) {
  const PairConstraint c =
      refine_and_analyse(make_scene(scene, 2, 0.1, frame, scale, normal_tilt),
                         make_scene(scene, 1, 0.0, frame, scale, normal_tilt), Eigen::Isometry3d::Identity());
  std::printf(
      "%s (normal tilt %.3g): translation ratio %.3g along [%.3f %.3f %.3f], rotation ratio %.3g about [%.3f "
      "%.3f %.3f]\n",
      scene_name(scene), normal_tilt, c.translation_ratio, c.translation_weakest.x(),
      c.translation_weakest.y(), c.translation_weakest.z(), c.rotation_ratio, c.rotation_weakest.x(),
      c.rotation_weakest.y(), c.rotation_weakest.z());
  for (const WeakDirection& w : c.weak) std::printf("  weak: %s, ratio %.3g\n", describe(w).c_str(), w.ratio);
  return c;
}

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::min(1.0, std::fabs(a.normalized().dot(b.normalized())))) * 180.0 / kPi;
}

TEST(Degeneracy, PlaneFreesTwoSlidesAndTheSpinAboutItsNormal) {
  const PairConstraint c = scene_constraint(Scene::kPlane);
  ASSERT_TRUE(c.assessed);
  EXPECT_TRUE(c.degenerate);
  ASSERT_EQ(c.weak.size(), 3u);
  EXPECT_EQ(c.weak[0].kind, "translation");
  EXPECT_EQ(c.weak[1].kind, "translation");
  EXPECT_EQ(c.weak[2].kind, "rotation");
  EXPECT_GT(angle_deg(c.weak[0].direction, Eigen::Vector3d::UnitZ()), 88.0);
  EXPECT_GT(angle_deg(c.weak[1].direction, Eigen::Vector3d::UnitZ()), 88.0);
  EXPECT_LT(angle_deg(c.weak[2].direction, Eigen::Vector3d::UnitZ()), 2.0);
  EXPECT_LT(c.translation_ratio, 1e-3);
  EXPECT_LT(c.rotation_ratio, 1e-3);
  // The weak translations span the plane.
  EXPECT_LT(std::fabs(c.weak[0].direction.dot(c.weak[1].direction)), 1e-6);
}

TEST(Degeneracy, SquareTunnelFreesOnlyTheSlideAlongItsAxis) {
  const PairConstraint c = scene_constraint(Scene::kTunnel);
  ASSERT_TRUE(c.assessed);
  EXPECT_TRUE(c.degenerate);
  ASSERT_EQ(c.weak.size(), 1u);
  EXPECT_EQ(c.weak[0].kind, "translation");
  EXPECT_LT(angle_deg(c.weak[0].direction, Eigen::Vector3d::UnitX()), 3.0);
  EXPECT_LT(c.translation_ratio, 1e-3);
  // The square cross-section holds the roll: a quarter of its displacement is along the walls' normals.
  EXPECT_GT(c.rotation_ratio, 0.1);
  // The sliding motion is the translation along the axis, with no rotation (the tunnel is symmetric).
  EXPECT_LT(c.weak[0].motion.head<3>().norm(), 1e-3);
  EXPECT_GT(std::fabs(c.weak[0].motion(3)), 0.99);
}

TEST(Degeneracy, RoundPipeFreesTheSlideAndTheRollAboutItsAxis) {
  const PairConstraint c = scene_constraint(Scene::kPipe);
  ASSERT_TRUE(c.assessed);
  ASSERT_EQ(c.weak.size(), 2u);
  EXPECT_EQ(c.weak[0].kind, "translation");
  EXPECT_EQ(c.weak[1].kind, "rotation");
  EXPECT_LT(angle_deg(c.weak[0].direction, Eigen::Vector3d::UnitX()), 3.0);
  EXPECT_LT(angle_deg(c.weak[1].direction, Eigen::Vector3d::UnitX()), 3.0);
}

TEST(Degeneracy, RoomCornerIsNotDegenerate) {
  const PairConstraint c = scene_constraint(Scene::kCorner);
  ASSERT_TRUE(c.assessed);
  EXPECT_FALSE(c.degenerate);
  EXPECT_TRUE(c.weak.empty());
  EXPECT_GT(c.translation_ratio, 0.1);
  EXPECT_GT(c.rotation_ratio, 0.1);
}

TEST(Degeneracy, RatiosDoNotDependOnUnitsOrFrame) {
  const PairConstraint base = scene_constraint(Scene::kTunnel);
  const Eigen::Isometry3d frame =
      Eigen::Translation3d(40, -25, 7) * Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 1.0, -0.4).normalized());
  // Millimetres instead of metres, the scene 50 units from the origin and turned.
  const PairConstraint moved = scene_constraint(Scene::kTunnel, frame, 1000.0);
  ASSERT_TRUE(moved.degenerate);
  ASSERT_EQ(moved.weak.size(), 1u);
  EXPECT_NEAR(moved.translation_ratio, base.translation_ratio, 1e-4);
  EXPECT_NEAR(moved.rotation_ratio, base.rotation_ratio, 0.02 * base.rotation_ratio);
  EXPECT_LT(angle_deg(moved.weak[0].direction, frame.linear() * Eigen::Vector3d::UnitX()), 3.0);
}

TEST(Degeneracy, HandComputedPlane) {
  // Four points of the plane z = 0 at (+-1, +-1) with normal +z: the fit sees a translation along
  // z in full (share 1) and a tilt about x or y in full (n . (w x q) = w . (q x n), |q x n| = |q|,
  // and a tilt moves the points only along z); it sees nothing of the in-plane slides and spin.
  Matrix6d a = Matrix6d::Zero(), p = Matrix6d::Zero();
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  for (const double sx : {-1.0, 1.0}) {
    for (const double sy : {-1.0, 1.0}) {
      const Eigen::Vector3d q(sx + 3.0, sy - 2.0, 0.0);  // off the origin: the analysis recentres
      Vector6d j;
      j << q.cross(n), n;
      a += j * j.transpose();
      Eigen::Matrix<double, 3, 6> g;
      Eigen::Matrix3d qx;
      qx << 0, -q.z(), q.y(), q.z(), 0, -q.x(), -q.y(), q.x(), 0;
      g << -qx, Eigen::Matrix3d::Identity();
      p += g.transpose() * g;
    }
  }
  const PairConstraint c = analyse_constraint(a, p, 0.01);
  ASSERT_TRUE(c.assessed);
  EXPECT_NEAR(c.centre.x(), 3.0, 1e-12);
  EXPECT_NEAR(c.centre.y(), -2.0, 1e-12);
  EXPECT_NEAR(c.translation_ratio, 0.0, 1e-12);
  EXPECT_NEAR(c.rotation_ratio, 0.0, 1e-12);
  ASSERT_EQ(c.weak.size(), 3u);
  // The spin about the normal through the centroid (3, -2, 0): motion (w, c x w) about the origin.
  const Vector6d& spin = c.weak[2].motion;
  EXPECT_NEAR(std::fabs(spin(2)), spin.norm() / std::sqrt(1 + 9 + 4), 1e-9);
  const Eigen::Vector3d w = spin.head<3>();
  EXPECT_LT((spin.tail<3>() - c.centre.cross(w)).norm(), 1e-9);
  // With a threshold of 0, nothing is weak.
  EXPECT_FALSE(analyse_constraint(a, p, 0.0).degenerate);
}

TEST(Degeneracy, SimulatedObjectScansAreNotDegenerate) {
  // Eight views, neighbours 45 degrees apart, around the bumpy 5 cm blob that stands in for the
  // bunny in the registration tests (120 bumps and dents of up to 6 % of the radius).
  TriangleMesh mesh = make_shape(Shape::kBlob, shape_params_for_size(Shape::kBlob, 0.05));
  add_radial_bumps(&mesh, random_bumps(120, 0.06, 0.05, 0.12, 3));
  ScannerRig rig;
  rig.ring_views = 8;
  rig.rows = 120;
  rig.cols = 160;
  rig.noise_sigma = 5e-5;
  rig.store_normals = true;
  rig.seed = 5;
  const std::vector<SimulatedScan> scans = simulate_scans(mesh, rig);
  double worst_t = 1, worst_r = 1;
  for (size_t i = 0; i < scans.size(); ++i) {
    const SimulatedScan& s = scans[(i + 1) % scans.size()];
    const SimulatedScan& t = scans[i];
    const Eigen::Isometry3d truth = t.pose.inverse() * s.pose;
    IcpResult r;
    const PairConstraint c = refine_and_analyse(s.cloud, t.cloud, truth, &r);
    ASSERT_TRUE(c.assessed);
    EXPECT_FALSE(c.degenerate) << "pair " << i;
    worst_t = std::min(worst_t, c.translation_ratio);
    worst_r = std::min(worst_r, c.rotation_ratio);
  }
  std::printf("blob neighbours: smallest translation ratio %.3g, smallest rotation ratio %.3g\n", worst_t,
              worst_r);
}

TEST(Degeneracy, NoisyNormalsKeepSlidesBelowTheThreshold) {
  // Normals estimated from noisy points are tilted; 3 degrees of tilt (a coarse PCA normal) leaves a
  // share of ~tilt^2 = 3e-3 on a slide, still under the default 0.01.
  for (const Scene scene : {Scene::kPlane, Scene::kTunnel}) {
    const PairConstraint c = scene_constraint(scene, Eigen::Isometry3d::Identity(), 1.0, 3.0 * kPi / 180);
    EXPECT_TRUE(c.degenerate) << scene_name(scene);
    EXPECT_LT(c.translation_ratio, IcpOptions().degeneracy_ratio) << scene_name(scene);
  }
}

TEST(Degeneracy, RefinePairsMarksTheTunnelPairAndKeepsItAccepted) {
  // The stage's refine_pairs on a tunnel pair and a room-corner pair: the first degenerate along
  // x with its weak direction written into the PairResult, the second not; both accepted.
  const std::vector<PointCloud> clouds = {
      make_scene(Scene::kTunnel, 1, 0.0), make_scene(Scene::kTunnel, 2, 0.1),
      make_scene(Scene::kCorner, 3, 0.0), make_scene(Scene::kCorner, 4, 0.1)};
  const std::vector<std::string> names = {"t0", "t1", "c0", "c1"};
  std::vector<PairResult> initial(2);
  initial[0].source = "t1";
  initial[0].target = "t0";
  initial[1].source = "c1";
  initial[1].target = "c0";
  for (PairResult& p : initial) {
    p.accepted = true;
    p.method = "given";
  }
  const PairSetRefinement r =
      refine_pairs(clouds, names, initial, IcpOptions{}, median_spacing(clouds[0].points), 1);
  ASSERT_EQ(r.pairs.size(), 2u);
  const PairResult& tunnel = r.pairs[0];
  EXPECT_TRUE(tunnel.accepted) << tunnel.reason;
  EXPECT_TRUE(tunnel.has_plane_information);
  ASSERT_TRUE(tunnel.constraint.degenerate);
  ASSERT_EQ(tunnel.constraint.weak.size(), 1u);
  EXPECT_EQ(tunnel.constraint.weak[0].kind, "translation");
  EXPECT_LT(angle_deg(tunnel.constraint.weak[0].direction, Eigen::Vector3d::UnitX()), 3.0);
  EXPECT_EQ(describe(tunnel.constraint.weak[0]), "translation along [1.00 0.00 0.00]");
  const PairResult& corner = r.pairs[1];
  EXPECT_TRUE(corner.accepted) << corner.reason;
  EXPECT_TRUE(corner.constraint.assessed);
  EXPECT_FALSE(corner.constraint.degenerate);
}

TEST(Degeneracy, OptionIsDeclaredAndChecked) {
  IcpOptions o;
  o.degeneracy_ratio = 1.5;
  EXPECT_THROW(check_options(o), StageError);
  o.degeneracy_ratio = 0.0;
  EXPECT_NO_THROW(check_options(o));
}

}  // namespace
}  // namespace s2m::icp
