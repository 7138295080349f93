#include "stages/surface/colorize.h"

#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <optional>
#include <stdexcept>
#include <utility>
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

// Channel values trusted for a ratio: not lost in the dark, not clipped.
constexpr int kDarkest = 10, kBrightest = 245;

}  // namespace

std::vector<Eigen::Vector3f> estimate_scan_gains(const MergedCloud& merged, const KdTree& tree, double radius,
                                                 int threads, size_t* pairs_used) {
  if (!(radius > 0)) throw std::invalid_argument("estimate_scan_gains: radius must be > 0");
  const size_t n = merged.size();
  if (pairs_used != nullptr) *pairs_used = 0;
  if (n == 0 || merged.colors.size() != n) return {};
  const size_t scans = static_cast<size_t>(*std::max_element(merged.scan.begin(), merged.scan.end())) + 1;
  std::vector<Eigen::Vector3f> gains(scans, Eigen::Vector3f::Ones());
  if (scans < 2) return gains;

  const size_t stride = std::max<size_t>(1, (n + kBalanceQueries - 1) / kBalanceQueries);
  std::vector<Eigen::Vector3f> queries;
  std::vector<size_t> from;
  for (size_t i = 0; i < n; i += stride) {
    queries.push_back(merged.points[i]);
    from.push_back(i);
  }
  std::vector<int> near;
  std::vector<float> d2;
  tree.knn_within(queries.data(), queries.size(), kColorNeighbors, static_cast<float>(radius), &near, &d2,
                  threads);

  // Log ratios log(c_a / c_b) per channel, per scan pair (a < b), in query order.
  std::map<std::pair<uint16_t, uint16_t>, std::array<std::vector<float>, 3>> ratios;
  std::vector<char> seen(scans, 0);
  for (size_t q = 0; q < queries.size(); ++q) {
    const size_t i = from[q];
    const uint16_t si = merged.scan[i];
    std::fill(seen.begin(), seen.end(), 0);
    for (int j = 0; j < kColorNeighbors; ++j) {
      const int k = near[q * kColorNeighbors + j];
      if (k < 0) break;
      const uint16_t sk = merged.scan[static_cast<size_t>(k)];
      if (sk == si || seen[sk]) continue;
      seen[sk] = 1;  // the nearest point of each other scan only
      const bool forward = si < sk;
      auto& slot = ratios[forward ? std::make_pair(si, sk) : std::make_pair(sk, si)];
      for (int c = 0; c < 3; ++c) {
        const int vi = merged.colors[i][c], vk = merged.colors[static_cast<size_t>(k)][c];
        if (vi < kDarkest || vi > kBrightest || vk < kDarkest || vk > kBrightest) continue;
        const float r = std::log(static_cast<float>(vi) / static_cast<float>(vk));
        slot[c].push_back(forward ? r : -r);
      }
    }
  }

  // Per channel: weighted least squares of x_a - x_b = median log ratio, over the pairs; a tiny
  // ridge picks the solution of zero mean on each connected group (the Laplacian's null space).
  size_t used = 0;
  for (int c = 0; c < 3; ++c) {
    std::vector<Eigen::Triplet<double>> entries;
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(scans));
    double largest = 0;
    size_t pairs = 0;
    for (auto& [pair, channels] : ratios) {
      std::vector<float>& v = channels[c];
      if (v.size() < kMinBalanceSamples) continue;
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
      const double median = v[v.size() / 2];
      const double w = static_cast<double>(v.size());
      const int a = pair.first, b = pair.second;
      entries.emplace_back(a, a, w);
      entries.emplace_back(b, b, w);
      entries.emplace_back(a, b, -w);
      entries.emplace_back(b, a, -w);
      rhs[a] += w * median;
      rhs[b] -= w * median;
      largest = std::max(largest, w);
      ++pairs;
    }
    used = std::max(used, pairs);
    if (pairs == 0) continue;
    for (size_t a = 0; a < scans; ++a)
      entries.emplace_back(static_cast<int>(a), static_cast<int>(a), 1e-9 * largest);
    Eigen::SparseMatrix<double> laplacian(static_cast<Eigen::Index>(scans), static_cast<Eigen::Index>(scans));
    laplacian.setFromTriplets(entries.begin(), entries.end());
    const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(laplacian);
    if (solver.info() != Eigen::Success) continue;
    const Eigen::VectorXd x = solver.solve(rhs);
    for (size_t a = 0; a < scans; ++a)
      gains[a][c] = static_cast<float>(std::exp(x[static_cast<Eigen::Index>(a)]));
  }
  if (pairs_used != nullptr) *pairs_used = used;
  return gains;
}

ColorReport color_vertices(TriangleMesh& mesh, const MergedCloud& merged, double radius, int threads,
                           const KdTree* shared_tree, bool balance) {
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
  std::optional<KdTree> own;
  if (!shared_tree) own.emplace(merged.points);
  const KdTree& tree = shared_tree ? *shared_tree : *own;
  std::vector<Eigen::Vector3d> point_color(n);
  if (rgb) {
    if (balance) r.gains = estimate_scan_gains(merged, tree, radius, threads, &r.balanced_pairs);
    for (size_t i = 0; i < n; ++i) {
      point_color[i] = merged.colors[i].cast<double>();
      if (!r.gains.empty()) point_color[i].array() /= r.gains[merged.scan[i]].cast<double>().array();
    }
  } else {
    r.intensity_low = percentile(merged.intensity, 0.01);
    r.intensity_high = percentile(merged.intensity, 0.99);
    const double span = r.intensity_high > r.intensity_low ? r.intensity_high - r.intensity_low : 1.0;
    for (size_t i = 0; i < n; ++i) {
      const double g = std::clamp((merged.intensity[i] - r.intensity_low) / span, 0.0, 1.0) * 255.0;
      point_color[i] = Eigen::Vector3d::Constant(g);
    }
  }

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
