// The in-memory triangle mesh every surface-side stage passes around: shared vertices, optional
// per-vertex normals and colours, and faces as vertex index triples (counter-clockwise seen from
// outside).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace s2m {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3d> normals;        // empty, or one unit normal per vertex
  std::vector<Eigen::Matrix<uint8_t, 3, 1>> colors;  // empty, or one RGB colour per vertex
  // Named per-vertex values (e.g. the surface's quality fields), each with one value per vertex;
  // PLY keeps them as float vertex properties, the other formats drop them.
  struct Scalar {
    std::string name;
    std::vector<float> values;
  };
  std::vector<Scalar> scalars;
  std::vector<std::array<int32_t, 3>> faces;   // indices into vertices

  size_t vertex_count() const { return vertices.size(); }
  size_t face_count() const { return faces.size(); }
  bool has_normals() const { return !normals.empty() && normals.size() == vertices.size(); }
  bool has_colors() const { return !colors.empty() && colors.size() == vertices.size(); }
};

}  // namespace s2m
