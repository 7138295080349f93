// OBJ and STL read as polygon soups (no OpenMesh: s2m_core stays free of it), and the vertex
// normals that make their winding usable as the reference orientation in preprocess.
#include "pipeline/core/mesh_scan.h"

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <string_view>
#include <unordered_map>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/text.h"

namespace s2m {

namespace {

// Exact vertex identity for welding: the float bits, with -0 folded onto +0.
struct BitsKey {
  std::array<uint32_t, 3> bits;
  bool operator==(const BitsKey& o) const { return bits == o.bits; }
};

struct BitsHash {
  size_t operator()(const BitsKey& k) const {
    uint64_t h = 1469598103934665603ull;
    for (const uint32_t b : k.bits) h = (h ^ b) * 1099511628211ull;
    return static_cast<size_t>(h);
  }
};

BitsKey key_of(const Eigen::Vector3f& v) {
  BitsKey k;
  for (int i = 0; i < 3; ++i) {
    const float f = v[i] + 0.0f;
    std::memcpy(&k.bits[i], &f, 4);
  }
  return k;
}

// Welds STL corners: one vertex per distinct position, numbered in order of first appearance.
class Welder {
 public:
  explicit Welder(PolygonSoup* mesh) : mesh_(mesh) {}
  void add_triangle(const Eigen::Vector3f* corners) {
    for (int c = 0; c < 3; ++c) {
      const auto [it, fresh] = ids_.emplace(key_of(corners[c]), static_cast<int32_t>(mesh_->vertices.size()));
      if (fresh) mesh_->vertices.push_back(corners[c]);
      mesh_->indices.push_back(it->second);
    }
    mesh_->offsets.push_back(static_cast<uint32_t>(mesh_->indices.size()));
  }

 private:
  PolygonSoup* mesh_;
  std::unordered_map<BitsKey, int32_t, BitsHash> ids_;
};

float le_float(const unsigned char* p) {
  unsigned char b[4];
  std::memcpy(b, p, 4);
  if constexpr (__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__) {
    std::swap(b[0], b[3]);
    std::swap(b[1], b[2]);
  }
  float f;
  std::memcpy(&f, b, 4);
  return f;
}

PolygonSoup read_binary_stl(const std::string& buf, size_t triangles) {
  PolygonSoup mesh;
  mesh.indices.reserve(3 * triangles);
  mesh.offsets.reserve(triangles + 1);
  Welder welder(&mesh);
  const auto* p = reinterpret_cast<const unsigned char*>(buf.data()) + 84;
  for (size_t t = 0; t < triangles; ++t, p += 50) {
    Eigen::Vector3f corners[3];
    // 12 bytes of facet normal, then three corners, then a 2-byte attribute count.
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k < 3; ++k) corners[c][k] = le_float(p + 12 + 12 * c + 4 * k);
    }
    welder.add_triangle(corners);
  }
  return mesh;
}

PolygonSoup read_ascii_stl(const std::string& path, const std::string& buf) {
  PolygonSoup mesh;
  Welder welder(&mesh);
  LineReader lines(buf);
  std::string_view line;
  bool in_facet = false;
  int corners_seen = 0;
  long facet_line = 0;
  Eigen::Vector3f corners[3];
  while (lines.next(&line)) {
    const std::vector<std::string_view> w = split_words(line);
    if (w.empty()) continue;
    const long ln = lines.line_no();
    if (w[0] == "facet") {
      if (in_facet) throw IoError(path, "facet inside a facet (expected endfacet)", ln);
      in_facet = true;
      corners_seen = 0;
      facet_line = ln;
    } else if (w[0] == "vertex") {
      if (!in_facet) throw IoError(path, "vertex outside a facet", ln);
      if (corners_seen == 3)
        throw IoError(path, "facet with more than 3 vertices (STL facets are triangles)", ln);
      if (w.size() != 4) throw IoError(path, "expected \"vertex x y z\"", ln);
      for (int k = 0; k < 3; ++k) {
        if (!parse_number(w[k + 1], &corners[corners_seen][k]))
          throw IoError(path, "bad number '" + std::string(w[k + 1]) + "'", ln);
      }
      ++corners_seen;
    } else if (w[0] == "endfacet") {
      if (!in_facet) throw IoError(path, "endfacet without facet", ln);
      if (corners_seen != 3) {
        throw IoError(path,
                      "facet starting on line " + std::to_string(facet_line) + " has " +
                          std::to_string(corners_seen) + " vertices (expected 3)",
                      ln);
      }
      welder.add_triangle(corners);
      in_facet = false;
    } else if (w[0] != "solid" && w[0] != "endsolid" && w[0] != "outer" && w[0] != "endloop") {
      throw IoError(path, "unexpected '" + std::string(w[0]) + "' in ASCII STL", ln);
    }
  }
  if (in_facet)
    throw IoError(path, "truncated ASCII STL: facet starting on line " + std::to_string(facet_line) +
                            " has no endfacet");
  return mesh;
}

}  // namespace

std::vector<Eigen::Vector3f> area_weighted_vertex_normals(const PolygonSoup& mesh) {
  std::vector<Eigen::Vector3d> sum(mesh.vertices.size(), Eigen::Vector3d::Zero());
  for (size_t f = 0; f < mesh.polygon_count(); ++f) {
    const uint32_t b = mesh.offsets[f], e = mesh.offsets[f + 1];
    if (e - b < 3) continue;
    // Fan from the first corner: the sum of the fan's cross products is twice the vector area,
    // for non-planar polygons too.
    const Eigen::Vector3d o = mesh.vertices[mesh.indices[b]].cast<double>();
    Eigen::Vector3d area = Eigen::Vector3d::Zero();
    for (uint32_t k = b + 1; k + 1 < e; ++k) {
      area += (mesh.vertices[mesh.indices[k]].cast<double>() - o)
                  .cross(mesh.vertices[mesh.indices[k + 1]].cast<double>() - o);
    }
    for (uint32_t k = b; k < e; ++k) sum[mesh.indices[k]] += area;
  }
  std::vector<Eigen::Vector3f> normals(sum.size(), Eigen::Vector3f::Zero());
  for (size_t i = 0; i < sum.size(); ++i) {
    const double len = sum[i].norm();
    if (len > 0 && std::isfinite(len)) normals[i] = (sum[i] / len).cast<float>();
  }
  return normals;
}

PolygonSoup read_obj_polygons(const std::string& path, const Eigen::Vector3d& offset) {
  const bool shift = offset != Eigen::Vector3d::Zero();
  const std::string buf = read_text_file(path);
  PolygonSoup mesh;
  LineReader lines(buf);
  std::string_view line;
  // Positive references may point past the vertices read so far; they are checked at the end.
  long max_ref_line = 0;
  int64_t max_ref = 0;
  while (lines.next(&line)) {
    const size_t hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    const std::vector<std::string_view> w = split_words(line);
    if (w.empty()) continue;
    const long ln = lines.line_no();
    if (w[0] == "v") {
      if (w.size() < 4 || w.size() > 8) {
        throw IoError(
            path,
            "expected \"v x y z [w]\" (or with r g b), found " + std::to_string(w.size() - 1) + " numbers",
            ln);
      }
      // Parsed as float unless shifted (text -> double -> float can round differently).
      Eigen::Vector3f v;
      Eigen::Vector3d d;
      for (int k = 0; k < 3; ++k) {
        if (!(shift ? parse_number(w[k + 1], &d[k]) : parse_number(w[k + 1], &v[k])))
          throw IoError(path, "bad number '" + std::string(w[k + 1]) + "'", ln);
      }
      if (shift) v = local_point(d.x(), d.y(), d.z(), offset);
      if (mesh.vertices.size() >= static_cast<size_t>(std::numeric_limits<int32_t>::max()))
        throw IoError(path, "too many vertices", ln);
      mesh.vertices.push_back(v);
    } else if (w[0] == "f") {
      if (w.size() < 4)
        throw IoError(path, "face with " + std::to_string(w.size() - 1) + " vertices (expected 3 or more)",
                      ln);
      for (size_t i = 1; i < w.size(); ++i) {
        const std::string_view ref = w[i].substr(0, w[i].find('/'));
        long long r = 0;
        if (!parse_number(ref, &r) || r == 0)
          throw IoError(path, "bad face vertex '" + std::string(w[i]) + "' (expected a non-zero index)", ln);
        const long long count = static_cast<long long>(mesh.vertices.size());
        if (r < 0) {
          if (r < -count) {  // not -r > count: -r overflows for the most negative index
            throw IoError(path,
                          "face vertex " + std::to_string(r) + " reaches before the first vertex (" +
                              std::to_string(count) + " so far)",
                          ln);
          }
          r = count + r + 1;
        } else if (r > std::numeric_limits<int32_t>::max()) {
          throw IoError(path, "face vertex " + std::to_string(r) + " out of range", ln);
        }
        if (r > max_ref) {
          max_ref = r;
          max_ref_line = ln;
        }
        mesh.indices.push_back(static_cast<int32_t>(r - 1));
      }
      if (mesh.indices.size() > std::numeric_limits<uint32_t>::max())
        throw IoError(path, "too many face vertices", ln);
      mesh.offsets.push_back(static_cast<uint32_t>(mesh.indices.size()));
    }
    // vn, vt, vp, g, o, s, l, p, usemtl, mtllib, ...: nothing a scan's points need.
  }
  if (max_ref > static_cast<int64_t>(mesh.vertices.size())) {
    throw IoError(path,
                  "face vertex " + std::to_string(max_ref) + " out of range (the file has " +
                      std::to_string(mesh.vertices.size()) + " vertices)",
                  max_ref_line);
  }
  return mesh;
}

namespace {

// STL stores float coordinates: the offset comes off the welded float vertices.
PolygonSoup shifted(PolygonSoup mesh, const Eigen::Vector3d& offset) {
  if (offset == Eigen::Vector3d::Zero()) return mesh;
  for (auto& v : mesh.vertices) v = local_point(v.x(), v.y(), v.z(), offset);
  return mesh;
}

}  // namespace

PolygonSoup read_stl_polygons(const std::string& path, const Eigen::Vector3d& offset) {
  const std::string buf = read_text_file(path);
  if (buf.size() >= 84) {
    uint32_t n = 0;
    std::memcpy(&n, buf.data() + 80, 4);
    if constexpr (__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__) n = __builtin_bswap32(n);
    if (buf.size() == 84 + 50ull * n) return shifted(read_binary_stl(buf, n), offset);
  }
  size_t start = 0;
  while (start < buf.size() && (is_space(buf[start]) || buf[start] == '\n')) ++start;
  if (buf.compare(start, 5, "solid") == 0) return shifted(read_ascii_stl(path, buf), offset);
  if (buf.size() < 84) {
    throw IoError(path, "not an STL file: " + std::to_string(buf.size()) +
                            " bytes, too short for binary STL and no \"solid\" line");
  }
  uint32_t n = 0;
  std::memcpy(&n, buf.data() + 80, 4);
  throw IoError(path, "binary STL header declares " + std::to_string(n) + " triangles (" +
                          std::to_string(84 + 50ull * n) + " bytes), the file has " +
                          std::to_string(buf.size()) + " bytes");
}

PointCloud cloud_from_polygons(const PolygonSoup& mesh) {
  PointCloud cloud;
  cloud.points = mesh.vertices;
  // Without a face (an OBJ of bare vertices) there is no orientation to pass on.
  if (mesh.polygon_count() > 0) {
    cloud.normals = area_weighted_vertex_normals(mesh);
    cloud.mesh_normals = true;
  }
  return cloud;
}

}  // namespace s2m
