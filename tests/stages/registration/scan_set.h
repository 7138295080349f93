// Test data and measures for the end-to-end registration tests: simulated scans of an analytic shape,
// preprocessed like the pipeline does, their ground-truth overlaps, and the errors of pair results.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "pipeline/core/kdtree.h"
#include "pipeline/core/math.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/point_cloud.h"
#include "pipeline/core/spanning_tree.h"
#include "stages/preprocess/preprocess.h"
#include "tools/simulator/simulator.h"

namespace s2m::test {

// A set of scans as the registration stages see them.
struct ScanSet {
  std::string label;
  std::vector<std::string> names;
  std::vector<PointCloud> raw;           // simulated scans in their own frames (grid, sensor)
  std::vector<PointCloud> clouds;        // preprocessed: voxel-downsampled, oriented normals
  std::vector<Eigen::Isometry3d> poses;  // ground truth, scan -> world
  double resolution = 0;                 // project resolution: median of the raw scans' resolutions
  double noise_sigma = 0;                // range noise of the simulation, scan units
  double simulate_seconds = 0;
  double preprocess_seconds = 0;
};

inline double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

// The project resolution: median of the scans' own median spacings (as the preprocess stage does).
inline double project_resolution(const std::vector<PointCloud>& raw, int threads) {
  std::vector<double> r;
  for (const auto& c : raw) r.push_back(preprocess::scan_resolution(c, threads));
  return median_of(r);
}

// Preprocesses every raw scan with default options against the project resolution.
inline void preprocess_all(ScanSet* set, int threads) {
  set->clouds.clear();
  for (const auto& c : set->raw)
    set->clouds.push_back(
        preprocess::preprocess_scan(c, preprocess::PreprocessOptions{}, set->resolution, threads).cloud);
}

// Simulates the rig on `mesh` with range noise `noise_factor` x the scans' resolution:
// a noise-free pass measures the resolution the rig gives, the real pass adds the noise. Then
// preprocesses every scan with default options.
inline ScanSet make_scan_set(const std::string& label, const TriangleMesh& mesh, ScannerRig rig,
                             double noise_factor, int threads) {
  ScanSet set;
  set.label = label;
  const auto t0 = std::chrono::steady_clock::now();
  rig.noise_sigma = 0;
  {
    std::vector<PointCloud> clean;
    for (auto& s : simulate_scans(mesh, rig)) clean.push_back(std::move(s.cloud));
    rig.noise_sigma = noise_factor * project_resolution(clean, threads);
  }
  for (auto& s : simulate_scans(mesh, rig)) {
    set.names.push_back(s.name);
    set.raw.push_back(std::move(s.cloud));
    set.poses.push_back(s.pose);
  }
  set.noise_sigma = rig.noise_sigma;
  set.resolution = project_resolution(set.raw, threads);
  const auto t1 = std::chrono::steady_clock::now();
  preprocess_all(&set, threads);
  set.simulate_seconds = std::chrono::duration<double>(t1 - t0).count();
  set.preprocess_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  return set;
}

// The same on an analytic shape.
inline ScanSet make_scan_set(const std::string& label, Shape shape, const ShapeParams& params, ScannerRig rig,
                             double noise_factor, int threads) {
  return make_scan_set(label, make_shape(shape, params), rig, noise_factor, threads);
}

// Applies a rigid motion to a raw scan: points, normals and the sensor description.
inline PointCloud moved_scan(const PointCloud& in, const Eigen::Isometry3d& x) {
  PointCloud out = in;
  for (auto& p : out.points) p = (x * p.cast<double>()).cast<float>();
  for (auto& n : out.normals) n = (x.linear() * n.cast<double>()).cast<float>();
  if (out.sensor.origin) out.sensor.origin = x * *out.sensor.origin;
  if (out.sensor.view_direction) out.sensor.view_direction = x.linear() * *out.sensor.view_direction;
  return out;
}

// A random rigid motion: uniform rotation (unit quaternion), translation in [-2, 2]^3.
inline Eigen::Isometry3d random_motion(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  x.linear() = q.toRotationMatrix();
  x.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng));
  return x;
}

// The true source -> target transform: T = P_t^-1 P_s.
inline Eigen::Isometry3d true_relative(const ScanSet& set, size_t s, size_t t) {
  return set.poses[t].inverse() * set.poses[s];
}

// True overlap of the pair (s, t): the share of the SOURCE's preprocessed points that lie within
// 2 x resolution of the target's preprocessed points under the ground-truth poses.
inline std::vector<std::vector<double>> true_overlaps(const ScanSet& set, int threads) {
  const size_t n = set.clouds.size();
  std::vector<std::vector<double>> share(n, std::vector<double>(n, 1.0));
  const float limit = static_cast<float>(4.0 * set.resolution * set.resolution);
  for (size_t t = 0; t < n; ++t) {
    const KdTree tree(set.clouds[t].points);
    for (size_t s = 0; s < n; ++s) {
      if (s == t) continue;
      const Eigen::Isometry3f x = true_relative(set, s, t).cast<float>();
      std::vector<Eigen::Vector3f> moved;
      for (const auto& p : set.clouds[s].points) moved.push_back(x * p);
      std::vector<int> idx;
      std::vector<float> d2;
      tree.knn(moved.data(), moved.size(), 1, &idx, &d2, threads);
      const auto inside = std::count_if(d2.begin(), d2.end(), [&](float d) { return d <= limit; });
      share[s][t] = static_cast<double>(inside) / static_cast<double>(moved.size());
    }
  }
  return share;
}

inline size_t index_of(const ScanSet& set, const std::string& name) {
  return static_cast<size_t>(std::find(set.names.begin(), set.names.end(), name) - set.names.begin());
}

// How far a pair's transform is from the truth: the rotation angle of T_est T_true^-1, and the
// displacement of the source's centroid (where the data is, so a tiny rotation error does not
// count again as a translation error at the scanner origin, ~3 shape radii away). The translation
// difference at the source frame's origin is kept for the report.
struct PairError {
  size_t source = 0, target = 0;
  double rotation_deg = 0;
  double translation = 0;         // at the source's centroid, scan units
  double origin_translation = 0;  // |t_est - t_true|, scan units
};
inline PairError pair_error(const ScanSet& set, const PairResult& p) {
  PairError e;
  e.source = index_of(set, p.source);
  e.target = index_of(set, p.target);
  const Eigen::Isometry3d truth = true_relative(set, e.source, e.target);
  e.rotation_deg = rotation_angle_deg(p.transform.linear() * truth.linear().transpose());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& q : set.clouds[e.source].points) centroid += q.cast<double>();
  centroid /= static_cast<double>(std::max<size_t>(set.clouds[e.source].size(), 1));
  e.translation = (p.transform * centroid - truth * centroid).norm();
  e.origin_translation = (p.transform.translation() - truth.translation()).norm();
  return e;
}

}  // namespace s2m::test
