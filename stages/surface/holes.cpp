#include "stages/surface/holes.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <stdexcept>
#include <vector>

namespace s2m::surface {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;
using Halfedge = Mesh::Halfedge_index;

double border_length(const Mesh& m, Halfedge start) {
  double length = 0;
  Halfedge h = start;
  do {
    length += std::sqrt(CGAL::squared_distance(m.point(m.source(h)), m.point(m.target(h))));
    h = m.next(h);
  } while (h != start);
  return length;
}

}  // namespace

HoleReport fill_small_holes(TriangleMesh& mesh, double max_border) {
  if (!(max_border > 0)) throw std::invalid_argument("fill_small_holes: max_border must be > 0");
  HoleReport r;
  Mesh m;
  m.reserve(static_cast<Mesh::size_type>(mesh.vertex_count()), 0, static_cast<Mesh::size_type>(mesh.face_count()));
  for (const Eigen::Vector3d& v : mesh.vertices) m.add_vertex(Kernel::Point_3(v.x(), v.y(), v.z()));
  for (const auto& f : mesh.faces) {
    const Mesh::Face_index added =
        m.add_face(Mesh::Vertex_index(f[0]), Mesh::Vertex_index(f[1]), Mesh::Vertex_index(f[2]));
    if (added == Mesh::null_face()) {
      r.why = "a face CGAL's Surface_mesh cannot connect (non-manifold or inconsistently oriented)";
      return r;
    }
  }

  std::vector<Halfedge> borders;
  CGAL::Polygon_mesh_processing::extract_boundary_cycles(m, std::back_inserter(borders));
  r.holes = borders.size();
  // Lengths first: filling one hole does not change another's border.
  std::vector<double> lengths;
  for (Halfedge h : borders) lengths.push_back(border_length(m, h));
  const size_t faces_before = m.number_of_faces(), vertices_before = m.number_of_vertices();
  for (size_t i = 0; i < borders.size(); ++i) {
    if (lengths[i] > max_border) {
      if (r.shortest_open == 0 || lengths[i] < r.shortest_open) r.shortest_open = lengths[i];
      continue;
    }
    std::vector<Mesh::Face_index> faces;
    std::vector<Mesh::Vertex_index> vertices;
    const bool faired = std::get<0>(CGAL::Polygon_mesh_processing::triangulate_refine_and_fair_hole(
        m, borders[i], std::back_inserter(faces), std::back_inserter(vertices)));
    if (faces.empty()) continue;  // no triangulation found: the hole stays open
    ++r.filled;
    if (!faired) ++r.not_faired;
    r.longest_filled = std::max(r.longest_filled, lengths[i]);
  }
  r.faces_added = m.number_of_faces() - faces_before;
  r.vertices_added = m.number_of_vertices() - vertices_before;

  // Filling only adds: the original faces are untouched and keep their index (and their vertex
  // order, copied from the input); the patches' faces and vertices follow.
  if (m.has_garbage()) throw std::logic_error("fill_small_holes: CGAL removed elements while filling");
  TriangleMesh out;
  out.vertices = mesh.vertices;
  out.faces = mesh.faces;
  for (Mesh::Vertex_index v : m.vertices()) {
    if (v.idx() < vertices_before) continue;
    const Kernel::Point_3& p = m.point(v);
    out.vertices.emplace_back(p.x(), p.y(), p.z());
  }
  for (Mesh::Face_index f : m.faces()) {
    if (f.idx() < faces_before) continue;
    std::array<int32_t, 3> tri{};
    int k = 0;
    for (Mesh::Vertex_index v : CGAL::vertices_around_face(m.halfedge(f), m)) tri[k++] = static_cast<int32_t>(v.idx());
    out.faces.push_back(tri);
  }
  mesh = std::move(out);
  r.ran = true;
  return r;
}

}  // namespace s2m::surface
