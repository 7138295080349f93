// Advancing-front reconstruction through CGAL, then orientation of each piece by the input
// normals (see advancing_front.h).
#include "stages/surface/advancing_front.h"

#include <CGAL/Advancing_front_surface_reconstruction.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <Eigen/Geometry>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <queue>
#include <string>
#include <utility>

#include "pipeline/core/errors.h"
#include "pipeline/core/math.h"

namespace s2m::surface {

namespace {

constexpr const char* kStage = "surface";
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;

// Makes the faces of each edge-connected piece agree (breadth first across edges shared by
// exactly two faces), then turns each piece whole when most of it opposes the input normals.
// Returns the number of faces flipped.
size_t orient_by_normals(TriangleMesh& mesh, const std::vector<Eigen::Vector3f>& vertex_normals) {
  const size_t nf = mesh.faces.size();
  std::map<std::pair<int32_t, int32_t>, std::vector<size_t>> edge_faces;
  for (size_t f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) {
      int32_t a = mesh.faces[f][k], b = mesh.faces[f][(k + 1) % 3];
      if (a > b) std::swap(a, b);
      edge_faces[{a, b}].push_back(f);
    }
  }
  const auto has_directed = [&](size_t f, int32_t a, int32_t b) {
    for (int k = 0; k < 3; ++k) {
      if (mesh.faces[f][k] == a && mesh.faces[f][(k + 1) % 3] == b) return true;
    }
    return false;
  };
  std::vector<int> piece(nf, -1);
  std::vector<bool> flip(nf, false);
  size_t flipped = 0;
  int pieces = 0;
  for (size_t seed = 0; seed < nf; ++seed) {
    if (piece[seed] >= 0) continue;
    std::vector<size_t> members;
    std::queue<size_t> queue;
    piece[seed] = pieces;
    queue.push(seed);
    while (!queue.empty()) {
      const size_t f = queue.front();
      queue.pop();
      members.push_back(f);
      for (int k = 0; k < 3; ++k) {
        // Edge a -> b as face f is (or will be) oriented.
        int32_t a = mesh.faces[f][k], b = mesh.faces[f][(k + 1) % 3];
        if (flip[f]) std::swap(a, b);
        const auto& shared = edge_faces[{std::min(a, b), std::max(a, b)}];
        if (shared.size() != 2) continue;
        const size_t g = shared[0] == f ? shared[1] : shared[0];
        if (piece[g] >= 0) continue;
        piece[g] = pieces;
        flip[g] = has_directed(g, a, b);  // consistent neighbours run the shared edge b -> a
        queue.push(g);
      }
    }
    double agreement = 0;
    for (size_t f : members) {
      const auto& t = mesh.faces[f];
      Eigen::Vector3d n =
          (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
      if (flip[f]) n = -n;
      const Eigen::Vector3d reference =
          (vertex_normals[t[0]] + vertex_normals[t[1]] + vertex_normals[t[2]]).cast<double>();
      agreement += n.dot(reference) >= 0 ? 1.0 : -1.0;
    }
    if (agreement < 0) {
      for (size_t f : members) flip[f] = !flip[f];
    }
    ++pieces;
  }
  for (size_t f = 0; f < nf; ++f) {
    if (flip[f]) {
      std::swap(mesh.faces[f][1], mesh.faces[f][2]);
      ++flipped;
    }
  }
  return flipped;
}

}  // namespace

AdvancingFrontResult advancing_front_reconstruct(const std::vector<Eigen::Vector3f>& points,
                                                 const std::vector<Eigen::Vector3f>& normals,
                                                 const AdvancingFrontOptions& options) {
  if (points.size() != normals.size()) {
    throw StageError(kStage, "advancing front: " + std::to_string(points.size()) + " points but " +
                                 std::to_string(normals.size()) + " normals");
  }
  if (points.size() < 4) {
    throw StageError(kStage,
                     "advancing front: needs at least 4 points, got " + std::to_string(points.size()));
  }
  if (!(options.radius_ratio_bound > 0) || !std::isfinite(options.radius_ratio_bound)) {
    throw StageError(kStage, "radius_ratio_bound: must be > 0");
  }
  if (!(options.beta > 0 && options.beta < kPi / 2))
    throw StageError(kStage, "beta: must be in (0, pi/2) radians");
  const auto start = std::chrono::steady_clock::now();
  AdvancingFrontResult result;
  result.input_points = points.size();
  std::vector<Kernel::Point_3> input;
  input.reserve(points.size());
  for (const auto& p : points) input.emplace_back(p.x(), p.y(), p.z());
  std::vector<std::array<std::size_t, 3>> facets;
  CGAL::advancing_front_surface_reconstruction(input.begin(), input.end(), std::back_inserter(facets),
                                               options.radius_ratio_bound, options.beta);

  // Keep the points some face uses, in input order.
  std::vector<int32_t> index(points.size(), -1);
  for (const auto& f : facets) {
    for (std::size_t v : f) index[v] = 0;
  }
  std::vector<Eigen::Vector3f> used_normals;
  for (size_t i = 0; i < points.size(); ++i) {
    if (index[i] < 0) continue;
    index[i] = static_cast<int32_t>(result.mesh.vertices.size());
    result.mesh.vertices.push_back(points[i].cast<double>());
    used_normals.push_back(normals[i]);
  }
  result.mesh.faces.reserve(facets.size());
  for (const auto& f : facets) result.mesh.faces.push_back({index[f[0]], index[f[1]], index[f[2]]});
  result.faces_flipped = orient_by_normals(result.mesh, used_normals);
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace s2m::surface
