// Removal of unsupported surface: faces far from the data (probe points per face against the
// KD-tree of the points), faces in thin data, small detached pieces; then unused vertices.
#include "stages/surface/trim.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <utility>

#include "pipeline/core/errors.h"
#include "pipeline/core/math.h"
#include "pipeline/core/mesh_check.h"
#include "pipeline/core/parallel.h"

namespace s2m::surface {

namespace {

constexpr int kProbes = 7;
enum Reason : uint8_t { kKept = 0, kDistance, kDensity, kComponent };

void check_faces(const TriangleMesh& mesh) {
  const auto n = static_cast<int64_t>(mesh.vertices.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    for (const int32_t v : mesh.faces[f]) {
      if (v < 0 || v >= n) {
        throw StageError("surface", "trim: face " + std::to_string(f) + " refers to vertex " +
                                        std::to_string(v) + " of " + std::to_string(n));
      }
    }
  }
}

// Corners, edge midpoints and centroid, always computed in the same order so that trim_mesh and
// face_distance_to_points score a face identically.
void face_probes(const TriangleMesh& mesh, size_t f, Eigen::Vector3f* out) {
  const auto& t = mesh.faces[f];
  const Eigen::Vector3d& a = mesh.vertices[t[0]];
  const Eigen::Vector3d& b = mesh.vertices[t[1]];
  const Eigen::Vector3d& c = mesh.vertices[t[2]];
  out[0] = a.cast<float>();
  out[1] = b.cast<float>();
  out[2] = c.cast<float>();
  out[3] = (0.5 * (a + b)).cast<float>();
  out[4] = (0.5 * (b + c)).cast<float>();
  out[5] = (0.5 * (c + a)).cast<float>();
  out[6] = ((a + b + c) / 3.0).cast<float>();
}

double max_probe_distance(const float* squared_distances) {
  float worst = 0;
  for (int j = 0; j < kProbes; ++j) worst = std::max(worst, squared_distances[j]);
  return std::sqrt(static_cast<double>(worst));
}

double face_area(const TriangleMesh& mesh, size_t f) {
  const auto& t = mesh.faces[f];
  const Eigen::Vector3d& a = mesh.vertices[t[0]];
  return 0.5 * (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a).norm();
}

int find_root(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

// Face-connected pieces (through shared edges) among the faces marked kKept: a label per kept
// face (-1 for the others), labels numbered in order of each piece's first face.
std::vector<int> kept_components(const TriangleMesh& mesh, const std::vector<uint8_t>& reason, int* count) {
  const size_t nf = mesh.faces.size();
  std::vector<std::pair<uint64_t, int>> edges;
  edges.reserve(3 * nf);
  for (size_t f = 0; f < nf; ++f) {
    if (reason[f] != kKept) continue;
    const auto& t = mesh.faces[f];
    for (int k = 0; k < 3; ++k) {
      const auto [lo, hi] = std::minmax(t[k], t[(k + 1) % 3]);
      edges.emplace_back((static_cast<uint64_t>(lo) << 32) | static_cast<uint32_t>(hi), static_cast<int>(f));
    }
  }
  std::sort(edges.begin(), edges.end());
  std::vector<int> parent(nf);
  std::iota(parent.begin(), parent.end(), 0);
  for (size_t i = 1; i < edges.size(); ++i) {
    if (edges[i].first != edges[i - 1].first) continue;
    const int a = find_root(parent, edges[i].second), b = find_root(parent, edges[i - 1].second);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
  std::vector<int> label(nf, -1), root_label(nf, -1);
  *count = 0;
  for (size_t f = 0; f < nf; ++f) {
    if (reason[f] != kKept) continue;
    const int r = find_root(parent, static_cast<int>(f));
    if (root_label[r] < 0) root_label[r] = (*count)++;
    label[f] = root_label[r];
  }
  return label;
}

// For each face, whether one of its probes (face_probes) lies farther than `limit` from the data:
// exactly the decision face_distance_to_points(f) > limit. The centroid is queried first; a face
// inside the ball of radius (centroid's distance to the data) + (farthest corner from the
// centroid) that is short of the limit by more than float rounding passes without its other
// probes, which is nearly every face near dense data. Searches are bounded by the limit, so probes
// far from the data (surface Poisson invents over large holes) do not backtrack through the tree.
std::vector<uint8_t> far_faces(const TriangleMesh& mesh, const KdTree& tree, double limit, int threads) {
  const size_t nf = mesh.faces.size();
  // A bound a little above the limit, so float rounding never hides a neighbour within it.
  const auto bound = static_cast<float>(limit * (1 + 1e-5));
  std::vector<Eigen::Vector3f> centroids(nf);
  std::vector<double> reach(nf);  // farthest corner from the centroid, plus rounding slack
  for (size_t f = 0; f < nf; ++f) {
    const auto& t = mesh.faces[f];
    const Eigen::Vector3d& a = mesh.vertices[t[0]];
    const Eigen::Vector3d& b = mesh.vertices[t[1]];
    const Eigen::Vector3d& c = mesh.vertices[t[2]];
    const Eigen::Vector3d centroid = (a + b + c) / 3.0;
    centroids[f] = centroid.cast<float>();
    const double corner = std::max({(a - centroid).norm(), (b - centroid).norm(), (c - centroid).norm()});
    const double magnitude =
        std::max({a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff(), c.cwiseAbs().maxCoeff()});
    reach[f] = corner + 1e-4 * limit + 16 * std::numeric_limits<float>::epsilon() * magnitude;
  }
  std::vector<int> indices;
  std::vector<float> d2;
  tree.knn_within(centroids.data(), nf, 1, bound, &indices, &d2, threads);
  std::vector<uint8_t> far(nf, 0);
  std::vector<size_t> unsure;
  for (size_t f = 0; f < nf; ++f) {
    const double centre = std::sqrt(static_cast<double>(d2[f]));  // +inf beyond the bound
    if (centre > limit) {
      far[f] = 1;
    } else if (centre + reach[f] > limit) {
      unsure.push_back(f);
    }
  }
  // The other six probes of the faces the ball does not settle.
  constexpr int kOther = kProbes - 1;
  std::vector<Eigen::Vector3f> probes(kOther * unsure.size());
  for (size_t i = 0; i < unsure.size(); ++i) {
    Eigen::Vector3f all[kProbes];
    face_probes(mesh, unsure[i], all);
    std::copy(all, all + kOther, probes.begin() + static_cast<long>(kOther * i));
  }
  tree.knn_within(probes.data(), probes.size(), 1, bound, &indices, &d2, threads);
  for (size_t i = 0; i < unsure.size(); ++i) {
    float worst = 0;
    for (int j = 0; j < kOther; ++j) worst = std::max(worst, d2[kOther * i + j]);
    far[unsure[i]] = std::sqrt(static_cast<double>(worst)) > limit ? 1 : 0;
  }
  return far;
}

// Points bucketed in cubes of the query radius, stored cube by cube in (x, y, z) order: a radius
// count looks at 3 x 3 runs of 3 cubes adjacent in z. Counting is all the density rule needs, and
// this is several times faster than KD-tree radius searches that return (and sort) every neighbour.
class PointGrid {
 public:
  PointGrid(const std::vector<Eigen::Vector3f>& points, double cell) : inverse_(1.0 / cell) {
    std::vector<std::pair<Cell, int32_t>> entries;
    entries.reserve(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      if (points[i].allFinite())
        entries.emplace_back(cell_of(points[i].cast<double>()), static_cast<int32_t>(i));
    }
    std::sort(entries.begin(), entries.end());
    sorted_.reserve(entries.size());
    for (size_t i = 0; i < entries.size(); ++i) {
      if (i == 0 || entries[i].first != entries[i - 1].first) {
        cells_.push_back(entries[i].first);
        start_.push_back(sorted_.size());
      }
      sorted_.push_back(points[entries[i].second].cast<double>());
    }
    start_.push_back(sorted_.size());
  }

  size_t count_within(const Eigen::Vector3d& q, double radius) const {
    const Cell c = cell_of(q);
    const double r2 = radius * radius;
    size_t count = 0;
    for (int64_t dx = -1; dx <= 1; ++dx) {
      for (int64_t dy = -1; dy <= 1; ++dy) {
        const Cell low{c[0] + dx, c[1] + dy, c[2] - 1};
        auto it = std::lower_bound(cells_.begin(), cells_.end(), low);
        for (; it != cells_.end() && (*it)[0] == low[0] && (*it)[1] == low[1] && (*it)[2] <= c[2] + 1; ++it) {
          const size_t k = static_cast<size_t>(it - cells_.begin());
          for (size_t i = start_[k]; i < start_[k + 1]; ++i)
            count += (sorted_[i] - q).squaredNorm() <= r2 ? 1 : 0;
        }
      }
    }
    return count;
  }

 private:
  using Cell = std::array<int64_t, 3>;
  Cell cell_of(const Eigen::Vector3d& p) const {
    return {static_cast<int64_t>(std::floor(p.x() * inverse_)),
            static_cast<int64_t>(std::floor(p.y() * inverse_)),
            static_cast<int64_t>(std::floor(p.z() * inverse_))};
  }
  double inverse_;
  std::vector<Cell> cells_;              // occupied cubes, sorted
  std::vector<size_t> start_;            // first point of each cube in sorted_, plus the end
  std::vector<Eigen::Vector3d> sorted_;  // the points, cube by cube
};

}  // namespace

void TrimOptions::check() const {
  auto fail = [](const std::string& field, const std::string& why) {
    throw StageError("surface", "trim option " + field + " " + why);
  };
  if (!(max_distance >= 0) || !std::isfinite(max_distance)) fail("max_distance", "must be >= 0 (0 = off)");
  if (!(min_density >= 0) || !std::isfinite(min_density)) fail("min_density", "must be >= 0 (0 = off)");
  if (!(density_radius >= 0) || !std::isfinite(density_radius)) fail("density_radius", "must be >= 0");
  if (min_density > 0 && !(density_radius > 0)) fail("density_radius", "must be > 0 when min_density is set");
  if (!(min_component_share >= 0 && min_component_share <= 1))
    fail("min_component_share", "must be in [0, 1]");
}

double face_distance_to_points(const TriangleMesh& mesh, size_t face, const KdTree& data_tree) {
  if (face >= mesh.faces.size()) {
    throw StageError("surface",
                     "trim: face " + std::to_string(face) + " of " + std::to_string(mesh.faces.size()));
  }
  for (const int32_t v : mesh.faces[face]) {
    if (v < 0 || static_cast<size_t>(v) >= mesh.vertices.size()) {
      throw StageError("surface",
                       "trim: face " + std::to_string(face) + " refers to vertex " + std::to_string(v));
    }
  }
  std::array<Eigen::Vector3f, kProbes> probes;
  face_probes(mesh, face, probes.data());
  std::vector<int> indices;
  std::vector<float> d2;
  data_tree.knn(probes.data(), kProbes, 1, &indices, &d2, 1);
  return max_probe_distance(d2.data());
}

size_t remove_far_faces(TriangleMesh& mesh, const KdTree& data_tree, double max_distance, int threads) {
  if (!(max_distance > 0) || !std::isfinite(max_distance)) {
    throw StageError("surface", "trim: the distance faces are removed beyond must be > 0");
  }
  check_faces(mesh);
  if (mesh.faces.empty()) return 0;
  const std::vector<uint8_t> far = far_faces(mesh, data_tree, max_distance, omp_threads(threads));
  std::vector<std::array<int32_t, 3>> kept;
  kept.reserve(mesh.faces.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    if (!far[f]) kept.push_back(mesh.faces[f]);
  }
  const size_t removed = mesh.faces.size() - kept.size();
  mesh.faces = std::move(kept);
  remove_unreferenced_vertices(mesh);
  return removed;
}

TrimReport trim_mesh(TriangleMesh& mesh, const std::vector<Eigen::Vector3f>& points,
                     const TrimOptions& options, int threads) {
  options.check();
  check_faces(mesh);
  const size_t nf = mesh.faces.size();
  const int nthreads = omp_threads(threads);
  TrimReport report;
  report.faces_before = nf;
  std::vector<double> area(nf);
  for (size_t f = 0; f < nf; ++f) {
    area[f] = face_area(mesh, f);
    report.area_before += area[f];
  }
  std::vector<uint8_t> reason(nf, kKept);

  if (options.max_distance > 0 && nf > 0) {
    const KdTree tree(points);
    const std::vector<uint8_t> far = far_faces(mesh, tree, options.max_distance, nthreads);
    for (size_t f = 0; f < nf; ++f) {
      if (far[f]) {
        reason[f] = kDistance;
        ++report.faces_removed_distance;
      }
    }
  }

  if (options.min_density > 0 && nf > 0) {
    const PointGrid grid(points, options.density_radius);
    const double disc = kPi * options.density_radius * options.density_radius;
    std::vector<uint8_t> sparse(nf, 0);
#pragma omp parallel for schedule(dynamic, 256) num_threads(nthreads)
    for (int64_t f = 0; f < static_cast<int64_t>(nf); ++f) {
      if (reason[f] != kKept) continue;
      std::array<Eigen::Vector3f, kProbes> probes;
      face_probes(mesh, f, probes.data());
      const size_t count = grid.count_within(probes[6].cast<double>(), options.density_radius);
      sparse[f] = static_cast<double>(count) / disc < options.min_density ? 1 : 0;
    }
    for (size_t f = 0; f < nf; ++f) {
      if (sparse[f]) {
        reason[f] = kDensity;
        ++report.faces_removed_density;
      }
    }
  }

  if (options.min_component_share > 0) {
    int count = 0;
    const std::vector<int> label = kept_components(mesh, reason, &count);
    std::vector<double> piece_area(count, 0.0);
    double kept_area = 0;
    for (size_t f = 0; f < nf; ++f) {
      if (label[f] < 0) continue;
      piece_area[label[f]] += area[f];
      kept_area += area[f];
    }
    std::vector<uint8_t> drop(count, 0);
    for (int c = 0; c < count; ++c) {
      if (piece_area[c] < options.min_component_share * kept_area) {
        drop[c] = 1;
        ++report.components_removed;
      }
    }
    for (size_t f = 0; f < nf; ++f) {
      if (label[f] >= 0 && drop[label[f]]) {
        reason[f] = kComponent;
        ++report.faces_removed_components;
      }
    }
  }

  std::vector<std::array<int32_t, 3>> kept;
  kept.reserve(nf);
  for (size_t f = 0; f < nf; ++f) {
    if (reason[f] == kKept) {
      kept.push_back(mesh.faces[f]);
    } else {
      report.area_removed += area[f];
    }
  }
  mesh.faces = std::move(kept);
  report.faces_after = mesh.faces.size();

  report.vertices_removed = remove_unreferenced_vertices(mesh);  // survivors keep their order
  return report;
}

}  // namespace s2m::surface
