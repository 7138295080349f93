// Per-vertex quality of the finished surface, the scalar fields users judge a mesh by (CloudCompare
// and MeshLab show PLY vertex properties as such): how far the surface is from the data, how
// densely the data cover it, and how many scans saw it.
#pragma once

#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh.h"
#include "stages/surface/merge.h"

namespace s2m::surface {

// Names of the fields add_vertex_quality() appends to mesh.scalars.
constexpr const char* kDistanceToData = "distance_to_data";  // to the nearest merged point, scan units
constexpr const char* kPointDensity = "point_density";       // merged points per scan unit^2 around
constexpr const char* kScanCount = "scan_count";             // scans with a point within the radius

// Appends the three fields (replacing earlier ones of the same names), from the
// kQualityNeighbors nearest merged (unthinned) points within `radius` (> 0) of each vertex:
// density is k / (pi d_k^2) when all k lie within it (d_k the k-th distance), else the count over
// pi radius^2; scan count is the number of scans among them. Deterministic for any thread count.
constexpr int kQualityNeighbors = 16;
// `tree`, when given, is a KD-tree over merged.points (the caller's, shared with other steps).
void add_vertex_quality(TriangleMesh& mesh, const MergedCloud& merged, double radius, int threads = 1,
                        const KdTree* tree = nullptr);

}  // namespace s2m::surface
