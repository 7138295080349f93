// Vertex colours of the finished surface from the merged scan points: the points of every scan
// near a vertex blend into its colour, so two scans taken under different exposure meet in a
// gradient rather than a seam. Scans with intensity but no colour give grey levels.
#pragma once

#include <cstddef>

#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh.h"
#include "stages/surface/merge.h"

namespace s2m::surface {

struct ColorReport {
  bool colored = false;         // false: the merged points carry neither colour nor intensity
  bool from_intensity = false;  // grey levels from intensity (no colour in the scans)
  float intensity_low = 0, intensity_high = 0;  // intensities mapped to 0 and 255
  size_t unsupported = 0;       // vertices with no point within the radius: the nearest point's colour
};

// Each vertex gets the Gaussian-weighted mean (sigma = radius / 2) of the colours of its
// kColorNeighbors nearest merged points within `radius` (> 0), of whatever scans; without one
// there, the nearest point's colour. Intensity, when there is no colour, maps linearly from the
// merged points' 1st-99th percentile range to grey 0-255. Fills mesh.colors; deterministic for
// any thread count.
constexpr int kColorNeighbors = 16;
// `tree`, when given, is a KD-tree over merged.points (the caller's, shared with other steps).
ColorReport color_vertices(TriangleMesh& mesh, const MergedCloud& merged, double radius, int threads = 1,
                           const KdTree* tree = nullptr);

}  // namespace s2m::surface
