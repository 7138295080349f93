// Decimation of the finished surface: quadric edge collapses (Garland & Heckbert 1997) through
// OpenMesh's Decimater, each collapse bounded by the distance it moves the surface away from the
// vertices it had (Hausdorff module), so the result stays within a stated error of the mesh it
// came from. Boundary vertices are locked: open borders keep their exact shape.
#pragma once

#include <cstddef>
#include <string>

#include "pipeline/core/mesh.h"

namespace s2m::surface {

struct DecimateOptions {
  double max_error = 0;       // scan units: no collapse moves the surface farther from its points; > 0
  size_t target_faces = 0;    // stop once this few faces are left; 0 = as far as max_error allows
  double max_normal_deviation_deg = 45;  // no collapse turns a face's normal by more
};

struct DecimateReport {
  bool ran = false;           // false: the mesh could not be handed to the decimater (why says so)
  std::string why;            // empty when it ran
  size_t vertices_before = 0, faces_before = 0;
  size_t vertices_after = 0, faces_after = 0;
  size_t boundary_vertices = 0;  // locked
};

// Decimates `mesh` in place: vertex normals are dropped (recompute them); colours and named
// per-vertex values follow the vertices that stay (every one is an input vertex). Deterministic. A mesh
// OpenMesh's halfedge structure cannot hold (a non-manifold edge) is left as it is, ran = false.
// Throws std::invalid_argument for max_error <= 0.
DecimateReport decimate_mesh(TriangleMesh& mesh, const DecimateOptions& options);

}  // namespace s2m::surface
