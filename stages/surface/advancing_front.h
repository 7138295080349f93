// Advancing-front surface reconstruction (CGAL, Cohen-Steiner & Da 2004): an interpolating
// mesh whose vertices are the input points, for clean and dense data without large holes.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "pipeline/core/mesh.h"

namespace s2m::surface {

struct AdvancingFrontOptions {
  // Candidate triangles next to the front whose circumradius exceeds this many times that of the
  // front triangle are rejected when they leave the beta wedge (CGAL's radius_ratio_bound).
  double radius_ratio_bound = 5.0;
  double beta = 0.52;  // half the opening angle of that wedge, radians (CGAL's beta), in (0, pi/2)
};

struct AdvancingFrontResult {
  TriangleMesh mesh;  // vertices = the input points that are used, in input order
  size_t input_points = 0;
  size_t faces_flipped = 0;  // pieces turned so their normals agree with the input normals
  double seconds = 0;
};

// Throws StageError("surface", ...) for fewer than 4 points, mismatched sizes or bad options.
// Each face-connected piece is oriented so that most of its vertices' face normals agree with
// the input normals (the front's own orientation is arbitrary). Deterministic.
AdvancingFrontResult advancing_front_reconstruct(const std::vector<Eigen::Vector3f>& points,
                                                 const std::vector<Eigen::Vector3f>& normals,
                                                 const AdvancingFrontOptions& options);

}  // namespace s2m::surface
