#include "stages/surface/decimate.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_simplification/Edge_collapse_visitor_base.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Constrained_placement.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/GarlandHeckbert_plane_policies.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace s2m::surface {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
using VertexIndex = SurfaceMesh::Vertex_index;
namespace sms = CGAL::Surface_mesh_simplification;

// Stops at the first collapse whose quadric error (a sum of squared plane distances) exceeds the
// bound, or once the face count is reached. An interior collapse removes 3 edges and 2 faces.
struct StopAt {
  double max_cost;
  size_t faces_before, target_faces;
  template <class Profile>
  bool operator()(const typename Profile::FT& cost, const Profile&, std::size_t edges_before,
                  std::size_t edges_now) const {
    if (cost > max_cost) return true;
    if (target_faces == 0) return false;
    const size_t removed = 2 * (edges_before - edges_now) / 3;
    return faces_before <= target_faces + removed;
  }
};

// Refuses collapses that turn a face of the new star by more than the allowed angle (flipped
// faces are a special case).
struct BoundedNormalChange {
  double min_cos;
  template <class Profile>
  boost::optional<typename Profile::Point> operator()(const Profile& profile,
                                                      boost::optional<typename Profile::Point> placed) const {
    if (!placed) return placed;
    const auto& points = profile.vertex_point_map();
    // profile.triangles(): the faces of the edge first, then the rest of the star; in each, v1 is
    // the vertex the collapse moves to `placed`.
    auto it = profile.triangles().begin();
    if (profile.left_face_exists()) ++it;
    if (profile.right_face_exists()) ++it;
    for (; it != profile.triangles().end(); ++it) {
      const Point& p = get(points, it->v0);
      const Point& q = get(points, it->v1);
      const Point& r = get(points, it->v2);
      const Kernel::Vector_3 before = CGAL::cross_product(q - p, r - p);
      const Kernel::Vector_3 after = CGAL::cross_product(*placed - p, r - p);
      const double dot = before * after;
      const double norms = std::sqrt(before.squared_length() * after.squared_length());
      if (!(norms > 0) || dot < min_cos * norms) return boost::none;
    }
    return placed;
  }
};

// Which input vertex each vertex stands for: after a collapse the kept vertex takes the origin of
// whichever end of the edge lies nearer to where it was placed (a border end, when one is).
struct TrackOrigins : sms::Edge_collapse_visitor_base<SurfaceMesh> {
  std::vector<int32_t>* origin;
  template <class Profile>
  void OnCollapsed(const Profile& profile, VertexIndex kept) {
    const Point& placed = profile.surface_mesh().point(kept);
    const bool from_v0 =
        CGAL::squared_distance(placed, profile.p0()) < CGAL::squared_distance(placed, profile.p1());
    (*origin)[static_cast<size_t>(kept)] =
        (*origin)[static_cast<size_t>(from_v0 ? profile.v0() : profile.v1())];
  }
};

}  // namespace

DecimateReport decimate_mesh(TriangleMesh& mesh, const DecimateOptions& options) {
  if (!(options.max_error > 0)) throw std::invalid_argument("decimate_mesh: max_error must be > 0");
  DecimateReport r;
  r.vertices_before = r.vertices_after = mesh.vertex_count();
  r.faces_before = r.faces_after = mesh.face_count();

  SurfaceMesh sm;
  sm.reserve(mesh.vertex_count(), 3 * mesh.face_count() / 2 + mesh.vertex_count(), mesh.face_count());
  for (const Eigen::Vector3d& v : mesh.vertices) sm.add_vertex(Point(v.x(), v.y(), v.z()));
  for (const auto& f : mesh.faces) {
    if (sm.add_face(VertexIndex(f[0]), VertexIndex(f[1]), VertexIndex(f[2])) == SurfaceMesh::null_face()) {
      r.why = "a face the halfedge structure cannot connect (non-manifold edge or vertex)";
      return r;
    }
  }
  // Border edges are constrained: never collapsed, and an edge with one border end collapses onto
  // that end, so open borders keep their vertices where they are.
  auto constrained = sm.add_property_map<SurfaceMesh::Edge_index, bool>("e:constrained", false).first;
  for (SurfaceMesh::Edge_index e : sm.edges())
    if (sm.is_border(e)) put(constrained, e, true);
  for (VertexIndex v : sm.vertices())
    if (sm.is_border(v, false)) ++r.boundary_vertices;
  // Vertex indices stay put through the collapses (removed ones are only marked).
  std::vector<int32_t> origin(sm.number_of_vertices());
  for (size_t i = 0; i < origin.size(); ++i) origin[i] = static_cast<int32_t>(i);

  using Quadrics = sms::GarlandHeckbert_plane_policies<SurfaceMesh, Kernel>;
  Quadrics quadrics(sm);
  const sms::Constrained_placement<Quadrics::Get_placement, decltype(constrained)> placement(
      constrained, quadrics.get_placement());
  const StopAt stop{options.max_error * options.max_error, mesh.face_count(), options.target_faces};
  const BoundedNormalChange filter{std::cos(options.max_normal_deviation_deg * M_PI / 180.0)};
  TrackOrigins visitor;
  visitor.origin = &origin;
  sms::edge_collapse(sm, stop,
                     CGAL::parameters::get_cost(quadrics.get_cost())
                         .get_placement(placement)
                         .filter(filter)
                         .edge_is_constrained_map(constrained)
                         .visitor(visitor));

  TriangleMesh out;
  out.vertices.reserve(sm.number_of_vertices());
  const bool colors = mesh.has_colors();
  for (const TriangleMesh::Scalar& s : mesh.scalars)
    if (s.values.size() == mesh.vertex_count()) out.scalars.push_back({s.name, {}});
  std::vector<int32_t> renumbered(sm.num_vertices(), -1);
  for (VertexIndex v : sm.vertices()) {
    renumbered[static_cast<size_t>(v)] = static_cast<int32_t>(out.vertices.size());
    const size_t from = static_cast<size_t>(origin[static_cast<size_t>(v)]);
    const Point& p = sm.point(v);
    out.vertices.emplace_back(p.x(), p.y(), p.z());
    if (colors) out.colors.push_back(mesh.colors[from]);
    size_t k = 0;
    for (const TriangleMesh::Scalar& s : mesh.scalars)
      if (s.values.size() == mesh.vertex_count()) out.scalars[k++].values.push_back(s.values[from]);
  }
  out.faces.reserve(sm.number_of_faces());
  for (SurfaceMesh::Face_index f : sm.faces()) {
    std::array<int32_t, 3> tri{};
    int k = 0;
    for (VertexIndex v : sm.vertices_around_face(sm.halfedge(f)))
      tri[k++] = renumbered[static_cast<size_t>(v)];
    out.faces.push_back(tri);
  }
  mesh = std::move(out);
  r.ran = true;
  r.vertices_after = mesh.vertex_count();
  r.faces_after = mesh.face_count();
  return r;
}

}  // namespace s2m::surface
