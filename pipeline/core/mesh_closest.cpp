// Closest points on a mesh through CGAL's AABB tree of its triangles; the border test from the
// closest point's barycentric coordinates and the edges only one face uses.
#include "pipeline/core/mesh_closest.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <stdexcept>
#include <utility>

#include "pipeline/core/parallel.h"

namespace s2m {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Triangle = Kernel::Triangle_3;
using TriangleIterator = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, TriangleIterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

// A closest point within this share of the face's size of an edge counts as on that edge.
constexpr double kEdgeShare = 1e-6;

}  // namespace

struct MeshClosestPoints::Impl {
  std::vector<Triangle> triangles;
  std::vector<Eigen::Vector3d> a, b, c;        // corners, per indexed face
  std::vector<Eigen::Vector3f> normals;        // unit, by the winding
  std::vector<std::array<uint8_t, 3>> border;  // edge k (opposite corner k) used by this face only
  Tree tree;
};

MeshClosestPoints::MeshClosestPoints(const TriangleMesh& mesh) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  std::map<std::pair<int32_t, int32_t>, int> uses;
  const auto edge = [](int32_t u, int32_t v) { return std::make_pair(std::min(u, v), std::max(u, v)); };
  for (const auto& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      if (f[k] < 0 || static_cast<size_t>(f[k]) >= mesh.vertices.size())
        throw std::invalid_argument("MeshClosestPoints: a face index is out of range");
      ++uses[edge(f[(k + 1) % 3], f[(k + 2) % 3])];
    }
  }
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3d& p = mesh.vertices[f[0]];
    const Eigen::Vector3d& q = mesh.vertices[f[1]];
    const Eigen::Vector3d& r = mesh.vertices[f[2]];
    const Eigen::Vector3d n = (q - p).cross(r - p);
    if (!(n.norm() > 0)) continue;
    m.a.push_back(p);
    m.b.push_back(q);
    m.c.push_back(r);
    m.normals.push_back(n.normalized().cast<float>());
    std::array<uint8_t, 3> border{};
    for (int k = 0; k < 3; ++k) border[k] = uses[edge(f[(k + 1) % 3], f[(k + 2) % 3])] == 1 ? 1 : 0;
    m.border.push_back(border);
    m.triangles.emplace_back(Kernel::Point_3(p.x(), p.y(), p.z()), Kernel::Point_3(q.x(), q.y(), q.z()),
                             Kernel::Point_3(r.x(), r.y(), r.z()));
  }
  if (m.triangles.empty())
    throw std::invalid_argument("MeshClosestPoints: the mesh has no face of positive area");
  m.tree.insert(m.triangles.begin(), m.triangles.end());
  m.tree.build();
  m.tree.accelerate_distance_queries();
  // The search structure is built lazily by the first query: build it here, on one thread, so the
  // parallel queries only read the tree.
  m.tree.closest_point(Kernel::Point_3(m.a[0].x(), m.a[0].y(), m.a[0].z()));
}

MeshClosestPoints::~MeshClosestPoints() = default;

size_t MeshClosestPoints::faces() const { return impl_->triangles.size(); }

void MeshClosestPoints::closest(const Eigen::Vector3f* queries, size_t count,
                                std::vector<Eigen::Vector3f>* points, std::vector<Eigen::Vector3f>* normals,
                                std::vector<float>* squared_distances, std::vector<uint8_t>* on_border,
                                int threads) const {
  const Impl& m = *impl_;
  points->resize(count);
  normals->resize(count);
  squared_distances->resize(count);
  if (on_border != nullptr) on_border->resize(count);
#pragma omp parallel for schedule(dynamic, 256) num_threads(omp_threads(threads))
  for (int64_t i = 0; i < static_cast<int64_t>(count); ++i) {
    const Eigen::Vector3f& q = queries[i];
    const Kernel::Point_3 query(q.x(), q.y(), q.z());
    const auto hit = m.tree.closest_point_and_primitive(query);
    const size_t f = static_cast<size_t>(hit.second - m.triangles.begin());
    const Eigen::Vector3d x(CGAL::to_double(hit.first.x()), CGAL::to_double(hit.first.y()),
                            CGAL::to_double(hit.first.z()));
    (*points)[i] = x.cast<float>();
    (*normals)[i] = m.normals[f];
    (*squared_distances)[i] = static_cast<float>((x - q.cast<double>()).squaredNorm());
    if (on_border == nullptr) continue;
    // Barycentric coordinates of x: coordinate k is ~0 on the edge opposite corner k.
    const Eigen::Vector3d e0 = m.b[f] - m.a[f], e1 = m.c[f] - m.a[f], d = x - m.a[f];
    const double d00 = e0.dot(e0), d01 = e0.dot(e1), d11 = e1.dot(e1), d20 = d.dot(e0), d21 = d.dot(e1);
    const double det = d00 * d11 - d01 * d01;
    const double v = (d11 * d20 - d01 * d21) / det, w = (d00 * d21 - d01 * d20) / det;
    const std::array<double, 3> bary{1 - v - w, v, w};
    uint8_t flag = 0;
    for (int k = 0; k < 3; ++k) flag |= (m.border[f][k] && bary[k] <= kEdgeShare) ? 1 : 0;
    (*on_border)[i] = flag;
  }
}

std::vector<double> MeshClosestPoints::distances(const std::vector<Eigen::Vector3f>& queries,
                                                 int threads) const {
  const Impl& m = *impl_;
  std::vector<double> out(queries.size());
#pragma omp parallel for schedule(dynamic, 512) num_threads(omp_threads(threads))
  for (int64_t i = 0; i < static_cast<int64_t>(queries.size()); ++i) {
    const Eigen::Vector3f& q = queries[i];
    out[i] = std::sqrt(CGAL::to_double(m.tree.squared_distance(Kernel::Point_3(q.x(), q.y(), q.z()))));
  }
  return out;
}

}  // namespace s2m
