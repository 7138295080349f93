// RayCaster (ray_caster.h): the mesh's triangles in a CGAL AABB tree, queried with first_intersection.
#include "tools/simulator/ray_caster.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <stdexcept>
#include <vector>

namespace s2m {

namespace {

// Exact predicates: with Simple_cartesian<double> a ray passing (within rounding) through an
// edge shared by two triangles can miss both, and the scanner then sees through a closed
// surface; symmetric rigs and meshes make such rays common. Constructions stay in double.
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Triangle = Kernel::Triangle_3;
using TriangleIterator = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, TriangleIterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

}  // namespace

struct RayCaster::Impl {
  std::vector<Triangle> triangles;
  std::vector<Eigen::Vector3d> normals;
  Tree tree;
};

RayCaster::RayCaster(const TriangleMesh& mesh) : impl_(std::make_unique<Impl>()) {
  impl_->triangles.reserve(mesh.faces.size());
  impl_->normals.reserve(mesh.faces.size());
  const int nv = static_cast<int>(mesh.vertices.size());
  for (const auto& f : mesh.faces) {
    if (*std::min_element(f.begin(), f.end()) < 0 || *std::max_element(f.begin(), f.end()) >= nv) {
      throw std::invalid_argument("mesh face index out of range");
    }
    const Eigen::Vector3d& a = mesh.vertices[f[0]];
    const Eigen::Vector3d& b = mesh.vertices[f[1]];
    const Eigen::Vector3d& c = mesh.vertices[f[2]];
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (!(n.norm() > 0)) continue;  // a zero-area triangle cannot be hit and upsets CGAL
    impl_->triangles.emplace_back(Kernel::Point_3(a.x(), a.y(), a.z()), Kernel::Point_3(b.x(), b.y(), b.z()),
                                  Kernel::Point_3(c.x(), c.y(), c.z()));
    impl_->normals.push_back(n.normalized());
  }
  if (impl_->triangles.empty()) throw std::invalid_argument("mesh has no non-degenerate triangle");
  impl_->tree.insert(impl_->triangles.cbegin(), impl_->triangles.cend());
  impl_->tree.build();  // now, not lazily on the first query: queries run concurrently
}

RayCaster::~RayCaster() = default;

std::optional<RayHit> RayCaster::cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const {
  const Kernel::Ray_3 ray(Kernel::Point_3(origin.x(), origin.y(), origin.z()),
                          Kernel::Vector_3(direction.x(), direction.y(), direction.z()));
  const auto hit = impl_->tree.first_intersection(ray);
  if (!hit) return std::nullopt;
  const Kernel::Point_3* point = boost::get<Kernel::Point_3>(&hit->first);
  if (point == nullptr) return std::nullopt;  // the ray runs inside a triangle's plane
  const size_t face = static_cast<size_t>(hit->second - impl_->triangles.cbegin());
  RayHit out;
  out.normal = impl_->normals[face];
  out.cos_incidence = -direction.dot(out.normal);
  if (out.cos_incidence < 0) {  // meshes read from files may be oriented either way
    out.normal = -out.normal;
    out.cos_incidence = -out.cos_incidence;
  }
  out.range = (Eigen::Vector3d(point->x(), point->y(), point->z()) - origin).dot(direction);
  return out;
}

}  // namespace s2m
