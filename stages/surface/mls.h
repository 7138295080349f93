// An implicit surface without a global solve, for scenes: the moving-least-squares signed distance
// of oriented points (the IMLS surface of Kolluri 2005),
//   f(x) = sum_i w_i(x) n_i . (x - p_i) / sum_i w_i(x),   w_i = exp(-|x - p_i|^2 / h^2),
// over the k nearest points, negative inside (behind the normals). It is evaluated only in a band
// around the data and meshed by the narrow-band marching tetrahedra (level_set.h), so time and
// memory follow the surface. It does not close holes: where the data end, the surface ends.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh.h"
#include "pipeline/core/progress.h"

namespace s2m::surface {

// Lengths are absolute (scan units); the stage resolves `auto`.
struct MlsOptions {
  double grid_spacing = 0;   // cube edge of the level-set grid (> 0)
  double kernel_radius = 0;  // h of the Gaussian weights (> 0)
  int neighbors = 16;        // k nearest points each value averages, [1, 256]
  // Cubes are entered only within band_distance (+ 1.5 cube diagonals) of band_points, and faces
  // with a probe point beyond band_distance are dropped (> 0: the function is defined everywhere,
  // so without a band its zero set would run on along every plane to the grid's end).
  double band_distance = 0;
  const std::vector<Eigen::Vector3f>* band_points = nullptr;  // nullptr: the input points
  size_t max_cells = 40'000'000;                              // grid cubes visited at most
};

struct MlsResult {
  TriangleMesh mesh;  // no normals; oriented outward (normals point to f > 0)
  size_t input_points = 0;
  size_t function_evaluations = 0;
  size_t surface_cells = 0;
  size_t faces_built = 0;         // before the band's edge
  size_t band_faces_dropped = 0;  // dropped at the band's edge
  size_t cells_outside_band = 0;
  double mesh_seconds = 0;
};

// The function itself, over points and normals that must outlive it (exposed for tests).
class MlsFunction {
 public:
  MlsFunction(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
              double kernel_radius, int neighbors);
  // values[i] = f(at[i]); parallel over `threads`, the same for any thread count.
  void evaluate(const std::vector<Eigen::Vector3d>& at, std::vector<double>* values, int threads = 1) const;

 private:
  const std::vector<Eigen::Vector3f>& points_;
  const std::vector<Eigen::Vector3f>& normals_;
  KdTree tree_;
  double inv_h2_;
  int k_;
};

// Throws StageError("surface", ...) for fewer than 10 points, mismatched sizes or bad options;
// Cancelled between batches. Output identical for any thread count.
MlsResult mls_reconstruct(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                          const MlsOptions& options, int threads = 1, const CancelToken* cancel = nullptr);

}  // namespace s2m::surface
