// Mesh files through OpenMesh: PLY (binary or ascii), OBJ, OFF and STL (binary), the format
// chosen from the file extension. Vertex normals are written where the format carries them.
#pragma once

#include <Eigen/Core>
#include <string>

#include "pipeline/core/mesh.h"

namespace s2m {

enum class MeshFormat { kPly, kObj, kOff, kStl };

struct MeshWriteOptions {
  bool binary = true;    // PLY and STL; OBJ and OFF are always text
  bool normals = true;   // write vertex normals when the mesh has them and the format allows
  bool colors = true;    // write vertex colours when the mesh has them: PLY (uchar red green blue),
                         // OBJ ("v x y z r g b", channels in [0, 1]) and OFF (COFF); STL has none
  // Added to every vertex (a project's coordinate_offset, restoring georeferenced coordinates).
  // Non-zero: PLY gets double x y z, OBJ and OFF the shortest text that reads back to the same
  // double; STL, float only, is refused (IoError).
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  // Multiplies every vertex after the offset is added, (v + offset) x scale: a change of units on
  // export (> 0 and finite, IoError otherwise). Normals are unchanged.
  double scale = 1.0;
};

// The format for a path's extension (.ply .obj .off .stl, any case); throws IoError naming the
// path and the accepted extensions otherwise.
MeshFormat mesh_format_for(const std::string& path);
const char* mesh_format_name(MeshFormat format);  // "ply", "obj", "off", "stl"

// Writes atomically (temporary name in the same folder, then rename). Throws IoError.
void write_mesh(const std::string& path, const TriangleMesh& mesh, const MeshWriteOptions& options = {});

// Reads any of the four formats (STL's duplicated corners are merged back into shared vertices).
// Throws IoError naming the file when it is missing or cannot be parsed.
TriangleMesh read_mesh(const std::string& path);

}  // namespace s2m
