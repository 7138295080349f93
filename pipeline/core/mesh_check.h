// Mesh hygiene before a mesh is written: degenerate and duplicate faces removed, unreferenced
// vertices dropped, orientation made consistent (outward for closed surfaces), and a report of
// what was found (manifoldness, boundary edges, components).
#pragma once

#include <cstddef>

#include "pipeline/core/mesh.h"

namespace s2m {

struct MeshReport {
  size_t vertices = 0;
  size_t faces = 0;
  size_t degenerate_faces_removed = 0;  // repeated index or zero area
  size_t duplicate_faces_removed = 0;   // same vertex set as an earlier face
  size_t unreferenced_vertices_removed = 0;
  size_t faces_flipped = 0;              // to make orientation consistent / outward
  size_t boundary_edges = 0;             // edges with one face
  size_t non_manifold_edges = 0;         // edges with more than two faces
  size_t non_manifold_vertices = 0;      // vertices whose faces form more than one fan
  size_t components = 0;                 // face-connected pieces
  bool closed = false;                   // no boundary edges and no non-manifold edges
  size_t non_orientable_components = 0;  // pieces whose faces cannot all agree (Moebius-like)
  bool manifold() const { return non_manifold_edges == 0 && non_manifold_vertices == 0; }
};

// Cleans `mesh` in place and reports. Vertex order of surviving vertices is kept. Deterministic.
// - degenerate faces: a repeated vertex index, or twice the area <= 1e-12 x (longest edge)^2
//   (zero up to rounding);
// - duplicate faces: the same three vertices as an earlier face, in either orientation (the
//   first one stays);
// - vertices no face uses are removed (normals follow their vertices);
// - orientation: within each patch of faces joined by manifold edges (exactly two faces), faces
//   are flipped to agree with their neighbours (breadth-first from the patch's first face);
//   a closed component then faces outward (positive signed volume), an open patch keeps the
//   orientation the majority of its faces had. Vertex normals that then point against the
//   area-weighted normal of their faces are negated.
// Topology in the report is that of the cleaned mesh: components are face-connected through
// shared edges (two triangles touching only at a vertex are two components); a vertex is
// non-manifold when its faces form more than one fan of faces joined by edges through it (so a
// vertex on a non-manifold edge is not counted for that edge alone). Throws s2m::Error when a face
// refers to a vertex that does not exist.
MeshReport check_and_clean_mesh(TriangleMesh& mesh);

// Drops vertices no face uses (and their normals); survivors keep their order and the faces are
// renumbered. Returns how many were dropped. Face indices must be valid.
size_t remove_unreferenced_vertices(TriangleMesh& mesh);

// Reports without changing anything: exactly what check_and_clean_mesh would report on a copy
// (removal and flip counts are what it would remove / flip; topology is of the cleaned mesh).
MeshReport inspect_mesh(const TriangleMesh& mesh);

}  // namespace s2m
