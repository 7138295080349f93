// Trimming of surface the data does not support (Poisson closes every hole with invented
// surface): faces far from the input points, faces in low sample density, small pieces.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh.h"

namespace s2m::surface {

struct TrimOptions {
  double max_distance = 0;         // drop faces with any point farther than this from the data; 0 = off
  double min_density = 0;          // drop faces whose sample density (points per area) is below this; 0 = off
  double density_radius = 0;       // radius the density is measured in (needed when min_density > 0)
  double min_component_share = 0;  // drop face-connected pieces with less than this share of the area

  // Throws StageError("surface", ...) naming the first field out of range (negative lengths or density, a
  // share outside [0, 1], min_density without a density_radius).
  void check() const;
};

struct TrimReport {
  size_t faces_before = 0;
  size_t faces_removed_distance = 0;
  size_t faces_removed_density = 0;
  size_t faces_removed_components = 0;
  size_t components_removed = 0;
  double area_before = 0;
  double area_removed = 0;
  size_t faces_after = 0;
  size_t vertices_removed = 0;  // vertices no surviving face uses any more
};

// Trims `mesh` in place against the data points (world frame). Deterministic for any thread count.
// The three rules apply in order, each to the faces the previous ones kept:
// 1. distance (max_distance > 0): a face goes when one of its seven probe points (corners, edge
//    midpoints, centroid) is farther than max_distance from its nearest data point.
//    Guarantee: every kept face has face_distance_to_points() <= max_distance, and every point of
//    a kept face is within max_distance + L / (2 sqrt 3) of a data point, L the face's longest
//    edge (the probes split the face into four half-size copies whose corners are probes; a point
//    of a triangle is never farther than longest edge / sqrt 3 from its nearest corner, and the
//    distance to the data is 1-Lipschitz). It does NOT promise that the whole face is within
//    max_distance: a face spanning a gap narrower than about 0.29 L between data on either side
//    keeps a stretch of unsupported surface. Every removed face does have a point beyond it.
// 2. density (min_density > 0): a face goes when the data points within density_radius of its
//    centroid, divided by pi * density_radius^2, are fewer than min_density per unit area.
// 3. components (min_component_share > 0): face-connected pieces (through shared edges) with less
//    than min_component_share of the area that is left go.
// Vertices no kept face uses are removed (survivors keep their order; normals follow them).
TrimReport trim_mesh(TriangleMesh& mesh, const std::vector<Eigen::Vector3f>& points,
                     const TrimOptions& options, int threads = 1);

// Rule 1 of trim_mesh alone, against a tree over the data: removes the faces with a probe point
// farther than max_distance (> 0) and the vertices no kept face uses (survivors keep their order).
// Scores faces exactly as trim_mesh does, so trimming the result with max_distance removes nothing
// more. Returns the number of faces removed. Deterministic for any thread count.
size_t remove_far_faces(TriangleMesh& mesh, const KdTree& data_tree, double max_distance, int threads = 1);

// Largest distance from any point of face f (corners, edge midpoints, centroid) to the data.
// Exposed for tests: after trimming with max_distance d, every face scores <= d.
double face_distance_to_points(const TriangleMesh& mesh, size_t face, const KdTree& data_tree);

}  // namespace s2m::surface
