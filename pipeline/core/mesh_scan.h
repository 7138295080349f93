// Scans delivered as meshes (OBJ, STL; PLY faces are handled in scan_io): the vertices become the
// points, each with the area-weighted normal of its faces as the reference orientation. Kept in
// s2m_core without OpenMesh so read_point_cloud stays the one entry point (docs/architecture.md).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/core/point_cloud.h"

namespace s2m {

// Polygons as vertex index runs: polygon f has indices[offsets[f] .. offsets[f + 1]).
struct PolygonSoup {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<uint32_t> offsets{0};
  std::vector<int32_t> indices;

  size_t polygon_count() const { return offsets.size() - 1; }
};

// Per-vertex unit normals: the sum over incident polygons of their vector areas (so larger faces
// weigh more, and the winding gives the side), normalised; zero for a vertex no polygon with a
// non-zero area touches. Indices must be valid.
std::vector<Eigen::Vector3f> area_weighted_vertex_normals(const PolygonSoup& mesh);

// Wavefront OBJ: "v x y z [w]" and "f a b c ..." (a, a/t, a//n, a/t/n; negative = relative).
// Other statements (vn, vt, groups, materials, lines) are ignored. Throws IoError with the line.
// `offset` is subtracted from the vertices (in double, see local_point).
PolygonSoup read_obj_polygons(const std::string& path,
                              const Eigen::Vector3d& offset = Eigen::Vector3d::Zero());

// STL, binary (told by its size: 84 + 50 bytes per triangle) or ASCII; the facet normals are not
// read (the winding decides) and exactly equal corners are welded into one vertex.
PolygonSoup read_stl_polygons(const std::string& path,
                              const Eigen::Vector3d& offset = Eigen::Vector3d::Zero());

// The mesh's vertices as points with area-weighted normals.
PointCloud cloud_from_polygons(const PolygonSoup& mesh);

}  // namespace s2m
