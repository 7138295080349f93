// Marching tetrahedra over an implicit function on a sparse grid, tracked from seed cubes (see
// level_set.h).
#include "stages/surface/level_set.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include "pipeline/core/errors.h"
#include "pipeline/core/kdtree.h"
#include "stages/surface/trim.h"

namespace s2m::surface {

namespace {

constexpr const char* kStage = "surface";

// ---- grid keys ----------------------------------------------------------------------------------
// A node or cube (i, j, k), each in [0, 2^20), packed into 60 bits; an edge between two corners of
// one Kuhn tetrahedron is its lower node's key times 8 plus the axis bits of the step to the upper.
constexpr int kBits = 20;
constexpr int64_t kGridSize = int64_t{1} << kBits;

uint64_t pack(int64_t i, int64_t j, int64_t k) {
  return (static_cast<uint64_t>(i) << (2 * kBits)) | (static_cast<uint64_t>(j) << kBits) |
         static_cast<uint64_t>(k);
}
std::array<int64_t, 3> unpack(uint64_t key) {
  const uint64_t mask = (uint64_t{1} << kBits) - 1;
  return {static_cast<int64_t>(key >> (2 * kBits)), static_cast<int64_t>((key >> kBits) & mask),
          static_cast<int64_t>(key & mask)};
}
// Corner c of a cube (bit 0: +x, bit 1: +y, bit 2: +z).
uint64_t corner_key(uint64_t cell, int c) {
  return cell + (static_cast<uint64_t>(c & 1) << (2 * kBits)) +
         (static_cast<uint64_t>((c >> 1) & 1) << kBits) + static_cast<uint64_t>((c >> 2) & 1);
}

// The six tetrahedra of a cube around its main diagonal (corner 0 to 7): each follows one order
// of the three axes. Neighbouring cubes split their shared face along the same diagonal, so the
// tetrahedra fit face to face through the whole grid.
constexpr int kTets[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7},
                             {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};

// Keeps edge vertices off the grid nodes, so no triangle collapses when a node value is ~0.
constexpr double kMinEdgeFraction = 1e-3;

}  // namespace

LevelSetResult mesh_level_set(const BatchEvaluator& evaluate, const std::vector<Eigen::Vector3f>& seeds,
                              const LevelSetGrid& grid, const CancelToken* cancel,
                              const BatchCellFilter& in_band) {
  if (!(grid.spacing > 0) || !std::isfinite(grid.spacing)) {
    throw StageError(kStage, "marching tetrahedra: grid spacing must be > 0");
  }
  const auto node_position = [&](uint64_t key) {
    const auto ijk = unpack(key);
    return Eigen::Vector3d(grid.origin.x() + grid.spacing * static_cast<double>(ijk[0]),
                           grid.origin.y() + grid.spacing * static_cast<double>(ijk[1]),
                           grid.origin.z() + grid.spacing * static_cast<double>(ijk[2]));
  };

  LevelSetResult result;
  std::vector<Eigen::Vector3d> centres;
  std::vector<uint8_t> keep;
  // Keeps the cubes of `cells` that in_band accepts (all of them without a band), in their order.
  const auto keep_in_band = [&](std::vector<uint64_t>* cells) {
    if (!in_band || cells->empty()) return;
    centres.resize(cells->size());
    for (size_t i = 0; i < cells->size(); ++i)
      centres[i] = node_position((*cells)[i]) + Eigen::Vector3d::Constant(0.5 * grid.spacing);
    keep.assign(cells->size(), 0);
    in_band(centres, &keep);
    size_t n = 0;
    for (size_t i = 0; i < cells->size(); ++i) {
      if (keep[i]) (*cells)[n++] = (*cells)[i];
    }
    result.cells_outside_band += cells->size() - n;
    cells->resize(n);
  };

  std::vector<uint64_t> frontier;
  frontier.reserve(seeds.size());
  for (const Eigen::Vector3f& s : seeds) {
    const Eigen::Vector3d g = (s.cast<double>() - grid.origin) / grid.spacing;
    if (!g.allFinite()) continue;
    const std::array<double, 3> f = {std::floor(g.x()), std::floor(g.y()), std::floor(g.z())};
    if (f[0] < 0 || f[1] < 0 || f[2] < 0 || f[0] >= kGridSize - 1 || f[1] >= kGridSize - 1 ||
        f[2] >= kGridSize - 1)
      continue;
    frontier.push_back(
        pack(static_cast<int64_t>(f[0]), static_cast<int64_t>(f[1]), static_cast<int64_t>(f[2])));
  }
  std::sort(frontier.begin(), frontier.end());
  frontier.erase(std::unique(frontier.begin(), frontier.end()), frontier.end());

  std::unordered_set<uint64_t> visited(frontier.begin(), frontier.end());  // entered or refused
  keep_in_band(&frontier);
  std::unordered_map<uint64_t, double> values;
  std::vector<uint64_t> surface_cells;
  std::vector<uint64_t> need;
  std::vector<Eigen::Vector3d> positions;
  std::vector<double> batch;

  // Tracking in waves: every node a wave needs is evaluated in one batch (parallel inside the
  // evaluator), then the next wave is the sorted set of new neighbours, so the order of work, and
  // with it the output, does not depend on threads.
  while (!frontier.empty()) {
    if (cancel) cancel->check();
    if (visited.size() > grid.max_cells) {
      throw StageError(kStage, "marching tetrahedra: more than " + std::to_string(grid.max_cells) +
                                   " grid cubes; the grid spacing is too fine for this surface");
    }
    need.clear();
    for (uint64_t cell : frontier) {
      for (int c = 0; c < 8; ++c) {
        const uint64_t key = corner_key(cell, c);
        if (values.find(key) == values.end()) need.push_back(key);
      }
    }
    std::sort(need.begin(), need.end());
    need.erase(std::unique(need.begin(), need.end()), need.end());
    positions.resize(need.size());
    for (size_t i = 0; i < need.size(); ++i) positions[i] = node_position(need[i]);
    batch.assign(need.size(), 0.0);
    evaluate(positions, &batch);
    for (size_t i = 0; i < need.size(); ++i) values.emplace(need[i], batch[i]);
    result.evaluations += need.size();

    std::vector<uint64_t> next;
    for (uint64_t cell : frontier) {
      bool negative[8];
      int count = 0;
      for (int c = 0; c < 8; ++c) {
        negative[c] = values.at(corner_key(cell, c)) < 0;
        count += negative[c] ? 1 : 0;
      }
      if (count == 0 || count == 8) continue;
      surface_cells.push_back(cell);
      const auto ijk = unpack(cell);
      for (int axis = 0; axis < 3; ++axis) {
        for (int side = 0; side < 2; ++side) {
          int face_negative = 0;
          for (int c = 0; c < 8; ++c) {
            if (((c >> axis) & 1) == side) face_negative += negative[c] ? 1 : 0;
          }
          if (face_negative == 0 || face_negative == 4) continue;
          std::array<int64_t, 3> n = ijk;
          n[axis] += side == 1 ? 1 : -1;
          if (n[axis] < 0 || n[axis] >= kGridSize - 1) continue;
          const uint64_t key = pack(n[0], n[1], n[2]);
          if (visited.insert(key).second) next.push_back(key);
        }
      }
    }
    std::sort(next.begin(), next.end());
    keep_in_band(&next);
    frontier.swap(next);
  }
  std::sort(surface_cells.begin(), surface_cells.end());
  result.surface_cells = surface_cells.size();

  // Extraction: one vertex per sign-changing tetrahedron edge, shared through the edge key.
  TriangleMesh& mesh = result.mesh;
  std::unordered_map<uint64_t, int32_t> edge_vertex;
  edge_vertex.reserve(surface_cells.size() * 4);
  const auto vertex_on = [&](uint64_t cell, int ca, int cb) {
    if (ca > cb) std::swap(ca, cb);  // Kuhn corners nest: ca's axis bits are a subset of cb's
    const uint64_t lo = corner_key(cell, ca);
    const uint64_t hi = corner_key(cell, cb);
    const uint64_t key = lo * 8 + static_cast<uint64_t>(ca ^ cb);
    const auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    const double va = values.at(lo);
    const double vb = values.at(hi);
    const double t = std::clamp(va / (va - vb), kMinEdgeFraction, 1.0 - kMinEdgeFraction);
    const Eigen::Vector3d pa = node_position(lo);
    const Eigen::Vector3d pb = node_position(hi);
    const int32_t index = static_cast<int32_t>(mesh.vertices.size());
    mesh.vertices.push_back(pa + t * (pb - pa));
    edge_vertex.emplace(key, index);
    return index;
  };
  for (uint64_t cell : surface_cells) {
    double v[8];
    Eigen::Vector3d p[8];
    for (int c = 0; c < 8; ++c) {
      const uint64_t key = corner_key(cell, c);
      v[c] = values.at(key);
      p[c] = node_position(key);
    }
    for (const auto& tet : kTets) {
      int neg[4], pos[4];
      int n_neg = 0, n_pos = 0;
      for (int c : tet) {
        if (v[c] < 0) {
          neg[n_neg++] = c;
        } else {
          pos[n_pos++] = c;
        }
      }
      if (n_neg == 0 || n_pos == 0) continue;
      Eigen::Vector3d toward_outside = Eigen::Vector3d::Zero();
      for (int i = 0; i < n_pos; ++i) toward_outside += p[pos[i]] / n_pos;
      for (int i = 0; i < n_neg; ++i) toward_outside -= p[neg[i]] / n_neg;
      const auto emit = [&](int32_t a, int32_t b, int32_t c) {
        const Eigen::Vector3d normal =
            (mesh.vertices[b] - mesh.vertices[a]).cross(mesh.vertices[c] - mesh.vertices[a]);
        if (normal.dot(toward_outside) < 0) std::swap(b, c);
        mesh.faces.push_back({a, b, c});
      };
      if (n_neg == 1 || n_pos == 1) {
        const int lone = n_neg == 1 ? neg[0] : pos[0];
        const int* others = n_neg == 1 ? pos : neg;
        emit(vertex_on(cell, lone, others[0]), vertex_on(cell, lone, others[1]),
             vertex_on(cell, lone, others[2]));
      } else {
        // Two against two: the four crossing edges form the cycle ac, ad, bd, bc.
        const int32_t ac = vertex_on(cell, neg[0], pos[0]);
        const int32_t ad = vertex_on(cell, neg[0], pos[1]);
        const int32_t bd = vertex_on(cell, neg[1], pos[1]);
        const int32_t bc = vertex_on(cell, neg[1], pos[0]);
        emit(ac, ad, bd);
        emit(ac, bd, bc);
      }
    }
  }
  return result;
}

BandedLevelSet mesh_level_set_near(const BatchEvaluator& evaluate, const std::vector<Eigen::Vector3f>& seeds,
                                   double spacing, double margin, double band_distance,
                                   const std::vector<Eigen::Vector3f>* band_points, size_t max_cells, int threads,
                                   const CancelToken* cancel, const std::function<void()>& before_face_test) {
  if (seeds.empty()) throw StageError(kStage, "marching tetrahedra: no seed points");
  if (!(spacing > 0) || !std::isfinite(spacing)) throw StageError(kStage, "grid_spacing: must be > 0");
  if (!(band_distance >= 0) || !std::isfinite(band_distance)) {
    throw StageError(kStage, "band_distance: must be a finite length >= 0 (0 = no band)");
  }
  if (band_distance > 0 && band_points && band_points->empty()) {
    throw StageError(kStage, "band_points: the band needs at least one point");
  }
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const auto& p : seeds) {
    lo = lo.cwiseMin(p.cast<double>());
    hi = hi.cwiseMax(p.cast<double>());
  }
  LevelSetGrid grid;
  grid.spacing = spacing;
  if (!(margin >= 0) || !std::isfinite(margin)) throw StageError(kStage, "marching tetrahedra: margin must be >= 0");
  // Nodes are offset by half a cube from round coordinates so they rarely fall on input points.
  grid.origin = lo - Eigen::Vector3d::Constant(margin + 0.5 * spacing);
  grid.max_cells = max_cells;
  const double cells_per_axis = ((hi - lo).maxCoeff() + 2 * margin) / spacing;
  if (cells_per_axis >= static_cast<double>(kGridSize - 2)) {
    throw StageError(kStage, "grid_spacing: too fine for the extent of the data (more than 2^20 cubes per axis)");
  }
  std::unique_ptr<KdTree> band_tree;
  BatchCellFilter in_band;
  if (band_distance > 0) {
    band_tree = std::make_unique<KdTree>(band_points ? *band_points : seeds);
    // A cube can hold a face that passes the distance test only if its centre is within
    // band_distance + half a diagonal of the data. The cubes around those (one diagonal further)
    // are entered too: every vertex of a kept face is then made by the same cube, in the same
    // order, as without the band. Where tracking inside the band reaches the cubes it reached
    // without it, the result is the unbanded mesh trimmed by distance, vertex order included.
    // 1 % of a cube of slack covers float rounding.
    const float reach = static_cast<float>(band_distance + (1.5 * std::sqrt(3.0) + 0.01) * spacing);
    in_band = [&band_tree, reach, threads](const std::vector<Eigen::Vector3d>& centres, std::vector<uint8_t>* keep) {
      std::vector<Eigen::Vector3f> queries(centres.size());
      for (size_t i = 0; i < centres.size(); ++i) queries[i] = centres[i].cast<float>();
      std::vector<int> nearest;
      std::vector<float> squared;
      band_tree->knn_within(queries.data(), queries.size(), 1, reach, &nearest, &squared, threads);
      for (size_t i = 0; i < centres.size(); ++i) (*keep)[i] = nearest[i] >= 0 ? 1 : 0;
    };
  }
  BandedLevelSet out;
  out.level = mesh_level_set(evaluate, seeds, grid, cancel, in_band);
  if (before_face_test) before_face_test();
  out.faces_built = out.level.mesh.face_count();
  if (band_tree) out.band_faces_dropped = remove_far_faces(out.level.mesh, *band_tree, band_distance, threads);
  return out;
}

}  // namespace s2m::surface
