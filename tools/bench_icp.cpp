// Timing of one ICP iteration against the raw 1-NN KD-tree queries for the same points (one thread
// by default): the number docs/stages/pairwise_icp.md reports. On an analytic surface
// (point-to-plane), or on a real pair of preprocessed scans started at their pose in a Stanford
// .conf (the default symmetric metric, boundary rejection included). BENCH_ICP_METRIC
// (point_to_point, point_to_plane, symmetric, gicp, ndt) chooses another metric and
// BENCH_ICP_ASSOCIATION (closest_point, normal_shooting, projective) another association.
// Usage: bench_icp [points=40000] [threads=1] [repeats=7]
//        bench_icp --pair SOURCE.ply TARGET.ply POSES.conf [threads=1] [repeats=7]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "pipeline/core/conf.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/scan_io.h"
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

// The pose of the scan whose file name (without folder and extension) is `stem`.
Eigen::Isometry3d conf_pose(const s2m::ConfFile& conf, const std::string& stem) {
  for (const auto& e : conf.entries)
    if (std::filesystem::path(e.file).stem().string() == stem) return e.pose;
  throw std::runtime_error("no pose for " + stem + " in the .conf");
}

int main(int argc, char** argv) try {
  const bool pair = argc > 1 && std::string(argv[1]) == "--pair";
  if (pair && argc < 5) {
    std::fprintf(stderr, "usage: bench_icp --pair SOURCE.ply TARGET.ply POSES.conf [threads] [repeats]\n");
    return 2;
  }
  const int first = pair ? 5 : 1;  // index of the first numeric argument
  const int n_arg = !pair && argc > 1 ? std::atoi(argv[1]) : 40000;
  const int threads = argc > first + (pair ? 0 : 1) ? std::atoi(argv[first + (pair ? 0 : 1)]) : 1;
  const int repeats = argc > first + (pair ? 1 : 2) ? std::atoi(argv[first + (pair ? 1 : 2)]) : 7;
  Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();
  offset.linear() = Eigen::AngleAxisd(0.02, Eigen::Vector3d(0.2, 0.3, 1).normalized()).toRotationMatrix();
  offset.translation() = Eigen::Vector3d(0.01, -0.005, 0.004);
  s2m::PointCloud target, source;
  Eigen::Isometry3d start = Eigen::Isometry3d::Identity();
  if (pair) {
    source = s2m::read_point_cloud(argv[2]);
    target = s2m::read_point_cloud(argv[3]);
    const s2m::ConfFile conf = s2m::read_conf(argv[4]);
    start = conf_pose(conf, std::filesystem::path(argv[3]).stem().string()).inverse() *
            conf_pose(conf, std::filesystem::path(argv[2]).stem().string());
  } else {
    target = sample(n_arg, 1, Eigen::Isometry3d::Identity());
    source = sample(n_arg, 2, offset.inverse());
  }
  const int n = static_cast<int>(source.size());
  const s2m::KdTree tree(target.points);
  const double resolution = s2m::median_spacing(target.points);
  std::vector<Eigen::Vector3f> queries(source.size());
  for (size_t i = 0; i < source.size(); ++i) queries[i] = start.cast<float>() * source.points[i];

  // Raw queries: the same points the first ICP iteration asks for.
  std::vector<int> idx;
  std::vector<float> d2;
  std::vector<double> raw;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    tree.knn(queries.data(), queries.size(), 1, &idx, &d2, threads);
    raw.push_back(seconds_since(t0));
  }

  // ICP with no early stop: (time of K+1 iterations - time of 1) / K leaves out the set-up and the
  // final evaluation, which align() does once per call.
  s2m::icp::IcpOptions o;
  if (!pair) {
    o.metric = s2m::icp::Metric::kPointToPlane;
    o.max_correspondence_distance = s2m::Length::Auto(10);
  }
  std::string metric_name = pair ? "symmetric" : "point_to_plane";
  if (const char* m = std::getenv("BENCH_ICP_METRIC")) {
    const std::pair<const char*, s2m::icp::Metric> names[] = {
        {"point_to_point", s2m::icp::Metric::kPointToPoint},
        {"point_to_plane", s2m::icp::Metric::kPointToPlane},
        {"symmetric", s2m::icp::Metric::kSymmetric},
        {"gicp", s2m::icp::Metric::kGeneralized},
        {"ndt", s2m::icp::Metric::kNdt}};
    bool known = false;
    metric_name = m;
    for (const auto& [name, metric] : names) {
      if (metric_name == name) o.metric = metric, known = true;
    }
    if (!known) throw std::runtime_error(std::string("BENCH_ICP_METRIC: unknown metric '") + m + "'");
  }
  if (const char* a = std::getenv("BENCH_ICP_ASSOCIATION")) {
    const std::pair<const char*, s2m::icp::Association> names[] = {
        {"closest_point", s2m::icp::Association::kClosestPoint},
        {"normal_shooting", s2m::icp::Association::kNormalShooting},
        {"projective", s2m::icp::Association::kProjective}};
    bool known = false;
    for (const auto& [name, association] : names) {
      if (std::string(a) == name) o.association = association, known = true;
    }
    if (!known)
      throw std::runtime_error(std::string("BENCH_ICP_ASSOCIATION: unknown association '") + a + "'");
    metric_name += std::string(", ") + a;
  }
  o.transformation_epsilon = s2m::Length::Absolute(0);
  o.rotation_epsilon_deg = 0;
  o.euclidean_fitness_epsilon = 0;
  const int k = 10;
  std::vector<double> per_iteration;
  for (int r = 0; r < repeats; ++r) {
    double t[2];
    for (int pass = 0; pass < 2; ++pass) {
      o.max_iterations = pass == 0 ? 1 : k + 1;
      const s2m::icp::ResolvedIcpOptions s = s2m::icp::resolve(o, resolution, threads);
      const auto t0 = std::chrono::steady_clock::now();
      const auto res = s2m::icp::align(source, target, tree, start, s);
      t[pass] = seconds_since(t0);
      if (res.iterations != o.max_iterations) std::fprintf(stderr, "unexpected early stop\n");
    }
    per_iteration.push_back((t[1] - t[0]) / k);
  }
  const double q = median(raw), it = median(per_iteration);
  std::printf("points %d, threads %d, resolution %.5g\n", n, threads, resolution);
  std::printf("raw knn(1):              %8.3f ms  (%.0f ns/query)\n", q * 1e3, q * 1e9 / n);
  std::printf("%s iteration: %8.3f ms  (%.2fx raw knn)\n", metric_name.c_str(), it * 1e3, it / q);
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_icp: %s\n", e.what());
  return 2;
}
