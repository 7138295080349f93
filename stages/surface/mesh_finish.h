// Finishing steps of a reconstructed mesh before it is written: vertices where trimming left
// several separate fans are split (one vertex per fan), and per-vertex normals.
#pragma once

#include <cstddef>

#include "pipeline/core/mesh.h"

namespace s2m::surface {

// Gives each extra fan of faces around a vertex (faces joined through edges at that vertex) its
// own copy of the vertex, appended at the end; the fan holding the vertex's lowest face keeps
// the original. Removing faces from a manifold mesh leaves such "bow-tie" vertices; afterwards
// every vertex has a single fan. Returns the number of vertices added. Deterministic.
size_t split_nonmanifold_vertices(TriangleMesh& mesh);

// Fills mesh.normals (one unit vector per vertex; zero for a vertex no face uses or whose faces
// cancel): the angle-weighted mean of the incident face normals (Thürmer & Wüthrich), which
// does not depend on how the surface is split into triangles. Counter-clockwise faces give
// outward normals.
void compute_vertex_normals(TriangleMesh& mesh);

}  // namespace s2m::surface
