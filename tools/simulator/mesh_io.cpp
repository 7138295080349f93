// read_mesh (declared in shapes.h): triangle meshes from PLY/OBJ/OFF files through OpenMesh.
// Kept in its own file because OpenMesh's property templates trip -Wmaybe-uninitialized when
// they are instantiated (a default-constructed VectorT is copied); the warning is silenced here only.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <algorithm>
#include <cctype>
#include <filesystem>

#include "pipeline/core/errors.h"
#include "pipeline/core/text.h"
#include "tools/simulator/shapes.h"

namespace s2m {

namespace {


// OpenMesh reports problems on its own streams; library code must not print, so silence them
// while reading and restore their state afterwards.
class QuietOpenMesh {
 public:
  QuietOpenMesh() : err_(omerr().is_enabled()), log_(omlog().is_enabled()), out_(omout().is_enabled()) {
    omerr().disable();
    omlog().disable();
    omout().disable();
  }
  ~QuietOpenMesh() {
    if (err_) omerr().enable();
    if (log_) omlog().enable();
    if (out_) omout().enable();
  }
  QuietOpenMesh(const QuietOpenMesh&) = delete;
  QuietOpenMesh& operator=(const QuietOpenMesh&) = delete;

 private:
  bool err_, log_, out_;
};

// Double-precision points: a mesh in metres far from its origin keeps its detail.
struct DoubleTraits : public OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
};
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<DoubleTraits>;

}  // namespace

TriangleMesh read_mesh(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext != ".ply" && ext != ".obj" && ext != ".off") {
    throw IoError(path, "unsupported mesh format '" + ext + "' (use .ply, .obj or .off)");
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw IoError(path, "no such file");
  OmMesh om;
  bool ok = false;
  {
    QuietOpenMesh quiet;
    ok = OpenMesh::IO::read_mesh(om, path);
  }
  if (!ok) throw IoError(path, "cannot read the mesh (OpenMesh reader failed)");
  if (om.n_faces() == 0) throw IoError(path, "the file holds no faces");
  TriangleMesh mesh;
  mesh.vertices.reserve(om.n_vertices());
  for (const auto& v : om.vertices()) {
    const auto& p = om.point(v);
    mesh.vertices.emplace_back(p[0], p[1], p[2]);
    if (!mesh.vertices.back().allFinite()) throw IoError(path, "a vertex has a non-finite coordinate");
  }
  // OpenMesh's TriMesh has already split polygons into triangles.
  mesh.faces.reserve(om.n_faces());
  for (const auto& f : om.faces()) {
    Eigen::Vector3i tri;
    int k = 0;
    for (const auto& v : om.fv_range(f)) {
      if (k < 3) tri[k] = v.idx();
      ++k;
    }
    if (k == 3) mesh.faces.push_back(tri);
  }
  return mesh;
}

}  // namespace s2m
