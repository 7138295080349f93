// Timing of the pose-graph relaxation on simulated rings (odometry + random loop closures, a few of
// them false) of 100 and 1,000 scans: the numbers docs/stages/global_relaxation.md reports.
// Usage: bench_pose_graph [threads=1] [sizes...=100 1000]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "pipeline/core/math.h"
#include "pipeline/core/spanning_tree.h"
#include "stages/global_relaxation/pose_graph.h"

namespace {

using s2m::Matrix6d;

Eigen::Isometry3d motion(const Eigen::Vector3d& rotation, const Eigen::Vector3d& translation) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (rotation.norm() > 0)
    t.linear() = Eigen::AngleAxisd(rotation.norm(), rotation.normalized()).toRotationMatrix();
  t.translation() = translation;
  return t;
}

// Open3D-style information of 100 points in a 10 cm cube (the target scan's overlap).
Matrix6d cube_information(std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-0.05, 0.05);
  Matrix6d info = Matrix6d::Zero();
  for (int k = 0; k < 100; ++k) {
    const Eigen::Vector3d q(u(*rng), u(*rng), u(*rng));
    Eigen::Matrix<double, 3, 6> g;
    g.leftCols<3>() << 0, q.z(), -q.y(), -q.z(), 0, q.x(), q.y(), -q.x(), 0;
    g.rightCols<3>() = Eigen::Matrix3d::Identity();
    info += g.transpose() * g;
  }
  return info;
}

struct Errors {
  double rotation_deg = 0;
  double translation = 0;
};

Errors max_errors(const std::vector<std::optional<Eigen::Isometry3d>>& poses,
                  const std::vector<Eigen::Isometry3d>& truth) {
  Errors e;
  for (size_t i = 0; i < poses.size(); ++i) {
    if (!poses[i]) continue;
    e.rotation_deg =
        std::max(e.rotation_deg, s2m::rotation_angle_deg((truth[i].inverse() * *poses[i]).rotation()));
    e.translation = std::max(e.translation, (poses[i]->translation() - truth[i].translation()).norm());
  }
  return e;
}

void run(int n, int threads, int false_closures) {
  constexpr double kResolution = 1e-3;
  std::mt19937 rng(42 + n);
  std::normal_distribution<double> g(0.0, 1.0);
  // Scans 5 cm apart along a ring, looking inwards, slightly tilted.
  const double radius = 0.05 * n / (2 * M_PI);
  std::vector<Eigen::Isometry3d> truth;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    truth.push_back(motion(Eigen::Vector3d(0.05 * g(rng), 0, a),
                           Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), 0)));
  }
  const Eigen::Isometry3d first_inv = truth[0].inverse();
  for (auto& p : truth) p = first_inv * p;

  s2m::relax::PoseGraph graph;
  for (int i = 0; i < n; ++i) graph.scans.push_back("scan" + std::to_string(i));
  const auto add = [&](int s, int t, double rot_deg, double trans, double weight,
                       const Eigen::Isometry3d& extra) {
    s2m::relax::RelaxEdge e;
    e.source = s;
    e.target = t;
    const Eigen::Isometry3d noise = motion(Eigen::Vector3d(g(rng), g(rng), g(rng)) * rot_deg * M_PI / 180,
                                           Eigen::Vector3d(g(rng), g(rng), g(rng)) * trans);
    e.transform = extra * noise * truth[t].inverse() * truth[s];
    // Normalised as graph_from_pairs does: / (median inliers x sigma^2).
    e.information = cube_information(&rng) / (100 * kResolution * kResolution);
    e.weight = weight;
    graph.edges.push_back(e);
  };
  for (int i = 0; i + 1 < n; ++i) add(i, i + 1, 0.1, 2e-4, 1.0, Eigen::Isometry3d::Identity());
  std::uniform_int_distribution<int> pick(0, n - 1);
  const int closures = n / 5;
  for (int k = 0; k < closures; ++k) {
    const int a = pick(rng);
    const int b = std::min(n - 1, a + 2 + pick(rng) % 8);  // a nearby scan: overlapping views
    if (b - a < 2) continue;
    add(a, b, 0.1, 2e-4, 0.5, Eigen::Isometry3d::Identity());
  }
  add(n - 1, 0, 0.1, 2e-4, 0.5, Eigen::Isometry3d::Identity());
  for (int k = 0; k < false_closures; ++k) {
    const int a = pick(rng);
    const int b = (a + 3) % n;
    add(a, b, 0, 0, 0.2, motion(Eigen::Vector3d(0, 0.5, 0), Eigen::Vector3d(0.05, 0, 0)));
  }

  const auto start = std::chrono::steady_clock::now();
  const s2m::relax::RelaxResult r = s2m::relax::relax(graph, s2m::relax::RelaxOptions{}, {}, threads);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const Errors before = max_errors(r.initial_poses, truth);
  const Errors after = max_errors(r.poses, truth);
  std::printf(
      "%5d scans %5zu edges (%d false) threads %d: wall %.3f s (ceres %.3f s, %zu solves, %d iterations), "
      "pruned %zu; max error spanning tree %.3f deg %.2f mm -> relaxed %.4f deg %.3f mm; %s/%s\n",
      n, graph.edges.size(), false_closures, threads, wall, r.seconds, r.solves.size(), r.iterations,
      r.pruned.size(), before.rotation_deg, before.translation * 1e3, after.rotation_deg,
      after.translation * 1e3, r.linear_solver.c_str(), r.sparse_library.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  const int threads = argc > 1 ? std::atoi(argv[1]) : 1;
  std::vector<int> sizes;
  for (int i = 2; i < argc; ++i) sizes.push_back(std::atoi(argv[i]));
  if (sizes.empty()) sizes = {100, 1000};
  for (int n : sizes) {
    run(n, threads, 0);
    run(n, threads, std::max(1, n / 100));
  }
  return 0;
}
