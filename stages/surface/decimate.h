// Decimation of the finished surface: edge collapses ordered and placed by Garland & Heckbert's
// plane quadrics (1997) through CGAL's surface mesh simplification. A collapse is taken only while
// its quadric error stays within a stated distance, so every vertex left lies within that distance
// of the planes of all the input faces it replaces. Border edges are never collapsed and an edge
// with one border end collapses onto that end: open borders keep their exact shape.
#pragma once

#include <cstddef>
#include <string>

#include "pipeline/core/mesh.h"

namespace s2m::surface {

struct DecimateOptions {
  double max_error = 0;       // scan units: the bound on each vertex's distance to its faces' planes; > 0
  size_t target_faces = 0;    // stop once this few faces are left; 0 = as far as max_error allows
  double max_normal_deviation_deg = 45;  // no collapse turns a face's normal by more
};

struct DecimateReport {
  bool ran = false;           // false: the mesh could not be handed to the decimater (why says so)
  std::string why;            // empty when it ran
  size_t vertices_before = 0, faces_before = 0;
  size_t vertices_after = 0, faces_after = 0;
  size_t boundary_vertices = 0;  // kept where they are
};

// Decimates `mesh` in place: vertex normals are dropped (recompute them); each vertex left keeps
// the colour and named per-vertex values it had as an input vertex (it moved by at most
// max_error). Deterministic. A mesh the halfedge structure cannot hold (a non-manifold edge or
// vertex) is left as it is, ran = false. Throws std::invalid_argument for max_error <= 0.
DecimateReport decimate_mesh(TriangleMesh& mesh, const DecimateOptions& options);

}  // namespace s2m::surface
