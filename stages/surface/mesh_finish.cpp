// Bow-tie vertex splitting and angle-weighted vertex normals (see mesh_finish.h).
#include "stages/surface/mesh_finish.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <utility>
#include <vector>

namespace s2m::surface {

size_t split_nonmanifold_vertices(TriangleMesh& mesh) {
  const size_t nv = mesh.vertices.size();
  const size_t nf = mesh.faces.size();
  // Faces around each vertex, in face order (compressed rows).
  std::vector<size_t> start(nv + 1, 0);
  for (const auto& f : mesh.faces) {
    for (int32_t v : f) ++start[v + 1];
  }
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<size_t> incident(start.back());
  std::vector<size_t> fill(start.begin(), start.end() - 1);
  for (size_t f = 0; f < nf; ++f) {
    for (int32_t v : mesh.faces[f]) incident[fill[v]++] = f;
  }
  const bool with_normals = mesh.has_normals();
  size_t added = 0;
  std::vector<size_t> parent;
  std::vector<int32_t> copy_of;
  std::vector<std::pair<int32_t, size_t>> neighbours;  // (other vertex, local face index)
  for (size_t v = 0; v < nv; ++v) {
    const size_t count = start[v + 1] - start[v];
    if (count < 2) continue;
    parent.resize(count);
    std::iota(parent.begin(), parent.end(), size_t{0});
    const auto find = [&](size_t x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    neighbours.clear();
    for (size_t k = 0; k < count; ++k) {
      for (int32_t w : mesh.faces[incident[start[v] + k]]) {
        if (w != static_cast<int32_t>(v)) neighbours.emplace_back(w, k);
      }
    }
    // Faces that share an edge (v, w) are in one fan.
    std::sort(neighbours.begin(), neighbours.end());
    for (size_t i = 1; i < neighbours.size(); ++i) {
      if (neighbours[i].first != neighbours[i - 1].first) continue;
      const size_t a = find(neighbours[i].second), b = find(neighbours[i - 1].second);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
    // Roots are the lowest local index of their fan (local order is face order); the fan of
    // local face 0 keeps the vertex, every other fan gets a copy.
    const size_t keeper = find(0);
    copy_of.assign(count, -1);
    for (size_t k = 0; k < count; ++k) {
      const size_t root = find(k);
      if (root == keeper) continue;
      if (copy_of[root] < 0) {
        copy_of[root] = static_cast<int32_t>(mesh.vertices.size());
        mesh.vertices.push_back(mesh.vertices[v]);
        if (with_normals) mesh.normals.push_back(mesh.normals[v]);
        ++added;
      }
      for (int32_t& w : mesh.faces[incident[start[v] + k]]) {
        if (w == static_cast<int32_t>(v)) w = copy_of[root];
      }
    }
  }
  return added;
}

void compute_vertex_normals(TriangleMesh& mesh) {
  std::vector<Eigen::Vector3d> sum(mesh.vertices.size(), Eigen::Vector3d::Zero());
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3d& a = mesh.vertices[f[0]];
    const Eigen::Vector3d& b = mesh.vertices[f[1]];
    const Eigen::Vector3d& c = mesh.vertices[f[2]];
    const Eigen::Vector3d n = (b - a).cross(c - a);
    const double length = n.norm();
    if (!(length > 0)) continue;
    const Eigen::Vector3d unit = n / length;
    const Eigen::Vector3d* p[3] = {&a, &b, &c};
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d u = *p[(k + 1) % 3] - *p[k];
      const Eigen::Vector3d w = *p[(k + 2) % 3] - *p[k];
      sum[f[k]] += std::atan2(u.cross(w).norm(), u.dot(w)) * unit;
    }
  }
  mesh.normals.resize(mesh.vertices.size());
  for (size_t i = 0; i < sum.size(); ++i) {
    const double length = sum[i].norm();
    mesh.normals[i] = length > 0 ? Eigen::Vector3d(sum[i] / length) : Eigen::Vector3d::Zero();
  }
}

}  // namespace s2m::surface
