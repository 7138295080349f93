// The MLS signed distance of oriented points and its narrow-band mesh (see mls.h).
#include "stages/surface/mls.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "pipeline/core/errors.h"
#include "stages/surface/level_set.h"

namespace s2m::surface {

namespace {

constexpr const char* kStage = "surface";

}  // namespace

MlsFunction::MlsFunction(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                         double kernel_radius, int neighbors)
    : points_(points), normals_(normals), tree_(points), inv_h2_(1.0 / (kernel_radius * kernel_radius)),
      k_(std::min<int>(neighbors, static_cast<int>(points.size()))) {}

void MlsFunction::evaluate(const std::vector<Eigen::Vector3d>& at, std::vector<double>* values, int threads) const {
  std::vector<Eigen::Vector3f> queries(at.size());
  for (size_t i = 0; i < at.size(); ++i) queries[i] = at[i].cast<float>();
  std::vector<int> nn;
  std::vector<float> d2;
  tree_.knn(queries.data(), queries.size(), k_, &nn, &d2, threads);
  values->resize(at.size());
  const size_t k = static_cast<size_t>(k_);
  const long long n = static_cast<long long>(at.size());
#pragma omp parallel for num_threads(std::max(1, threads)) schedule(static)
  for (long long qi = 0; qi < n; ++qi) {
    const size_t q = static_cast<size_t>(qi);
    const Eigen::Vector3d x = at[q];
    // Weights relative to the nearest point's, so far from the data they do not all underflow.
    const double nearest = (x - points_[nn[q * k]].cast<double>()).squaredNorm();
    double sum = 0, weights = 0;
    for (size_t j = 0; j < k; ++j) {
      const int i = nn[q * k + j];
      if (i < 0) break;
      const Eigen::Vector3d d = x - points_[i].cast<double>();
      const double w = std::exp(-(d.squaredNorm() - nearest) * inv_h2_);
      sum += w * normals_[i].cast<double>().dot(d);
      weights += w;
    }
    (*values)[q] = sum / weights;
  }
}

MlsResult mls_reconstruct(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                          const MlsOptions& options, int threads, const CancelToken* cancel) {
  if (points.size() != normals.size()) {
    throw StageError(kStage, "mls: " + std::to_string(points.size()) + " points but " +
                                 std::to_string(normals.size()) + " normals");
  }
  if (points.size() < 10) {
    throw StageError(kStage, "mls: needs at least 10 oriented points, got " + std::to_string(points.size()));
  }
  if (!(options.grid_spacing > 0) || !std::isfinite(options.grid_spacing))
    throw StageError(kStage, "grid_spacing: must be > 0");
  if (!(options.kernel_radius > 0) || !std::isfinite(options.kernel_radius))
    throw StageError(kStage, "kernel_radius: must be > 0");
  if (options.neighbors < 1 || options.neighbors > 256) throw StageError(kStage, "neighbors: must be in [1, 256]");
  if (!(options.band_distance > 0) || !std::isfinite(options.band_distance))
    throw StageError(kStage, "mls: needs a band (trim_distance > 0): its zero set is meshed near the data only");
  threads = std::max(1, threads);
  const auto start = std::chrono::steady_clock::now();
  const MlsFunction function(points, normals, options.kernel_radius, options.neighbors);
  const BatchEvaluator evaluate = [&](const std::vector<Eigen::Vector3d>& at, std::vector<double>* out) {
    function.evaluate(at, out, threads);
  };
  // No hole is closed: the grid needs room for the band only.
  const double margin = options.band_distance + 2 * options.grid_spacing;
  BandedLevelSet level = mesh_level_set_near(evaluate, points, options.grid_spacing, margin, options.band_distance,
                                             options.band_points, options.max_cells, threads, cancel);
  MlsResult result;
  result.input_points = points.size();
  move_level_set_into(std::move(level), &result);
  result.mesh_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace s2m::surface
