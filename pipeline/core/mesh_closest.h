// Closest points on a triangle mesh (CGAL AABB tree of its faces): the partner of a point when
// scans are registered to a model instead of to each other (Besl & McKay's point-to-entity
// matching), with the face's normal and whether the point fell on the mesh's open border.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "pipeline/core/mesh.h"

namespace s2m {

class MeshClosestPoints {
 public:
  // Indexes the faces of positive area. Throws std::invalid_argument for a face index out of range
  // or a mesh without such faces.
  explicit MeshClosestPoints(const TriangleMesh& mesh);
  ~MeshClosestPoints();
  MeshClosestPoints(const MeshClosestPoints&) = delete;
  MeshClosestPoints& operator=(const MeshClosestPoints&) = delete;

  size_t faces() const;

  // For each query, the closest point on the mesh, its face's unit normal (by the winding) and the
  // squared distance; where that distance exceeds max_distance the entries are the closest point
  // anyway and `d2` says how far. `on_border` (optional) is 1 where the closest point lies on an
  // edge only one face uses: the query lies beyond the mesh's open border, so its partner is not
  // on the surface it continues. Exact, and identical for any thread count.
  void closest(const Eigen::Vector3f* queries, size_t count, std::vector<Eigen::Vector3f>* points,
               std::vector<Eigen::Vector3f>* normals, std::vector<float>* squared_distances,
               std::vector<uint8_t>* on_border, int threads = 1) const;

  // The distance from each query to the mesh, in double (CGAL's squared distance). Exact, and
  // identical for any thread count.
  std::vector<double> distances(const std::vector<Eigen::Vector3f>& queries, int threads = 1) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace s2m
