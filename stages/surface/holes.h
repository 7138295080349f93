// Bounded hole filling of the finished surface: every hole whose border is shorter than a bound is
// closed by CGAL's triangulate, refine and fair (Liepa 2003); longer borders (the open edge of a
// scan, a region no scanner saw) stay open.
#pragma once

#include <cstddef>
#include <string>

#include "pipeline/core/mesh.h"

namespace s2m::surface {

struct HoleReport {
  bool ran = false;    // false: the mesh could not be handed to CGAL (why says so)
  std::string why;     // empty when it ran
  size_t holes = 0;    // border cycles found
  size_t filled = 0;   // of those, shorter than the bound and filled
  size_t not_faired = 0;  // filled, but the fairing's solve failed: the patch is refined, not smooth
  double longest_filled = 0;    // border length of the largest filled hole
  double shortest_open = 0;     // border length of the smallest hole left open; 0 = none
  size_t faces_added = 0;
  size_t vertices_added = 0;
};

// Fills, in place, every hole whose border is at most `max_border` long (> 0); vertex normals are
// dropped (recompute them). Original vertices and faces keep their order, new ones are appended.
// Deterministic. A mesh that is not an oriented 2-manifold with borders is left as it is
// (ran = false). Throws std::invalid_argument for max_border <= 0.
HoleReport fill_small_holes(TriangleMesh& mesh, double max_border);

}  // namespace s2m::surface
