// Marching tetrahedra over an implicit function (negative inside) on a sparse grid: the zero set
// is tracked from the cubes holding seed points, optionally only within a band around the data.
// Shared by the Poisson and the MLS reconstructions.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "pipeline/core/mesh.h"
#include "pipeline/core/progress.h"

namespace s2m::surface {

// Marching tetrahedra over any implicit function (negative inside): the zero set is tracked
// from the grid cubes that contain a seed point, across every cube face whose corners change
// sign, so each connected piece of the level set that passes through a seed cube is meshed in
// full (closed when it stays within the bounds). Grid nodes lie at origin + spacing * (i, j, k)
// for 0 <= i, j, k < 2^20 and `evaluate` gets them in batches (it may evaluate a batch in
// parallel; it must be a pure function of the position). Exposed for tests with analytic
// functions. Throws StageError when more than max_cells cubes would be visited.
// With `in_band`, tracking enters only the cubes it accepts (seed cubes included): it gets cube
// centres in batches and sets (*keep)[i] to 1 for a cube that may be visited, 0 otherwise (a pure
// function of the position). The level set is then meshed within the accepted cubes only, open
// where it leaves them; neighbouring cubes still share their vertices.
struct LevelSetGrid {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double spacing = 1;
  size_t max_cells = 40'000'000;
};
using BatchEvaluator =
    std::function<void(const std::vector<Eigen::Vector3d>& positions, std::vector<double>* values)>;
using BatchCellFilter =
    std::function<void(const std::vector<Eigen::Vector3d>& centres, std::vector<uint8_t>* keep)>;
struct LevelSetResult {
  TriangleMesh mesh;
  size_t evaluations = 0;
  size_t surface_cells = 0;
  size_t cells_outside_band = 0;  // cubes tracking reached (seeds included) that in_band refused
};
LevelSetResult mesh_level_set(const BatchEvaluator& evaluate, const std::vector<Eigen::Vector3f>& seeds,
                              const LevelSetGrid& grid, const CancelToken* cancel = nullptr,
                              const BatchCellFilter& in_band = nullptr);


// The grid and band both reconstructions use: cubes of edge `spacing` over the seeds' bounding
// box grown by `margin` on every side; with band_distance > 0 only cubes
// within reach of band_points (nullptr: the seeds) are entered, and faces with a probe point
// (trim.h) farther than band_distance are dropped. `before_face_test` runs between meshing and
// that test (to free what the function held). Throws StageError for bad lengths, no seeds or a
// grid finer than 2^20 cubes per axis.
struct BandedLevelSet {
  LevelSetResult level;
  size_t faces_built = 0;         // every face extracted, before the band's edge
  size_t band_faces_dropped = 0;  // of those, dropped at the band's edge
};
BandedLevelSet mesh_level_set_near(const BatchEvaluator& evaluate, const std::vector<Eigen::Vector3f>& seeds,
                                   double spacing, double margin, double band_distance,
                                   const std::vector<Eigen::Vector3f>* band_points, size_t max_cells, int threads,
                                   const CancelToken* cancel = nullptr,
                                   const std::function<void()>& before_face_test = nullptr);

// Moves the mesh and the counts into a reconstruction's result (PoissonResult, MlsResult: the
// fields of the same names).
template <class Result>
void move_level_set_into(BandedLevelSet&& level, Result* result) {
  result->mesh = std::move(level.level.mesh);
  result->faces_built = level.faces_built;
  result->band_faces_dropped = level.band_faces_dropped;
  result->function_evaluations = level.level.evaluations;
  result->surface_cells = level.level.surface_cells;
  result->cells_outside_band = level.level.cells_outside_band;
}

}  // namespace s2m::surface
