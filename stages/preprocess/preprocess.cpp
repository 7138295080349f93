// The preprocess algorithms: invalid points, statistical outliers, grid and PCA normals, voxel
// downsampling. Every parallel loop writes into pre-sized per-point slots; sums whose order would
// depend on scheduling are done serially, so the output is the same for any thread count.
#include "stages/preprocess/preprocess.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <sstream>

#include "config/yaml_util.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/parallel.h"
#include "pipeline/core/robust_stats.h"
#include "pipeline/core/voxel_grid.h"

namespace s2m::preprocess {

namespace {

constexpr const char* kStage = "preprocess";

bool finite(const Eigen::Vector3f& p) {
  return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z());
}


template <class V>
void compact(std::vector<V>& values, const std::vector<bool>& keep) {
  if (values.size() != keep.size()) return;  // absent (empty) arrays stay empty
  size_t out = 0;
  for (size_t i = 0; i < values.size(); ++i) {
    if (keep[i]) values[out++] = values[i];
  }
  values.resize(out);
}

// Direction from point p toward the scanner: the sensor origin when known, else the view direction.
Eigen::Vector3d toward_scanner(const Eigen::Vector3f& p, const std::optional<Eigen::Vector3d>& origin,
                               const Eigen::Vector3d& view_direction) {
  if (origin) return *origin - p.cast<double>();
  return view_direction;
}

}  // namespace

size_t remove_points(PointCloud& cloud, const std::vector<bool>& keep) {
  const size_t n = cloud.size();
  std::vector<int32_t> new_index(n, -1);
  int32_t next = 0;
  for (size_t i = 0; i < n; ++i) {
    if (keep[i]) new_index[i] = next++;
  }
  const size_t removed = n - static_cast<size_t>(next);
  if (removed == 0) return 0;
  compact(cloud.points, keep);
  compact(cloud.normals, keep);
  compact(cloud.colors, keep);
  compact(cloud.intensity, keep);
  if (cloud.grid) {
    for (int32_t& cell : cloud.grid->index) {
      cell = (cell >= 0 && static_cast<size_t>(cell) < n) ? new_index[cell] : -1;
    }
  }
  return removed;
}

DropInvalidResult drop_invalid(PointCloud& cloud) {
  std::vector<bool> keep(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) keep[i] = is_valid_point(cloud.points[i]);
  DropInvalidResult r;
  r.dropped = remove_points(cloud, keep);
  r.kept = cloud.size();
  return r;
}

size_t drop_out_of_range(PointCloud& cloud, double min_range, double max_range) {
  if (min_range <= 0 && max_range <= 0) return 0;
  const Eigen::Vector3d origin = cloud.sensor.origin.value_or(Eigen::Vector3d::Zero());
  std::vector<bool> keep(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    const double r = (cloud.points[i].cast<double>() - origin).norm();
    keep[i] = !(min_range > 0 && r < min_range) && !(max_range > 0 && r > max_range);
  }
  return remove_points(cloud, keep);
}

size_t drop_outside_box(PointCloud& cloud, const AxisBox& box) {
  if (!box.enabled) return 0;
  std::vector<bool> keep(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) keep[i] = box.contains(cloud.points[i].cast<double>());
  return remove_points(cloud, keep);
}

// Points whose neighbours are looked up at once by the outlier filter.
constexpr size_t kOutlierBatch = size_t{1} << 18;

OutlierResult remove_statistical_outliers(PointCloud& cloud, int neighbors, double std_ratio,
                                          double min_ratio, int threads) {
  threads = omp_threads(threads);
  OutlierResult r;
  const size_t n = cloud.size();
  r.kept = n;
  if (neighbors < 1 || n <= static_cast<size_t>(neighbors)) return r;

  const int k = neighbors + 1;  // the first hit is the point itself
  KdTree tree(cloud.points);
  std::vector<int> idx;
  std::vector<float> d2;
  // Float: on a 36 M-point scan each copy of these is 144 MB instead of 288 (sums stay double).
  std::vector<float> mean_distance(n);
  // Queries in batches: the neighbour lists of every point at once would take k x 8 bytes per
  // point (5 GB for a 36 M-point scan), the batch's only a bounded share of that.
  for (size_t first = 0; first < n; first += kOutlierBatch) {
    const size_t count = std::min(kOutlierBatch, n - first);
    tree.knn(cloud.points.data() + first, count, k, &idx, &d2, threads);
#pragma omp parallel for num_threads(threads) schedule(static)
    for (long long q = 0; q < static_cast<long long>(count); ++q) {
      double sum = 0;
      for (int j = 1; j < k; ++j) sum += std::sqrt(static_cast<double>(d2[static_cast<size_t>(q) * k + j]));
      mean_distance[first + static_cast<size_t>(q)] = static_cast<float>(sum / neighbors);
    }
  }
  // Serial sums: their order must not depend on the thread count.
  double sum = 0;
  for (float d : mean_distance) sum += d;
  const double mean = sum / static_cast<double>(n);
  double sq = 0;
  for (float d : mean_distance) sq += (d - mean) * (d - mean);
  const double stdev = std::sqrt(sq / static_cast<double>(n > 1 ? n - 1 : 1));
  r.mean_distance = mean;
  r.std_distance = stdev;
  {
    std::vector<float> sorted = mean_distance;
    const auto mid = sorted.begin() + static_cast<std::ptrdiff_t>(n / 2);  // the upper median
    std::nth_element(sorted.begin(), mid, sorted.end());
    r.median_distance = *mid;
  }
  r.threshold = std::max(mean + std_ratio * stdev, min_ratio * r.median_distance);

  std::vector<bool> keep(n);
  for (size_t i = 0; i < n; ++i) keep[i] = mean_distance[i] <= r.threshold;
  r.removed = remove_points(cloud, keep);
  r.kept = cloud.size();
  return r;
}

namespace {

// The corners of the grid quad whose top-left cell is (row, col), counter-clockwise in (col, row):
// A (r, c), B (r, c+1), C (r+1, c+1), D (r+1, c). Up to two triangles, each as three point indices,
// all with the same winding so that every normal of the scan comes out on the same side.
struct QuadTriangles {
  int count = 0;
  std::array<std::array<int32_t, 3>, 2> tri;
};

QuadTriangles quad_triangles(const PointCloud& cloud, int row, int col) {
  QuadTriangles q;
  const RangeGrid& g = *cloud.grid;
  if (row < 0 || col < 0 || row + 1 >= g.rows || col + 1 >= g.cols) return q;
  const int32_t a = g.at(row, col), b = g.at(row, col + 1), c = g.at(row + 1, col + 1),
                d = g.at(row + 1, col);
  const int valid = (a >= 0) + (b >= 0) + (c >= 0) + (d >= 0);
  if (valid < 3) return q;
  if (valid == 4) {
    const auto& P = cloud.points;
    // Split along the shorter diagonal: better-shaped triangles; ties go to AC.
    if ((P[a] - P[c]).squaredNorm() <= (P[b] - P[d]).squaredNorm()) {
      q.tri[0] = {a, b, c};
      q.tri[1] = {a, c, d};
    } else {
      q.tri[0] = {a, b, d};
      q.tri[1] = {b, c, d};
    }
    q.count = 2;
    return q;
  }
  q.count = 1;
  if (a < 0) q.tri[0] = {b, c, d};
  if (b < 0) q.tri[0] = {a, c, d};
  if (c < 0) q.tri[0] = {a, b, d};
  if (d < 0) q.tri[0] = {a, b, c};
  return q;
}

}  // namespace

GridNormalResult compute_grid_normals(PointCloud& cloud, double max_edge,
                                      const Eigen::Vector3d& view_direction, int threads) {
  threads = omp_threads(threads);
  GridNormalResult r;
  const size_t n = cloud.size();
  cloud.normals.assign(n, Eigen::Vector3f::Zero());
  if (!cloud.grid || cloud.grid->empty() ||
      cloud.grid->index.size() != static_cast<size_t>(cloud.grid->rows) * cloud.grid->cols) {
    r.without_normal = n;
    return r;
  }
  const RangeGrid& g = *cloud.grid;
  const double max_edge2 = max_edge * max_edge;
  const auto& P = cloud.points;

  // Per row of quads: usable and long triangles, counted once per quad (summed serially below).
  std::vector<size_t> row_triangles(g.rows, 0), row_long(g.rows, 0);
  std::vector<Eigen::Vector3d> sums(n, Eigen::Vector3d::Zero());
  std::vector<uint8_t> touched(n, 0);

#pragma omp parallel for num_threads(threads) schedule(static)
  for (int row = 0; row < g.rows; ++row) {
    for (int col = 0; col < g.cols; ++col) {
      // Counting: this quad's own triangles.
      const QuadTriangles own = quad_triangles(cloud, row, col);
      for (int t = 0; t < own.count; ++t) {
        const auto& tri = own.tri[t];
        const bool long_edge = (P[tri[0]] - P[tri[1]]).squaredNorm() > max_edge2 ||
                               (P[tri[1]] - P[tri[2]]).squaredNorm() > max_edge2 ||
                               (P[tri[2]] - P[tri[0]]).squaredNorm() > max_edge2;
        ++(long_edge ? row_long[row] : row_triangles[row]);
      }
      // Accumulating: the triangles of the four quads around this cell that use its point, in a
      // fixed order, so the sum does not depend on scheduling.
      const int32_t i = g.at(row, col);
      if (i < 0 || static_cast<size_t>(i) >= n) continue;
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      bool any = false;
      for (int dr = -1; dr <= 0; ++dr) {
        for (int dc = -1; dc <= 0; ++dc) {
          const QuadTriangles q = quad_triangles(cloud, row + dr, col + dc);
          for (int t = 0; t < q.count; ++t) {
            const auto& tri = q.tri[t];
            if (tri[0] != i && tri[1] != i && tri[2] != i) continue;
            const Eigen::Vector3d p0 = P[tri[0]].cast<double>(), p1 = P[tri[1]].cast<double>(),
                                  p2 = P[tri[2]].cast<double>();
            if ((p1 - p0).squaredNorm() > max_edge2 || (p2 - p1).squaredNorm() > max_edge2 ||
                (p0 - p2).squaredNorm() > max_edge2)
              continue;
            // The cross product's length is twice the area: the sum is area-weighted.
            sum += (p1 - p0).cross(p2 - p0);
            any = true;
          }
        }
      }
      sums[i] = sum;
      touched[i] = any ? 1 : 0;
    }
  }
  for (int row = 0; row < g.rows; ++row) {
    r.triangles += row_triangles[row];
    r.long_triangles += row_long[row];
  }

  const Eigen::Vector3d view = view_direction.normalized();
  size_t facing = 0;
  for (size_t i = 0; i < n; ++i) {
    const double len = sums[i].norm();
    if (!touched[i] || !(len > 0)) continue;
    const Eigen::Vector3d nrm = sums[i] / len;
    cloud.normals[i] = nrm.cast<float>();
    ++r.with_normal;
    if (nrm.dot(toward_scanner(P[i], cloud.sensor.origin, view)) > 0) ++facing;
  }
  r.without_normal = n - r.with_normal;
  // One winding for the whole scan: flip all of it when most of it faces away from the scanner.
  if (2 * facing < r.with_normal) {
    for (auto& nrm : cloud.normals) nrm = -nrm;
    r.flipped = true;
    facing = r.with_normal - facing;
  }
  r.facing_scanner = facing;
  return r;
}

VoxelResult voxel_downsample(PointCloud& cloud, double voxel_size, int threads) {
  threads = omp_threads(threads);
  VoxelResult r;
  const size_t n = cloud.size();
  r.points_in = n;
  r.voxels = n;
  if (!(voxel_size > 0) || n == 0) return r;

  // The cells are laid out in the cloud's own frame, so a moved scan keeps its cells.
  const VoxelGroups cells = voxel_groups(cloud.points, voxel_size, threads);
  const size_t voxels = cells.size();

  const bool has_normals = cloud.normals.size() == n;
  const bool has_colors = cloud.colors.size() == n;
  const bool has_intensity = cloud.intensity.size() == n;
  PointCloud out;
  out.sensor = cloud.sensor;
  out.projection = cloud.projection;
  out.points.resize(voxels);
  if (has_normals) out.normals.resize(voxels);
  if (has_colors) out.colors.resize(voxels);
  if (has_intensity) out.intensity.resize(voxels);

#pragma omp parallel for num_threads(threads) schedule(static)
  for (long long v = 0; v < static_cast<long long>(voxels); ++v) {
    Eigen::Vector3d p = Eigen::Vector3d::Zero(), nrm = Eigen::Vector3d::Zero(), rgb = Eigen::Vector3d::Zero();
    double value = 0;
    const size_t first = cells.begin[v], last = cells.begin[v + 1];
    const size_t count = last - first;
    for (size_t j = first; j < last; ++j) {
      const uint32_t i = cells.order[j];
      p += cloud.points[i].cast<double>();
      if (has_normals) nrm += cloud.normals[i].cast<double>();  // zero normals add nothing
      if (has_colors) rgb += cloud.colors[i].cast<double>();
      if (has_intensity) value += cloud.intensity[i];
    }
    out.points[v] = (p / static_cast<double>(count)).cast<float>();
    if (has_normals) {
      const double len = nrm.norm();
      out.normals[v] = len > 1e-9 ? Eigen::Vector3f((nrm / len).cast<float>()) : Eigen::Vector3f::Zero();
    }
    if (has_colors) {
      const Eigen::Vector3d c = (rgb / static_cast<double>(count)).array().round();
      out.colors[v] = c.cwiseMax(0.0).cwiseMin(255.0).cast<uint8_t>();
    }
    if (has_intensity) out.intensity[v] = static_cast<float>(value / static_cast<double>(count));
  }
  cloud = std::move(out);
  r.voxels = voxels;
  return r;
}

// Points whose neighbour lists estimate_normals looks up at once.
constexpr size_t kNormalBatch = size_t{1} << 18;

NormalResult estimate_normals(PointCloud& cloud, const NormalOptions& options, int threads) {
  threads = omp_threads(threads);
  NormalResult r;
  const size_t n = cloud.size();
  if (n == 0) return r;
  const bool has_reference = options.use_reference && cloud.normals.size() == n;
  const std::optional<Eigen::Vector3d> origin =
      options.use_sensor ? cloud.sensor.origin : std::optional<Eigen::Vector3d>();
  const Eigen::Vector3d view = options.view_direction.normalized();
  const int k = std::max(1, options.neighbors);
  const double radius2 =
      options.radius > 0 ? options.radius * options.radius : std::numeric_limits<double>::infinity();

  KdTree tree(cloud.points);
  std::vector<int> idx;
  std::vector<float> d2;

  // Per point: 0 = PCA normal, 1 = kept reference, 2 = drop; and how it was oriented
  // (0 reference, 1 sensor, 2 view) and whether the reference went against the scanner.
  std::vector<Eigen::Vector3f> normals(n, Eigen::Vector3f::Zero());
  std::vector<uint8_t> outcome(n, 2), rule(n, 0), against(n, 0);

  // Neighbour lists in batches of points (all at once: k x 8 bytes per point).
  for (size_t first = 0; first < n; first += kNormalBatch) {
    const size_t count = std::min(kNormalBatch, n - first);
    tree.knn(cloud.points.data() + first, count, k, &idx, &d2, threads);
#pragma omp parallel for num_threads(threads) schedule(static)
    for (long long lq = 0; lq < static_cast<long long>(count); ++lq) {
      const size_t q0 = static_cast<size_t>(lq);  // row in this batch's lists
      const size_t i = first + q0;
      const Eigen::Vector3f reference = has_reference ? cloud.normals[i] : Eigen::Vector3f::Zero();
      const bool ref_ok = reference.squaredNorm() > 0.5f;  // unit, or zero for none
      int used = 0;
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (int j = 0; j < k; ++j) {
        const int q = idx[q0 * k + j];
        if (q < 0 || !(static_cast<double>(d2[q0 * k + j]) <= radius2)) break;  // nearest first
        mean += cloud.points[q].cast<double>();
        ++used;
      }
      Eigen::Vector3d nrm = Eigen::Vector3d::Zero();
      bool have = false;
      if (used >= options.min_neighbors) {
        mean /= used;
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (int j = 0; j < used; ++j) {
          const Eigen::Vector3d d = cloud.points[idx[q0 * k + j]].cast<double>() - mean;
          cov.noalias() += d * d.transpose();
        }
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
        if (solver.info() == Eigen::Success) {
          nrm = solver.eigenvectors().col(0);  // eigenvalues ascending
          have = nrm.allFinite() && nrm.norm() > 0.5;
        }
      }
      if (!have) {
        if (!ref_ok) continue;  // outcome stays "drop"
        nrm = reference.cast<double>();
        outcome[i] = 1;
      } else {
        outcome[i] = 0;
      }
      const Eigen::Vector3d scanner = toward_scanner(cloud.points[i], origin, view);
      if (ref_ok) {
        if (nrm.dot(reference.cast<double>()) < 0) nrm = -nrm;
        rule[i] = 0;
        against[i] = nrm.dot(scanner) < 0 ? 1 : 0;
      } else {
        if (nrm.dot(scanner) < 0) nrm = -nrm;
        rule[i] = origin ? 1 : 2;
      }
      normals[i] = nrm.normalized().cast<float>();
    }
  }

  std::vector<bool> keep(n);
  for (size_t i = 0; i < n; ++i) {
    keep[i] = outcome[i] != 2;
    if (outcome[i] == 0) ++r.estimated;
    if (outcome[i] == 1) ++r.kept_reference;
    if (outcome[i] == 2) continue;
    if (rule[i] == 0) ++r.oriented_by_reference;
    if (rule[i] == 1) ++r.oriented_by_sensor;
    if (rule[i] == 2) ++r.oriented_by_view;
    r.flipped_by_reference += against[i];
  }
  cloud.normals = std::move(normals);
  r.dropped = remove_points(cloud, keep);
  return r;
}

bool is_valid_point(const Eigen::Vector3f& p) {
  return finite(p) && !(p.x() == 0 && p.y() == 0 && p.z() == 0);
}

double working_resolution(double spacing, double noise) { return std::max(spacing, kNoiseScale * noise); }

double resolution_of(const SurfaceSpacing& spacing) {
  return std::max(spacing.along, kAcrossShare * spacing.across);
}

double scan_resolution(const PointCloud& cloud, int threads) {
  // The valid points; copied only when some are not (a large scan is large enough once).
  if (std::all_of(cloud.points.begin(), cloud.points.end(), is_valid_point))
    return resolution_of(surface_spacing(cloud.points, 20000, omp_threads(threads)));
  std::vector<Eigen::Vector3f> valid;
  valid.reserve(cloud.size());
  for (const auto& p : cloud.points)
    if (is_valid_point(p)) valid.push_back(p);
  return resolution_of(surface_spacing(valid, 20000, omp_threads(threads)));
}

std::string PreprocessSummary::brief() const {
  std::ostringstream s;
  s << points_in << " -> " << points_out << " points (" << invalid << " invalid, " << outliers
    << " outliers, " << no_normal << " without normal), resolution " << format_number(resolution)
    << ", voxel " << format_number(voxel_size) << ", normals by " << orientation;
  if (normals.flipped_by_reference > 0) s << " (" << normals.flipped_by_reference << " turned by the grid)";
  return s.str();
}

PreprocessResult preprocess_scan(PointCloud input, const PreprocessOptions& options, double resolution,
                                 int threads, const CancelToken* cancel, double own_resolution) {
  const auto start = std::chrono::steady_clock::now();
  check_options(options);
  threads = omp_threads(threads);
  auto checkpoint = [&] {
    if (cancel) cancel->check();
  };

  PreprocessResult result;
  PreprocessSummary& s = result.summary;
  PointCloud& cloud = input;
  s.points_in = cloud.size();
  s.invalid = drop_invalid(cloud).dropped;
  if (cloud.empty()) throw StageError(kStage, "the scan has no valid point");
  s.out_of_range = drop_out_of_range(cloud, options.min_range.value, options.max_range.value);
  if (cloud.empty()) throw StageError(kStage, "no point lies within min_range / max_range");
  s.cropped = drop_outside_box(cloud, options.crop_box);
  if (cloud.empty()) throw StageError(kStage, "no point lies inside crop_box " + options.crop_box.text());
  // Normals in the file are recomputed; a mesh's (its winding) orient the new ones.
  const bool mesh_reference = cloud.mesh_normals && cloud.has_normals() && !(cloud.grid && !cloud.grid->empty());
  if (!mesh_reference) cloud.normals.clear();

  const bool has_grid = cloud.grid && !cloud.grid->empty();
  // The grid's projection outlives the grid (downsampling drops it) for projective association.
  if (has_grid) {
    const RangeGrid& g = *cloud.grid;
    ProjectionFit fit = fit_projection(cloud.points, g.rows, g.cols, g.index,
                                       cloud.sensor.origin.value_or(Eigen::Vector3d::Zero()));
    cloud.projection = fit.projection;
    s.projection = fit.projection ? fit.projection->brief() : "none: " + fit.failure;
  }
  const Eigen::Vector3d view =
      (cloud.sensor.view_direction && cloud.sensor.view_direction->norm() > 0 ? *cloud.sensor.view_direction
                                                                              : options.view_direction)
          .normalized();
  bool use_grid = false;
  NormalOptions normal_options;
  switch (options.orientation) {
    case NormalOrientation::kAuto:
      use_grid = has_grid;
      // An unorganised scan that says nothing of its scanner is taken in the scanner's frame
      // (LiDAR, terrestrial and depth-camera exports are): the sensor sits at the scan origin.
      // A scan delivered as a mesh is oriented by its winding instead.
      if (!has_grid && !mesh_reference && !cloud.sensor.origin && !cloud.sensor.view_direction)
        cloud.sensor.origin = Eigen::Vector3d::Zero();
      break;
    case NormalOrientation::kGrid:
      if (!has_grid) throw StageError(kStage, "orientation 'grid' needs a range grid, but the scan has none");
      use_grid = true;
      break;
    case NormalOrientation::kSensor:
      if (!cloud.sensor.origin)
        throw StageError(kStage, "orientation 'sensor' needs a sensor origin, but the scan gives none");
      break;
    case NormalOrientation::kViewDirection:
      normal_options.use_sensor = false;
      break;
  }
  // A scan without a grid seen from a known sensor origin may still be a spinning LiDAR's rings.
  if (!has_grid && !mesh_reference && cloud.sensor.origin) {
    ProjectionFit fit = fit_ring_projection(cloud.points, *cloud.sensor.origin);
    cloud.projection = fit.projection;
    s.projection = fit.projection ? fit.projection->brief() + " (rings)" : "none: " + fit.failure;
  }
  // The winding orients a mesh scan under auto only; the explicit rules keep their meaning.
  const bool use_mesh = mesh_reference && options.orientation == NormalOrientation::kAuto;
  if (mesh_reference && !use_mesh) cloud.normals.clear();
  normal_options.use_reference = use_grid || use_mesh;
  s.orientation = use_grid   ? "grid"
                  : use_mesh ? "mesh"
                             : (normal_options.use_sensor && cloud.sensor.origin ? "sensor" : "view_direction");

  s.resolution = own_resolution > 0 ? own_resolution : scan_resolution(cloud, threads);
  s.resolution_used = resolution > 0 ? resolution : s.resolution;
  if (!(s.resolution_used > 0)) {
    throw StageError(kStage,
                     "cannot measure the scan resolution (all points coincide); give lengths explicitly");
  }
  s.voxel_size = options.voxel_size.resolve(s.resolution_used);
  s.normal_radius = options.normal_radius.resolve(s.resolution_used);
  s.max_edge = options.max_edge.resolve(s.resolution_used);
  checkpoint();

  if (options.remove_outliers) {
    s.outliers = remove_statistical_outliers(cloud, options.outlier_neighbors, options.outlier_std_ratio,
                                             options.outlier_min_ratio, threads)
                     .removed;
    checkpoint();
  }
  if (use_grid) {
    s.grid = compute_grid_normals(cloud, s.max_edge, view, threads);
    checkpoint();
  }
  s.voxels = voxel_downsample(cloud, s.voxel_size, threads).voxels;
  checkpoint();

  normal_options.neighbors = options.normal_neighbors;
  normal_options.radius = s.normal_radius;
  normal_options.min_neighbors = options.min_neighbors_for_normal;
  normal_options.view_direction = view;
  s.normals = estimate_normals(cloud, normal_options, threads);
  s.no_normal = s.normals.dropped;
  s.points_out = cloud.size();
  if (cloud.empty()) throw StageError(kStage, "no point kept a normal (too few neighbours everywhere)");

  result.cloud = std::move(cloud);
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace s2m::preprocess
