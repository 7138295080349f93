// First-hit ray casting against a triangle mesh (CGAL AABB tree, exact predicates), shared by the
// turntable scanner, the LiDAR and the depth camera. CGAL stays behind this header.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <optional>

#include "pipeline/core/mesh.h"

namespace s2m {

// The first surface a ray meets.
struct RayHit {
  double range = 0;          // distance from the ray origin along the unit direction
  Eigen::Vector3d normal;    // unit normal of the hit triangle, turned to face the ray origin
  double cos_incidence = 1;  // cosine of the angle between the normal and the reversed ray, [0, 1]
};

// Builds the tree once; cast() may then be called from many threads at once.
class RayCaster {
 public:
  // Throws std::invalid_argument for a face index out of range or a mesh without a
  // non-degenerate triangle (zero-area triangles are skipped: they cannot be hit).
  explicit RayCaster(const TriangleMesh& mesh);
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  // The first hit of the ray origin + s * direction, s > 0 (direction unit length), or nullopt
  // when it meets nothing or runs inside a triangle's plane (no return there either).
  std::optional<RayHit> cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace s2m
