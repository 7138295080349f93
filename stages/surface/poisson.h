// Poisson surface reconstruction: CGAL's implicit function (Kazhdan et al. 2006, solved on a
// refined 3D Delaunay triangulation) from oriented points, and its zero level set meshed either
// by our marching tetrahedra on a narrow-band grid (fast, deterministic, fine) or by CGAL's
// surface mesher (Delaunay refinement with angle/radius/distance bounds).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "pipeline/core/mesh.h"
#include "pipeline/core/progress.h"
#include "stages/surface/level_set.h"

namespace s2m::surface {

enum class PoissonMesher {
  kMarchingTetrahedra,  // zero set tracked through a grid of cubes (6 tetrahedra each) from the input points
  kDelaunay,            // CGAL make_surface_mesh with Surface_mesh_default_criteria_3
};

// Lengths here are absolute (scan units); the stage resolves `auto`.
struct PoissonOptions {
  PoissonMesher mesher = PoissonMesher::kMarchingTetrahedra;
  double grid_spacing = 0;  // marching tetrahedra: cube edge (> 0)
  double angle = 20;        // Delaunay mesher: lower bound of facet angles, degrees (0, 30]
  double radius = 0;        // Delaunay mesher: upper bound of surface Delaunay ball radii (> 0)
  double distance = 0;      // Delaunay mesher: upper bound of ball centre to surface distance (> 0)
  // CGAL's two-pass refinement: a first solve on a 2 % sample sizes the triangulation of the second,
  // giving smoother surface over holes at roughly twice the solve time.
  bool smoother_hole_filling = false;
  uint64_t seed = 1;              // Delaunay mesher: its initial points are random (CGAL's default generator)
  size_t max_cells = 40'000'000;  // marching tetrahedra: grid cubes visited at most (memory guard)
  // Marching tetrahedra only where distance trimming could keep surface: when > 0, only cubes whose
  // centre lies within band_distance + 1.5 cube diagonals of a band point are evaluated, and faces
  // with a probe point (trim.h) farther than band_distance from the band points are dropped. 0 = off:
  // every level-set piece through the data is meshed in full (watertight).
  double band_distance = 0;
  // The points the band is measured from (trimming's data, e.g. the unthinned merged points); they
  // must outlive the call. nullptr: the input points.
  const std::vector<Eigen::Vector3f>* band_points = nullptr;
};

struct PoissonResult {
  TriangleMesh mesh;  // no normals; orientation outward (normals point to f > 0)
  size_t input_points = 0;
  size_t triangulation_vertices = 0;  // of CGAL's refined Delaunay triangulation
  size_t function_evaluations = 0;    // grid nodes (marching tetrahedra)
  size_t surface_cells = 0;           // cubes the zero set crosses (marching tetrahedra)
  size_t faces_built = 0;             // marching tetrahedra: every face extracted, before the band's edge
  size_t band_faces_dropped = 0;      // of those, dropped at the band's edge (a probe beyond band_distance)
  size_t cells_outside_band = 0;      // cubes the tracking reached but did not enter (outside the band)
  double solve_seconds = 0;           // implicit function: refinement + linear solve
  double mesh_seconds = 0;
};

// Throws StageError("surface", ...) for fewer than 10 points, mismatched sizes, bad options, a
// failed solve or a grid over max_cells; Cancelled between steps when `cancel` says so. The
// implicit function is negative inside. Output identical for any thread count.
PoissonResult poisson_reconstruct(const std::vector<Eigen::Vector3f>& points,
                                  const std::vector<Eigen::Vector3f>& normals, const PoissonOptions& options,
                                  int threads = 1, const CancelToken* cancel = nullptr);

}  // namespace s2m::surface
