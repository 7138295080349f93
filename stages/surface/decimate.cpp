#include "stages/surface/decimate.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModHausdorffT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <stdexcept>
#include <vector>

#include "pipeline/core/openmesh_messages.h"

namespace s2m::surface {
namespace {

struct Traits : public OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
  VertexAttributes(OpenMesh::Attributes::Status);
  EdgeAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status | OpenMesh::Attributes::Normal);
};
using Mesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;

}  // namespace

DecimateReport decimate_mesh(TriangleMesh& mesh, const DecimateOptions& options) {
  if (!(options.max_error > 0)) throw std::invalid_argument("decimate_mesh: max_error must be > 0");
  DecimateReport r;
  r.vertices_before = r.vertices_after = mesh.vertex_count();
  r.faces_before = r.faces_after = mesh.face_count();

  OpenMeshMessages messages;  // OpenMesh prints its complaints; they go into `why` instead
  Mesh om;
  std::vector<Mesh::VertexHandle> handles;
  handles.reserve(mesh.vertex_count());
  for (const Eigen::Vector3d& v : mesh.vertices) handles.push_back(om.add_vertex(Mesh::Point(v.x(), v.y(), v.z())));
  for (const auto& f : mesh.faces) {
    if (!om.add_face(handles[f[0]], handles[f[1]], handles[f[2]]).is_valid()) {
      r.why = "a face OpenMesh cannot connect (non-manifold edge or vertex)";
      if (const std::string said = messages.text(); !said.empty())
        r.why += ": OpenMesh says \"" + said + "\"";
      return r;
    }
  }
  // Each vertex's index in the input: halfedge collapses keep the survivors where they were, so
  // their colours and named values carry over.
  OpenMesh::VPropHandleT<int> original;
  om.add_property(original);
  for (Mesh::VertexHandle v : om.vertices()) om.property(original, v) = v.idx();
  for (Mesh::VertexHandle v : om.vertices()) {
    if (om.is_boundary(v)) {
      om.status(v).set_locked(true);
      ++r.boundary_vertices;
    }
  }
  om.update_face_normals();

  using Decimater = OpenMesh::Decimater::DecimaterT<Mesh>;
  Decimater decimater(om);
  OpenMesh::Decimater::ModQuadricT<Mesh>::Handle quadric;  // priority: the cheapest collapse first
  OpenMesh::Decimater::ModHausdorffT<Mesh>::Handle hausdorff;
  OpenMesh::Decimater::ModNormalFlippingT<Mesh>::Handle flipping;
  decimater.add(quadric);
  decimater.add(hausdorff);
  decimater.add(flipping);
  decimater.module(quadric).unset_max_err();
  decimater.module(hausdorff).set_tolerance(options.max_error);
  decimater.module(flipping).set_max_normal_deviation(options.max_normal_deviation_deg);
  if (!decimater.initialize()) {
    r.why = "the decimater's modules did not initialise";
    return r;
  }
  if (options.target_faces > 0)
    decimater.decimate_to_faces(0, options.target_faces);
  else
    decimater.decimate();
  om.garbage_collection();

  TriangleMesh out;
  out.vertices.reserve(om.n_vertices());
  const bool colors = mesh.has_colors();
  for (const TriangleMesh::Scalar& s : mesh.scalars)
    if (s.values.size() == mesh.vertex_count()) out.scalars.push_back({s.name, {}});
  for (Mesh::VertexHandle v : om.vertices()) {
    const Mesh::Point& p = om.point(v);
    out.vertices.emplace_back(p[0], p[1], p[2]);
    const int from = om.property(original, v);
    if (colors) out.colors.push_back(mesh.colors[from]);
    size_t k = 0;
    for (const TriangleMesh::Scalar& s : mesh.scalars)
      if (s.values.size() == mesh.vertex_count()) out.scalars[k++].values.push_back(s.values[from]);
  }
  out.faces.reserve(om.n_faces());
  for (Mesh::FaceHandle f : om.faces()) {
    std::array<int32_t, 3> tri{};
    int k = 0;
    for (Mesh::VertexHandle v : om.fv_range(f)) tri[k++] = v.idx();
    out.faces.push_back(tri);
  }
  mesh = std::move(out);
  r.ran = true;
  r.vertices_after = mesh.vertex_count();
  r.faces_after = mesh.face_count();
  return r;
}

}  // namespace s2m::surface
