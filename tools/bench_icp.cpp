// Timing of one point-to-plane ICP iteration against the raw 1-NN KD-tree queries for the same
// points (one thread by default): the number docs/stages/pairwise_icp.md reports.
// Usage: bench_icp [points=40000] [threads=1] [repeats=7]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "pipeline/core/kdtree.h"
#include "stages/pairwise_icp/icp.h"

namespace {

double height(double x, double y) {
  return 0.25 * std::sin(2.1 * x + 0.5) * std::cos(1.7 * y - 0.3) + 0.15 * x * x * y - 0.1 * y * y * y;
}

Eigen::Vector3d normal(double x, double y) {
  const double fx = 0.25 * 2.1 * std::cos(2.1 * x + 0.5) * std::cos(1.7 * y - 0.3) + 0.3 * x * y;
  const double fy =
      -0.25 * 1.7 * std::sin(2.1 * x + 0.5) * std::sin(1.7 * y - 0.3) + 0.15 * x * x - 0.3 * y * y;
  return Eigen::Vector3d(-fx, -fy, 1.0).normalized();
}

s2m::PointCloud sample(int n, unsigned seed, const Eigen::Isometry3d& frame) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  s2m::PointCloud c;
  for (int i = 0; i < n; ++i) {
    const double x = u(rng), y = u(rng);
    c.points.push_back((frame * Eigen::Vector3d(x, y, height(x, y))).cast<float>());
    c.normals.push_back((frame.linear() * normal(x, y)).cast<float>());
  }
  return c;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 40000;
  const int threads = argc > 2 ? std::atoi(argv[2]) : 1;
  const int repeats = argc > 3 ? std::atoi(argv[3]) : 7;
  Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();
  offset.linear() = Eigen::AngleAxisd(0.02, Eigen::Vector3d(0.2, 0.3, 1).normalized()).toRotationMatrix();
  offset.translation() = Eigen::Vector3d(0.01, -0.005, 0.004);
  const s2m::PointCloud target = sample(n, 1, Eigen::Isometry3d::Identity());
  const s2m::PointCloud source = sample(n, 2, offset.inverse());
  const s2m::KdTree tree(target.points);
  const double resolution = s2m::median_spacing(target.points);

  // Raw queries: the same points the first ICP iteration asks for.
  std::vector<int> idx;
  std::vector<float> d2;
  std::vector<double> raw;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    tree.knn(source.points.data(), source.points.size(), 1, &idx, &d2, threads);
    raw.push_back(seconds_since(t0));
  }

  // ICP with no early stop: (time of K+1 iterations - time of 1) / K leaves out the set-up and the
  // final evaluation, which align() does once per call.
  s2m::icp::IcpOptions o;
  o.metric = s2m::icp::Metric::kPointToPlane;
  o.transformation_epsilon = s2m::Length::Absolute(0);
  o.rotation_epsilon_deg = 0;
  o.euclidean_fitness_epsilon = 0;
  o.max_correspondence_distance = s2m::Length::Auto(10);
  const int k = 10;
  std::vector<double> per_iteration;
  for (int r = 0; r < repeats; ++r) {
    double t[2];
    for (int pass = 0; pass < 2; ++pass) {
      o.max_iterations = pass == 0 ? 1 : k + 1;
      const s2m::icp::IcpSettings s = s2m::icp::resolve(o, resolution, threads);
      const auto t0 = std::chrono::steady_clock::now();
      const auto res = s2m::icp::align(source, target, tree, Eigen::Isometry3d::Identity(), s);
      t[pass] = seconds_since(t0);
      if (res.iterations != o.max_iterations) std::fprintf(stderr, "unexpected early stop\n");
    }
    per_iteration.push_back((t[1] - t[0]) / k);
  }
  const double q = median(raw), it = median(per_iteration);
  std::printf("points %d, threads %d, resolution %.5g\n", n, threads, resolution);
  std::printf("raw knn(1):              %8.3f ms  (%.0f ns/query)\n", q * 1e3, q * 1e9 / n);
  std::printf("point-to-plane iteration: %8.3f ms  (%.2fx raw knn)\n", it * 1e3, it / q);
  return 0;
}
