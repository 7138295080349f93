#include "stages/surface/quality.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "pipeline/core/kdtree.h"
#include "pipeline/core/parallel.h"

namespace s2m::surface {

void add_vertex_quality(TriangleMesh& mesh, const MergedCloud& merged, double radius, int threads,
                        const KdTree* shared_tree) {
  if (!(radius > 0)) throw std::invalid_argument("add_vertex_quality: radius must be > 0");
  if (merged.size() == 0) throw std::invalid_argument("add_vertex_quality: no merged points");
  const size_t n = mesh.vertex_count();
  std::vector<float> distance(n), density(n), scans(n);
  std::optional<KdTree> own;
  if (!shared_tree) own.emplace(merged.points);
  const KdTree& tree = shared_tree ? *shared_tree : *own;
  std::vector<Eigen::Vector3f> queries;
  queries.reserve(n);
  for (const auto& v : mesh.vertices) queries.push_back(v.cast<float>());
  std::vector<int> near;
  std::vector<float> d2;
  const int k = kQualityNeighbors;
  tree.knn_within(queries.data(), n, k, static_cast<float>(radius), &near, &d2, threads);
  parallel_each(n, threads, nullptr, [&](size_t v) {
    const int* idx = &near[v * k];
    const float* dist2 = &d2[v * k];
    int found = 0;
    while (found < k && idx[found] >= 0) ++found;
    if (found == 0) {  // nothing within the radius: the nearest point at any distance
      float far2 = 0;
      tree.nearest(queries[v], &far2);
      distance[v] = std::sqrt(far2);
    } else {
      distance[v] = std::sqrt(dist2[0]);
    }
    // All k found: the k-nearest-neighbour estimate k / (pi d_k^2); fewer: the count in the disc.
    const double area = found == k && dist2[k - 1] > 0 ? M_PI * dist2[k - 1] : M_PI * radius * radius;
    density[v] = static_cast<float>(found / area);
    uint16_t seen[kQualityNeighbors];
    for (int j = 0; j < found; ++j) seen[j] = merged.scan[idx[j]];
    std::sort(seen, seen + found);
    scans[v] = static_cast<float>(std::unique(seen, seen + found) - seen);
  });
  const auto put = [&](const char* name, std::vector<float>&& values) {
    auto it = std::find_if(mesh.scalars.begin(), mesh.scalars.end(),
                           [&](const TriangleMesh::Scalar& s) { return s.name == name; });
    if (it == mesh.scalars.end()) it = mesh.scalars.insert(mesh.scalars.end(), TriangleMesh::Scalar{name, {}});
    it->values = std::move(values);
  };
  put(kDistanceToData, std::move(distance));
  put(kPointDensity, std::move(density));
  put(kScanCount, std::move(scans));
}

}  // namespace s2m::surface
