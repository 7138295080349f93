// Mesh hygiene: removal of degenerate / duplicate faces and unused vertices, consistent and
// outward orientation by breadth-first search over manifold edges, and a topology report.
#include "pipeline/core/mesh_check.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/core/errors.h"

namespace s2m {

namespace {

using Face = std::array<int32_t, 3>;

// Twice the area at or below this share of the squared longest edge counts as zero: collinear
// corners give ~1e-16 from rounding alone, real slivers are many orders above.
constexpr double kDegenerateRatio = 1e-12;

uint64_t edge_key(int32_t a, int32_t b) {
  const auto [lo, hi] = std::minmax(a, b);
  return (static_cast<uint64_t>(static_cast<uint32_t>(lo)) << 32) | static_cast<uint32_t>(hi);
}

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int i) {
    while (parent[i] != i) {
      parent[i] = parent[parent[i]];
      i = parent[i];
    }
    return i;
  }
  // The smaller root wins, so labels do not depend on the order of the unions.
  void unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

void check_indices(const TriangleMesh& mesh) {
  const auto n = static_cast<int64_t>(mesh.vertices.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    for (const int32_t v : mesh.faces[f]) {
      if (v < 0 || v >= n) {
        throw Error("mesh face " + std::to_string(f) + " refers to vertex " + std::to_string(v) + " of " +
                    std::to_string(n));
      }
    }
  }
}

bool degenerate(const TriangleMesh& mesh, const Face& t) {
  if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) return true;
  const Eigen::Vector3d& a = mesh.vertices[t[0]];
  const Eigen::Vector3d& b = mesh.vertices[t[1]];
  const Eigen::Vector3d& c = mesh.vertices[t[2]];
  const double longest = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  return !((b - a).cross(c - a).norm() > kDegenerateRatio * longest);
}

void remove_bad_faces(TriangleMesh& mesh, MeshReport* report) {
  std::vector<Face> kept;
  kept.reserve(mesh.faces.size());
  for (const Face& t : mesh.faces) {
    if (degenerate(mesh, t)) {
      ++report->degenerate_faces_removed;
    } else {
      kept.push_back(t);
    }
  }
  // Duplicates: sort (vertex set, face index) so the first occurrence of each set stays.
  std::vector<std::pair<Face, size_t>> sets(kept.size());
  for (size_t f = 0; f < kept.size(); ++f) {
    Face s = kept[f];
    std::sort(s.begin(), s.end());
    sets[f] = {s, f};
  }
  std::sort(sets.begin(), sets.end());
  std::vector<bool> duplicate(kept.size(), false);
  for (size_t i = 1; i < sets.size(); ++i) {
    if (sets[i].first == sets[i - 1].first) duplicate[sets[i].second] = true;
  }
  std::vector<Face> unique;
  unique.reserve(kept.size());
  for (size_t f = 0; f < kept.size(); ++f) {
    if (duplicate[f]) {
      ++report->duplicate_faces_removed;
    } else {
      unique.push_back(kept[f]);
    }
  }
  mesh.faces = std::move(unique);
}

// One directed edge of a face: corner k to corner k + 1.
struct HalfEdge {
  uint64_t key;
  int32_t from;
  int32_t face;
  bool operator<(const HalfEdge& o) const { return key != o.key ? key < o.key : face < o.face; }
};

// Number of fans of faces around each vertex with more than one: faces are joined in v's fan
// when they share an edge (v, w).
size_t count_non_manifold_vertices(const TriangleMesh& mesh) {
  const size_t nv = mesh.vertices.size();
  std::vector<size_t> start(nv + 1, 0);
  for (const Face& t : mesh.faces) {
    for (const int32_t v : t) ++start[v + 1];
  }
  std::partial_sum(start.begin(), start.end(), start.begin());
  // Per vertex: (other corner, local face slot), two entries per incident face.
  std::vector<std::pair<int32_t, int32_t>> around(2 * start[nv]);
  std::vector<size_t> fill(start.begin(), start.end() - 1);
  for (const Face& t : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      const int32_t v = t[k];
      const auto slot = static_cast<int32_t>(fill[v]++ - start[v]);
      around[2 * (start[v] + slot)] = {t[(k + 1) % 3], slot};
      around[2 * (start[v] + slot) + 1] = {t[(k + 2) % 3], slot};
    }
  }
  size_t count = 0;
  for (size_t v = 0; v < nv; ++v) {
    const size_t degree = start[v + 1] - start[v];
    if (degree < 2) continue;
    auto first = around.begin() + 2 * start[v], last = around.begin() + 2 * start[v + 1];
    std::sort(first, last);
    UnionFind fans(degree);
    for (auto it = first + 1; it != last; ++it) {
      if (it->first == (it - 1)->first) fans.unite(it->second, (it - 1)->second);
    }
    size_t roots = 0;
    for (size_t s = 0; s < degree; ++s) roots += fans.find(static_cast<int>(s)) == static_cast<int>(s);
    if (roots > 1) ++count;
  }
  return count;
}

// Orients faces consistently, outward for closed components, and fills the topology fields.
void orient_and_report(TriangleMesh& mesh, MeshReport* report) {
  const size_t nf = mesh.faces.size();
  std::vector<HalfEdge> half(3 * nf);
  for (size_t f = 0; f < nf; ++f) {
    const Face& t = mesh.faces[f];
    for (int k = 0; k < 3; ++k) {
      half[3 * f + k] = {edge_key(t[k], t[(k + 1) % 3]), t[k], static_cast<int32_t>(f)};
    }
  }
  std::sort(half.begin(), half.end());

  // Neighbours across manifold edges: (face, whether the two faces run the edge the same way,
  // i.e. disagree in orientation). Face-connected components over every shared edge.
  std::vector<std::vector<std::pair<int32_t, bool>>> neighbours(nf);
  UnionFind pieces(nf);
  std::vector<bool> face_on_bad_edge(nf, false);
  for (size_t i = 0; i < half.size();) {
    size_t j = i;
    while (j < half.size() && half[j].key == half[i].key) ++j;
    const size_t n = j - i;
    if (n == 1) {
      ++report->boundary_edges;
      face_on_bad_edge[half[i].face] = true;
    } else if (n == 2) {
      const HalfEdge& a = half[i];
      const HalfEdge& b = half[i + 1];
      const bool same = a.from == b.from;
      neighbours[a.face].emplace_back(b.face, same);
      neighbours[b.face].emplace_back(a.face, same);
      pieces.unite(a.face, b.face);
    } else {
      ++report->non_manifold_edges;
      for (size_t k = i; k < j; ++k) {
        face_on_bad_edge[half[k].face] = true;
        pieces.unite(half[i].face, half[k].face);
      }
    }
    i = j;
  }

  // Component labels in order of first face; which components are closed.
  std::vector<int> component(nf, -1), root_label(nf, -1);
  int components = 0;
  for (size_t f = 0; f < nf; ++f) {
    const int r = pieces.find(static_cast<int>(f));
    if (root_label[r] < 0) root_label[r] = components++;
    component[f] = root_label[r];
  }
  std::vector<bool> closed(components, true);
  for (size_t f = 0; f < nf; ++f) {
    if (face_on_bad_edge[f]) closed[component[f]] = false;
  }
  report->components = static_cast<size_t>(components);

  // Breadth-first over manifold edges: flip[g] = flip[f] xor (f and g disagree).
  std::vector<int8_t> flip(nf, -1);
  std::vector<int> patch(nf, -1);
  std::vector<bool> patch_conflict;
  std::vector<int32_t> queue;
  queue.reserve(nf);
  int patches = 0;
  for (size_t seed = 0; seed < nf; ++seed) {
    if (flip[seed] >= 0) continue;
    const int p = patches++;
    patch_conflict.push_back(false);
    queue.clear();
    queue.push_back(static_cast<int32_t>(seed));
    flip[seed] = 0;
    patch[seed] = p;
    for (size_t head = 0; head < queue.size(); ++head) {
      const int32_t f = queue[head];
      for (const auto& [g, same] : neighbours[f]) {
        const int8_t want = static_cast<int8_t>(flip[f] ^ (same ? 1 : 0));
        if (flip[g] < 0) {
          flip[g] = want;
          patch[g] = p;
          queue.push_back(g);
        } else if (flip[g] != want) {
          patch_conflict[p] = true;
        }
      }
    }
  }

  // Per patch: faces that would flip, and the signed volume (closed components are one patch:
  // every edge of theirs is manifold). Volume relative to the patch's first vertex for precision.
  std::vector<size_t> patch_faces(patches, 0), patch_flips(patches, 0);
  std::vector<double> volume(patches, 0.0);
  std::vector<int32_t> anchor(patches, -1);
  std::vector<int> patch_component(patches, -1);
  for (size_t f = 0; f < nf; ++f) {
    const int p = patch[f];
    Face t = mesh.faces[f];
    if (flip[f]) std::swap(t[1], t[2]);
    if (anchor[p] < 0) anchor[p] = t[0];
    patch_component[p] = component[f];
    ++patch_faces[p];
    patch_flips[p] += flip[f] ? 1 : 0;
    const Eigen::Vector3d& o = mesh.vertices[anchor[p]];
    volume[p] += (mesh.vertices[t[0]] - o).dot((mesh.vertices[t[1]] - o).cross(mesh.vertices[t[2]] - o));
  }
  std::vector<bool> invert(patches, false);
  for (int p = 0; p < patches; ++p) {
    if (patch_conflict[p]) {
      ++report->non_orientable_components;
      continue;
    }
    if (closed[patch_component[p]]) {
      invert[p] = volume[p] < 0;
    } else {
      // Open patch: keep the orientation most of its faces had (ties keep the first face's).
      invert[p] = 2 * patch_flips[p] > patch_faces[p];
    }
  }
  for (size_t f = 0; f < nf; ++f) {
    const bool turn = (flip[f] != 0) != invert[patch[f]];
    if (turn) {
      std::swap(mesh.faces[f][1], mesh.faces[f][2]);
      ++report->faces_flipped;
    }
  }

  report->non_manifold_vertices = count_non_manifold_vertices(mesh);
  report->closed = nf > 0 && report->boundary_edges == 0 && report->non_manifold_edges == 0;
}

// Vertex normals that point against the area-weighted normal of their (now oriented) faces.
void align_vertex_normals(TriangleMesh& mesh) {
  if (!mesh.has_normals()) return;
  std::vector<Eigen::Vector3d> sum(mesh.vertices.size(), Eigen::Vector3d::Zero());
  for (const Face& t : mesh.faces) {
    const Eigen::Vector3d n =
        (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (const int32_t v : t) sum[v] += n;
  }
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (mesh.normals[v].dot(sum[v]) < 0) mesh.normals[v] = -mesh.normals[v];
  }
}

}  // namespace

MeshReport check_and_clean_mesh(TriangleMesh& mesh) {
  check_indices(mesh);
  MeshReport report;
  remove_bad_faces(mesh, &report);
  report.unreferenced_vertices_removed = remove_unreferenced_vertices(mesh);
  orient_and_report(mesh, &report);
  align_vertex_normals(mesh);
  report.vertices = mesh.vertices.size();
  report.faces = mesh.faces.size();
  return report;
}

MeshReport inspect_mesh(const TriangleMesh& mesh) {
  TriangleMesh copy = mesh;
  return check_and_clean_mesh(copy);
}

size_t remove_unreferenced_vertices(TriangleMesh& mesh) {
  std::vector<int32_t> remap(mesh.vertices.size(), -1);
  for (const auto& t : mesh.faces) {
    for (const int32_t v : t) remap[v] = 0;
  }
  const bool normals = mesh.has_normals(), colors = mesh.has_colors();
  int32_t next = 0;
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (remap[v] < 0) continue;
    remap[v] = next;
    mesh.vertices[next] = mesh.vertices[v];
    if (normals) mesh.normals[next] = mesh.normals[v];
    if (colors) mesh.colors[next] = mesh.colors[v];
    for (auto& s : mesh.scalars)
      if (s.values.size() == mesh.vertices.size()) s.values[next] = s.values[v];
    ++next;
  }
  const size_t removed = mesh.vertices.size() - static_cast<size_t>(next);
  for (auto& s : mesh.scalars)
    if (s.values.size() == mesh.vertices.size()) s.values.resize(next);
  mesh.vertices.resize(next);
  if (normals) mesh.normals.resize(next);
  if (colors) mesh.colors.resize(next);
  for (auto& t : mesh.faces) {
    for (int32_t& v : t) v = remap[v];
  }
  return removed;
}

}  // namespace s2m
