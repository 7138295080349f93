#include "stages/surface/colorize.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <vector>

#include "pipeline/core/kdtree.h"

namespace s2m::surface {
namespace {

using Color = Eigen::Matrix<uint8_t, 3, 1>;

float percentile(std::vector<float> values, double share) {
  const size_t k = static_cast<size_t>(share * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

}  // namespace

ColorReport color_vertices(TriangleMesh& mesh, const MergedCloud& merged, double radius, int threads,
                           const KdTree* shared_tree) {
  if (!(radius > 0)) throw std::invalid_argument("color_vertices: radius must be > 0");
  ColorReport r;
  const size_t n = merged.size();
  const bool rgb = n > 0 && merged.colors.size() == n;
  const bool grey = !rgb && n > 0 && merged.intensity.size() == n;
  if (!rgb && !grey) {
    mesh.colors.clear();
    return r;
  }
  r.colored = true;
  r.from_intensity = grey;
  // Per point colour as doubles (grey levels for intensity).
  std::vector<Eigen::Vector3d> point_color(n);
  if (rgb) {
    for (size_t i = 0; i < n; ++i) point_color[i] = merged.colors[i].cast<double>();
  } else {
    r.intensity_low = percentile(merged.intensity, 0.01);
    r.intensity_high = percentile(merged.intensity, 0.99);
    const double span = r.intensity_high > r.intensity_low ? r.intensity_high - r.intensity_low : 1.0;
    for (size_t i = 0; i < n; ++i) {
      const double g = std::clamp((merged.intensity[i] - r.intensity_low) / span, 0.0, 1.0) * 255.0;
      point_color[i] = Eigen::Vector3d::Constant(g);
    }
  }

  std::optional<KdTree> own;
  if (!shared_tree) own.emplace(merged.points);
  const KdTree& tree = shared_tree ? *shared_tree : *own;
  std::vector<Eigen::Vector3f> queries;
  queries.reserve(mesh.vertex_count());
  for (const auto& v : mesh.vertices) queries.push_back(v.cast<float>());
  std::vector<int> near;
  std::vector<float> d2;
  tree.knn_within(queries.data(), queries.size(), kColorNeighbors, static_cast<float>(radius), &near, &d2, threads);
  const double inv_sigma2 = 4.0 / (radius * radius);
  mesh.colors.assign(mesh.vertex_count(), Color(0, 0, 0));
  for (size_t v = 0; v < mesh.vertex_count(); ++v) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double weight = 0;
    for (int j = 0; j < kColorNeighbors; ++j) {
      const int i = near[v * kColorNeighbors + j];
      if (i < 0) break;
      const double w = std::exp(-static_cast<double>(d2[v * kColorNeighbors + j]) * inv_sigma2);
      sum += w * point_color[i];
      weight += w;
    }
    if (!(weight > 0)) {
      ++r.unsupported;
      sum = point_color[tree.nearest(queries[v])];
      weight = 1;
    }
    const Eigen::Vector3d c = (sum / weight).array().round().max(0.0).min(255.0);
    mesh.colors[v] = c.cast<uint8_t>();
  }
  return r;
}

}  // namespace s2m::surface
