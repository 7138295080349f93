// Accuracy and completeness of a mesh against reference points: area-uniform sampling of the
// mesh, nearest reference point per sample (KD-tree), nearest surface point per reference point
// (CGAL AABB tree of the triangles, mesh_closest.h).
#include "pipeline/core/mesh_metrics.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "pipeline/core/errors.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh_closest.h"
#include "pipeline/core/parallel.h"

namespace s2m {

namespace {

void check_face_indices(const TriangleMesh& mesh) {
  const auto n = static_cast<int64_t>(mesh.vertices.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    for (const int32_t v : mesh.faces[f]) {
      if (v < 0 || v >= n) {
        throw Error("mesh face " + std::to_string(f) + " refers to vertex " + std::to_string(v) + " of " +
                    std::to_string(n));
      }
    }
  }
}

double face_area(const TriangleMesh& mesh, size_t f) {
  const auto& t = mesh.faces[f];
  const Eigen::Vector3d& a = mesh.vertices[t[0]];
  return 0.5 * (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a).norm();
}

// SplitMix64: a tiny generator with good mixing, so every sample can own a stream seeded from
// (seed, index) and the samples do not depend on how the loop is scheduled.
uint64_t splitmix64(uint64_t* state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

double unit_uniform(uint64_t* state) {
  // 53 random bits -> [0, 1).
  return static_cast<double>(splitmix64(state) >> 11) * 0x1.0p-53;
}


}  // namespace

double share_at_most(const std::vector<double>& values, double limit) {
  if (values.empty()) return 0.0;
  const size_t inside = std::count_if(values.begin(), values.end(), [&](double d) { return d <= limit; });
  return static_cast<double>(inside) / static_cast<double>(values.size());
}

DistanceStats distance_stats(std::vector<double> values) {
  DistanceStats s;
  s.count = values.size();
  if (values.empty()) return s;
  std::sort(values.begin(), values.end());
  double sum = 0;
  for (const double v : values) sum += v;
  const size_t n = values.size();
  s.mean = sum / static_cast<double>(n);
  s.median = (n % 2 == 1) ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
  const auto rank = static_cast<size_t>(std::ceil(0.95 * static_cast<double>(n)));
  s.p95 = values[std::clamp<size_t>(rank, 1, n) - 1];
  s.max = values.back();
  return s;
}

std::vector<Eigen::Vector3d> sample_mesh_surface(const TriangleMesh& mesh, size_t count, uint64_t seed) {
  check_face_indices(mesh);
  const size_t nf = mesh.faces.size();
  // Cumulative area in face order, summed sequentially: the same slices for any thread count.
  std::vector<double> cumulative(nf);
  double total = 0;
  for (size_t f = 0; f < nf; ++f) {
    total += face_area(mesh, f);
    cumulative[f] = total;
  }
  std::vector<Eigen::Vector3d> samples;
  if (count == 0 || !(total > 0)) return samples;
  samples.resize(count);
  const uint64_t base = seed * 0xD1B54A32D192ED03ULL;
  for (size_t k = 0; k < count; ++k) {
    uint64_t state = base ^ (static_cast<uint64_t>(k) * 0x9E3779B97F4A7C15ULL + 0x632BE59BD9B4E019ULL);
    splitmix64(&state);  // decorrelate neighbouring indices before the first draw
    const double slice = (static_cast<double>(k) + unit_uniform(&state)) / static_cast<double>(count);
    const double target = slice * total;
    // The first face whose cumulative area exceeds the target; zero-area faces are never chosen.
    size_t f = static_cast<size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), target) -
                                   cumulative.begin());
    if (f >= nf) f = nf - 1;
    while (f > 0 && cumulative[f] == cumulative[f - 1]) --f;  // only when target hit the very end
    const auto& t = mesh.faces[f];
    // Uniform point of the triangle: the square-root warp keeps the density constant.
    const double s = std::sqrt(unit_uniform(&state));
    const double r = unit_uniform(&state);
    samples[k] =
        (1.0 - s) * mesh.vertices[t[0]] + s * (1.0 - r) * mesh.vertices[t[1]] + s * r * mesh.vertices[t[2]];
  }
  return samples;
}

std::vector<double> distances_to_mesh(const TriangleMesh& mesh, const std::vector<Eigen::Vector3f>& queries,
                                      int threads) {
  check_face_indices(mesh);
  bool any_area = false;
  for (size_t f = 0; f < mesh.faces.size() && !any_area; ++f) any_area = face_area(mesh, f) > 0;
  if (!any_area || queries.empty())
    return std::vector<double>(queries.size(), std::numeric_limits<double>::infinity());
  return MeshClosestPoints(mesh).distances(queries, threads);
}

MeshMetrics mesh_metrics(const TriangleMesh& mesh, const std::vector<Eigen::Vector3f>& reference,
                         const MeshMetricsOptions& options, int threads) {
  MeshMetrics m;
  const std::vector<Eigen::Vector3d> samples = sample_mesh_surface(mesh, options.samples, options.seed);

  std::vector<double> accuracy(samples.size(), std::numeric_limits<double>::infinity());
  if (!samples.empty() && !reference.empty()) {
    std::vector<Eigen::Vector3f> queries(samples.size());
    for (size_t i = 0; i < samples.size(); ++i) queries[i] = samples[i].cast<float>();
    const KdTree tree(reference);
    std::vector<int> indices;
    std::vector<float> d2;
    tree.knn(queries.data(), queries.size(), 1, &indices, &d2, threads);
    for (size_t i = 0; i < samples.size(); ++i) accuracy[i] = std::sqrt(static_cast<double>(d2[i]));
  }
  m.accuracy_within = share_at_most(accuracy, options.tolerance);
  m.accuracy = distance_stats(std::move(accuracy));

  std::vector<double> completeness = distances_to_mesh(mesh, reference, threads);
  m.completeness_within = share_at_most(completeness, options.tolerance);
  m.completeness = distance_stats(std::move(completeness));
  return m;
}

}  // namespace s2m
