// Mesh files through OpenMesh's reader and writer modules. Our TriangleMesh is handed to them as a
// plain polygon soup (own exporter/importer), so a non-manifold mesh is written and read back
// exactly as it is: OpenMesh's halfedge mesh would split or drop faces it cannot connect.
#include "pipeline/core/mesh_io.h"

#include <Eigen/Geometry>
#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/exporter/BaseExporter.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/IO/reader/OBJReader.hh>
#include <OpenMesh/Core/IO/reader/OFFReader.hh>
#include <OpenMesh/Core/IO/reader/PLYReader.hh>
#include <OpenMesh/Core/IO/reader/STLReader.hh>
#include <OpenMesh/Core/IO/writer/OBJWriter.hh>
#include <OpenMesh/Core/IO/writer/OFFWriter.hh>
#include <OpenMesh/Core/IO/writer/PLYWriter.hh>
#include <OpenMesh/Core/IO/writer/STLWriter.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>
#include <mutex>
#include <sstream>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/openmesh_messages.h"
#include "pipeline/core/ply.h"

namespace s2m {

namespace {

namespace om = OpenMesh;
namespace omio = OpenMesh::IO;

// Nine significant digits print every float exactly, so text formats round-trip bit for bit.
constexpr std::streamsize kTextPrecision = 9;

om::Vec3f to_om(const Eigen::Vector3d& v) {
  return om::Vec3f(static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z()));
}

// Presents a TriangleMesh to OpenMesh's writers. Only geometry, vertex normals and faces exist;
// everything else answers "none".
class SoupExporter : public omio::BaseExporter {
 public:
  SoupExporter(const TriangleMesh& mesh, bool normals, bool colors)
      : mesh_(mesh), normals_(normals && mesh.has_normals()), colors_(colors && mesh.has_colors()) {}

  om::Vec3f point(om::VertexHandle vh) const override { return to_om(mesh_.vertices[vh.idx()]); }
  om::Vec3d pointd(om::VertexHandle vh) const override {
    const Eigen::Vector3d& p = mesh_.vertices[vh.idx()];
    return om::Vec3d(p.x(), p.y(), p.z());
  }
  bool is_point_double() const override { return false; }
  om::Vec3f normal(om::VertexHandle vh) const override {
    return normals_ ? to_om(mesh_.normals[vh.idx()]) : om::Vec3f(0, 0, 0);
  }
  om::Vec3d normald(om::VertexHandle vh) const override {
    if (!normals_) return om::Vec3d(0, 0, 0);
    const Eigen::Vector3d& n = mesh_.normals[vh.idx()];
    return om::Vec3d(n.x(), n.y(), n.z());
  }
  bool is_normal_double() const override { return false; }
  om::Vec3uc color(om::VertexHandle vh) const override {
    if (!colors_) return om::Vec3uc(0, 0, 0);
    const auto& c = mesh_.colors[vh.idx()];
    return om::Vec3uc(c[0], c[1], c[2]);
  }
  om::Vec4uc colorA(om::VertexHandle vh) const override {
    const om::Vec3uc c = color(vh);
    return om::Vec4uc(c[0], c[1], c[2], 255);
  }
  om::Vec3ui colori(om::VertexHandle vh) const override {
    const om::Vec3uc c = color(vh);
    return om::Vec3ui(c[0], c[1], c[2]);
  }
  om::Vec4ui colorAi(om::VertexHandle vh) const override {
    const om::Vec3uc c = color(vh);
    return om::Vec4ui(c[0], c[1], c[2], 255);
  }
  om::Vec3f colorf(om::VertexHandle vh) const override {
    const om::Vec3uc c = color(vh);
    return om::Vec3f(c[0] / 255.0f, c[1] / 255.0f, c[2] / 255.0f);
  }
  om::Vec4f colorAf(om::VertexHandle vh) const override {
    const om::Vec3f c = colorf(vh);
    return om::Vec4f(c[0], c[1], c[2], 1.0f);
  }
  om::Vec2f texcoord(om::VertexHandle) const override { return om::Vec2f(0, 0); }
  om::Vec2f texcoord(om::HalfedgeHandle) const override { return om::Vec2f(0, 0); }
  om::Attributes::StatusInfo status(om::VertexHandle) const override { return {}; }

  unsigned int get_vhandles(om::FaceHandle fh, std::vector<om::VertexHandle>& vhandles) const override {
    const auto& f = mesh_.faces[fh.idx()];
    vhandles.assign({om::VertexHandle(f[0]), om::VertexHandle(f[1]), om::VertexHandle(f[2])});
    return 3;
  }
  om::HalfedgeHandle getHeh(om::FaceHandle, om::VertexHandle) const override { return om::HalfedgeHandle(); }
  unsigned int get_face_texcoords(std::vector<om::Vec2f>& texcoords) const override {
    texcoords.clear();
    return 0;
  }
  // STL stores one normal per facet: the right-hand normal of the corner order.
  om::Vec3f normal(om::FaceHandle fh) const override {
    const om::Vec3d n = normald(fh);
    return om::Vec3f(static_cast<float>(n[0]), static_cast<float>(n[1]), static_cast<float>(n[2]));
  }
  om::Vec3d normald(om::FaceHandle fh) const override {
    const auto& f = mesh_.faces[fh.idx()];
    const Eigen::Vector3d& a = mesh_.vertices[f[0]];
    Eigen::Vector3d n = (mesh_.vertices[f[1]] - a).cross(mesh_.vertices[f[2]] - a);
    const double len = n.norm();
    if (len > 0) n /= len;
    return om::Vec3d(n.x(), n.y(), n.z());
  }
  om::Vec3uc color(om::FaceHandle) const override { return om::Vec3uc(0, 0, 0); }
  om::Vec4uc colorA(om::FaceHandle) const override { return om::Vec4uc(0, 0, 0, 0); }
  om::Vec3ui colori(om::FaceHandle) const override { return om::Vec3ui(0, 0, 0); }
  om::Vec4ui colorAi(om::FaceHandle) const override { return om::Vec4ui(0, 0, 0, 0); }
  om::Vec3f colorf(om::FaceHandle) const override { return om::Vec3f(0, 0, 0); }
  om::Vec4f colorAf(om::FaceHandle) const override { return om::Vec4f(0, 0, 0, 0); }
  om::Attributes::StatusInfo status(om::FaceHandle) const override { return {}; }

  om::Vec3uc color(om::EdgeHandle) const override { return om::Vec3uc(0, 0, 0); }
  om::Vec4uc colorA(om::EdgeHandle) const override { return om::Vec4uc(0, 0, 0, 0); }
  om::Vec3ui colori(om::EdgeHandle) const override { return om::Vec3ui(0, 0, 0); }
  om::Vec4ui colorAi(om::EdgeHandle) const override { return om::Vec4ui(0, 0, 0, 0); }
  om::Vec3f colorf(om::EdgeHandle) const override { return om::Vec3f(0, 0, 0); }
  om::Vec4f colorAf(om::EdgeHandle) const override { return om::Vec4f(0, 0, 0, 0); }
  om::Attributes::StatusInfo status(om::EdgeHandle) const override { return {}; }

  // Halfedge connectivity is only used by OpenMesh's own .om format, which we do not write.
  int get_halfedge_id(om::VertexHandle) override { return -1; }
  int get_halfedge_id(om::FaceHandle) override { return -1; }
  int get_next_halfedge_id(om::HalfedgeHandle) override { return -1; }
  int get_to_vertex_id(om::HalfedgeHandle) override { return -1; }
  int get_face_id(om::HalfedgeHandle) override { return -1; }
  om::Attributes::StatusInfo status(om::HalfedgeHandle) const override { return {}; }

  // The PLY writer looks for persistent custom properties in a kernel; an empty one has none.
  const om::BaseKernel* kernel() override { return &no_properties_; }

  size_t n_vertices() const override { return mesh_.vertices.size(); }
  size_t n_faces() const override { return mesh_.faces.size(); }
  size_t n_edges() const override { return 0; }

  bool is_triangle_mesh() const override { return true; }
  bool has_vertex_normals() const override { return normals_; }
  bool has_vertex_colors() const override { return colors_; }
  bool has_face_normals() const override { return true; }

 private:
  const TriangleMesh& mesh_;
  bool normals_;
  bool colors_;
  om::BaseKernel no_properties_;
};

// Collects what OpenMesh's readers find into a TriangleMesh, keeping every face as it is in the
// file (polygons fanned into triangles) without any halfedge connectivity checks.
class SoupImporter : public omio::BaseImporter {
 public:
  om::VertexHandle add_vertex(const om::Vec3f& p) override {
    vertices_.emplace_back(p[0], p[1], p[2]);
    return om::VertexHandle(static_cast<int>(vertices_.size() - 1));
  }
  om::VertexHandle add_vertex(const om::Vec3d& p) override {
    vertices_.emplace_back(p[0], p[1], p[2]);
    return om::VertexHandle(static_cast<int>(vertices_.size() - 1));
  }
  om::VertexHandle add_vertex() override { return add_vertex(om::Vec3f(0, 0, 0)); }
  om::HalfedgeHandle add_edge(om::VertexHandle, om::VertexHandle) override { return om::HalfedgeHandle(); }
  om::FaceHandle add_face(const VHandles& indices) override {
    for (const auto& vh : indices) {
      if (!vh.is_valid() || static_cast<size_t>(vh.idx()) >= vertices_.size()) {
        bad_index_ = true;
        return om::FaceHandle();
      }
    }
    if (indices.size() < 3) return om::FaceHandle();
    for (size_t k = 1; k + 1 < indices.size(); ++k) {
      faces_.push_back({indices[0].idx(), indices[k].idx(), indices[k + 1].idx()});
    }
    return om::FaceHandle(static_cast<int>(faces_.size() - 1));
  }
  om::FaceHandle add_face(om::HalfedgeHandle) override { return om::FaceHandle(); }
  void add_face_texcoords(om::FaceHandle, om::VertexHandle, const std::vector<om::Vec2f>&) override {}
  void add_face_texcoords(om::FaceHandle, om::VertexHandle, const std::vector<om::Vec3f>&) override {}
  void set_face_texindex(om::FaceHandle, int) override {}
  void set_point(om::VertexHandle vh, const om::Vec3f& p) override {
    if (valid(vh)) vertices_[vh.idx()] = Eigen::Vector3d(p[0], p[1], p[2]);
  }
  void set_halfedge(om::VertexHandle, om::HalfedgeHandle) override {}
  void set_normal(om::VertexHandle vh, const om::Vec3f& n) override {
    set_normal(vh, om::Vec3d(n[0], n[1], n[2]));
  }
  void set_normal(om::VertexHandle vh, const om::Vec3d& n) override {
    if (!valid(vh)) return;
    if (normals_.size() < vertices_.size()) {
      normals_.resize(vertices_.size(), Eigen::Vector3d::Zero());
      has_normal_.resize(vertices_.size(), false);
    }
    normals_[vh.idx()] = Eigen::Vector3d(n[0], n[1], n[2]);
    has_normal_[vh.idx()] = true;
  }
  void set_color(om::VertexHandle vh, const om::Vec3uc& c) override {
    if (!valid(vh)) return;
    if (colors_.size() < vertices_.size()) colors_.resize(vertices_.size(), Color(0, 0, 0));
    colors_[vh.idx()] = Color(c[0], c[1], c[2]);
  }
  void set_color(om::VertexHandle vh, const om::Vec4uc& c) override {
    set_color(vh, om::Vec3uc(c[0], c[1], c[2]));
  }
  void set_color(om::VertexHandle vh, const om::Vec3f& c) override {
    const auto byte = [](float v) {
      return static_cast<unsigned char>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255));
    };
    set_color(vh, om::Vec3uc(byte(c[0]), byte(c[1]), byte(c[2])));
  }
  void set_color(om::VertexHandle vh, const om::Vec4f& c) override {
    set_color(vh, om::Vec3f(c[0], c[1], c[2]));
  }
  void set_texcoord(om::VertexHandle, const om::Vec2f&) override {}
  void set_status(om::VertexHandle, const om::Attributes::StatusInfo&) override {}
  void set_next(om::HalfedgeHandle, om::HalfedgeHandle) override {}
  void set_face(om::HalfedgeHandle, om::FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(om::HalfedgeHandle, const om::Vec2f&) override {}
  void set_texcoord(om::VertexHandle, const om::Vec3f&) override {}
  void set_texcoord(om::HalfedgeHandle, const om::Vec3f&) override {}
  void set_status(om::HalfedgeHandle, const om::Attributes::StatusInfo&) override {}
  void set_color(om::EdgeHandle, const om::Vec3uc&) override {}
  void set_color(om::EdgeHandle, const om::Vec4uc&) override {}
  void set_color(om::EdgeHandle, const om::Vec3f&) override {}
  void set_color(om::EdgeHandle, const om::Vec4f&) override {}
  void set_status(om::EdgeHandle, const om::Attributes::StatusInfo&) override {}
  void set_normal(om::FaceHandle, const om::Vec3f&) override {}
  void set_normal(om::FaceHandle, const om::Vec3d&) override {}
  void set_color(om::FaceHandle, const om::Vec3uc&) override {}
  void set_color(om::FaceHandle, const om::Vec4uc&) override {}
  void set_color(om::FaceHandle, const om::Vec3f&) override {}
  void set_color(om::FaceHandle, const om::Vec4f&) override {}
  void set_status(om::FaceHandle, const om::Attributes::StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}

  void reserve(unsigned int nv, unsigned int, unsigned int nf) override {
    vertices_.reserve(nv);
    faces_.reserve(nf);
  }
  size_t n_vertices() const override { return vertices_.size(); }
  size_t n_faces() const override { return faces_.size(); }
  size_t n_edges() const override { return 0; }

  bool bad_index() const { return bad_index_; }

  // Normals are kept only when the file gave one for every vertex.
  TriangleMesh take() {
    TriangleMesh mesh;
    mesh.vertices = std::move(vertices_);
    mesh.faces = std::move(faces_);
    const bool all = has_normal_.size() == mesh.vertices.size() &&
                     std::all_of(has_normal_.begin(), has_normal_.end(), [](bool b) { return b; });
    if (all && !mesh.vertices.empty()) mesh.normals = std::move(normals_);
    if (!colors_.empty()) {
      colors_.resize(mesh.vertices.size(), Color(0, 0, 0));
      mesh.colors = std::move(colors_);
    }
    return mesh;
  }

 private:
  bool valid(om::VertexHandle vh) const {
    return vh.is_valid() && static_cast<size_t>(vh.idx()) < vertices_.size();
  }

  std::vector<Eigen::Vector3d> vertices_;
  std::vector<Eigen::Vector3d> normals_;
  std::vector<bool> has_normal_;
  std::vector<std::array<int32_t, 3>> faces_;
  bool bad_index_ = false;
  using Color = Eigen::Matrix<uint8_t, 3, 1>;
  std::vector<Color> colors_;
};

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

void check_mesh_indices(const std::string& path, const TriangleMesh& mesh) {
  if (!mesh.normals.empty() && mesh.normals.size() != mesh.vertices.size()) {
    throw IoError(path, "cannot write mesh: " + std::to_string(mesh.normals.size()) + " normals for " +
                            std::to_string(mesh.vertices.size()) + " vertices");
  }
  const auto n = static_cast<int64_t>(mesh.vertices.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    for (int32_t v : mesh.faces[f]) {
      if (v < 0 || v >= n) {
        throw IoError(path, "cannot write mesh: face " + std::to_string(f) + " refers to vertex " +
                                std::to_string(v) + " of " + std::to_string(n));
      }
    }
  }
}

}  // namespace

MeshFormat mesh_format_for(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".ply") return MeshFormat::kPly;
  if (ext == ".obj") return MeshFormat::kObj;
  if (ext == ".off") return MeshFormat::kOff;
  if (ext == ".stl") return MeshFormat::kStl;
  throw IoError(path, "unknown mesh format '" + ext + "' (use .ply, .obj, .off or .stl)");
}

const char* mesh_format_name(MeshFormat format) {
  switch (format) {
    case MeshFormat::kPly:
      return "ply";
    case MeshFormat::kObj:
      return "obj";
    case MeshFormat::kOff:
      return "off";
    case MeshFormat::kStl:
      return "stl";
  }
  return "ply";
}

namespace {

// The shortest text that reads back to the same double.
void append_double(std::string* out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out->append(buf, r.ptr);
}

void append_vector(std::string* out, const Eigen::Vector3d& v) {
  for (int k = 0; k < 3; ++k) {
    if (k > 0) out->push_back(' ');
    append_double(out, v[k]);
  }
}

// Vertices + offset in double, by our own writers: OpenMesh's exporter interface passes float
// points, which would round georeferenced coordinates to 0.25-1 m. Also OBJ with colours.
void write_shifted_mesh(const std::string& path, const TriangleMesh& mesh, MeshFormat format, bool binary,
                        bool normals, bool colors, const Eigen::Vector3d& offset) {
  if (format == MeshFormat::kPly) {
    PlyData ply;
    const bool shifted = offset != Eigen::Vector3d::Zero();
    if (shifted) ply.comments.push_back("scan2mesh mesh, coordinate_offset added back");
    PlyElement vertex{"vertex", mesh.vertex_count(), {}};
    const char* names[6] = {"x", "y", "z", "nx", "ny", "nz"};
    for (int k = 0; k < (normals ? 6 : 3); ++k) {
      PlyProperty p;
      p.name = names[k];
      p.type = k < 3 && shifted ? PlyType::kFloat64 : PlyType::kFloat32;
      p.values.resize(mesh.vertex_count());
      for (size_t i = 0; i < mesh.vertex_count(); ++i) {
        const double v = k < 3 ? mesh.vertices[i][k] + offset[k] : mesh.normals[i][k - 3];
        p.values[i] = p.type == PlyType::kFloat64 ? v : static_cast<double>(static_cast<float>(v));
      }
      vertex.properties.push_back(std::move(p));
    }
    for (int k = 0; colors && k < 3; ++k) {
      PlyProperty p;
      p.name = k == 0 ? "red" : (k == 1 ? "green" : "blue");
      p.type = PlyType::kUInt8;
      p.values.resize(mesh.vertex_count());
      for (size_t i = 0; i < mesh.vertex_count(); ++i) p.values[i] = mesh.colors[i][k];
      vertex.properties.push_back(std::move(p));
    }
    for (const TriangleMesh::Scalar& scalar : mesh.scalars) {
      if (scalar.values.size() != mesh.vertex_count()) continue;
      PlyProperty p;
      p.name = scalar.name;
      p.type = PlyType::kFloat32;
      p.values.assign(scalar.values.begin(), scalar.values.end());
      vertex.properties.push_back(std::move(p));
    }
    PlyProperty indices;
    indices.name = "vertex_indices";
    indices.type = PlyType::kInt32;
    indices.is_list = true;
    indices.count_type = PlyType::kUInt8;
    indices.list_offsets.push_back(0);
    for (const auto& f : mesh.faces) {
      for (int32_t v : f) indices.values.push_back(v);
      indices.list_offsets.push_back(static_cast<uint32_t>(indices.values.size()));
    }
    PlyElement face{"face", mesh.face_count(), {std::move(indices)}};
    ply.elements = {std::move(vertex), std::move(face)};
    write_ply(path, ply, binary ? PlyFormat::kBinaryLittleEndian : PlyFormat::kAscii);
    return;
  }
  if (format == MeshFormat::kStl) {
    throw IoError(path,
                  "STL stores float coordinates, which cannot keep the coordinate offset (at 10^6 a float "
                  "steps by 0.06-0.125): write PLY, OBJ or OFF, or the STL in local coordinates");
  }
  std::string text;
  if (format == MeshFormat::kObj) {
    for (size_t i = 0; i < mesh.vertex_count(); ++i) {
      text += "v ";
      append_vector(&text, mesh.vertices[i] + offset);
      if (colors) {  // the common "v x y z r g b" extension, channels in [0, 1]
        text += ' ';
        append_vector(&text, mesh.colors[i].cast<double>() / 255.0);
      }
      text += '\n';
    }
    if (normals) {
      for (const auto& n : mesh.normals) {
        text += "vn ";
        append_vector(&text, n);
        text += '\n';
      }
    }
    for (const auto& f : mesh.faces) {
      text += 'f';
      for (int32_t v : f) {
        const std::string one = std::to_string(v + 1);
        text += ' ' + one + (normals ? "//" + one : std::string());
      }
      text += '\n';
    }
  } else {  // OFF
    text += std::string(colors ? "C" : "") + (normals ? "N" : "") + "OFF\n";
    text += std::to_string(mesh.vertex_count()) + " " + std::to_string(mesh.face_count()) + " 0\n";
    for (size_t i = 0; i < mesh.vertex_count(); ++i) {
      append_vector(&text, mesh.vertices[i] + offset);
      if (normals) {
        text += ' ';
        append_vector(&text, mesh.normals[i]);
      }
      if (colors) {  // after the normal, as Geomview's OFF orders them
        for (int k = 0; k < 3; ++k) text += ' ' + std::to_string(mesh.colors[i][k]);
      }
      text += '\n';
    }
    for (const auto& f : mesh.faces)
      text += "3 " + std::to_string(f[0]) + " " + std::to_string(f[1]) + " " + std::to_string(f[2]) + "\n";
  }
  atomic_write(path, [&](std::ostream& out) { out << text; });
}

// The PLY's other float vertex properties (not position, normal or colour), when the file holds
// one value per vertex OpenMesh read: named per-vertex values such as the surface's quality.
void read_ply_scalars(const std::string& path, TriangleMesh* mesh) {
  static const char* const kKnown[] = {"x", "y", "z", "nx", "ny", "nz", "red", "green", "blue", "alpha"};
  const PlyData ply = read_ply(path);
  for (const PlyElement& e : ply.elements) {
    if (e.name != "vertex" || e.count != mesh->vertex_count()) continue;
    for (const PlyProperty& p : e.properties) {
      if (p.is_list || std::find(std::begin(kKnown), std::end(kKnown), p.name) != std::end(kKnown)) continue;
      TriangleMesh::Scalar s;
      s.name = p.name;
      s.values.assign(p.values.begin(), p.values.end());
      mesh->scalars.push_back(std::move(s));
    }
  }
}

}  // namespace

void write_mesh(const std::string& path, const TriangleMesh& mesh, const MeshWriteOptions& options) {
  const MeshFormat format = mesh_format_for(path);
  check_mesh_indices(path, mesh);
  if (options.scale != 1.0) {
    if (!(options.scale > 0) || !std::isfinite(options.scale))
      throw IoError(path,
                    "the export scale must be positive and finite, got " + std::to_string(options.scale));
    TriangleMesh scaled = mesh;
    for (Eigen::Vector3d& v : scaled.vertices) v *= options.scale;
    MeshWriteOptions unscaled = options;
    unscaled.scale = 1.0;
    unscaled.offset = options.offset * options.scale;
    write_mesh(path, scaled, unscaled);
    return;
  }
  const bool binary = options.binary && (format == MeshFormat::kPly || format == MeshFormat::kStl);
  const bool normals = options.normals && mesh.has_normals() && format != MeshFormat::kStl;
  const bool colors = options.colors && mesh.has_colors() && format != MeshFormat::kStl;

  omio::Options opt = omio::Options::Default;
  if (binary) opt += omio::Options::Binary;
  // Little-endian PLY whatever the host, so equal meshes give equal bytes everywhere.
  if (binary && format == MeshFormat::kPly) opt += omio::Options::LSB;
  if (normals) opt += omio::Options::VertexNormal;
  if (colors) opt += omio::Options::VertexColor;
  if (format == MeshFormat::kStl) opt += omio::Options::FaceNormal;
  // OpenMesh's OBJ writer refuses vertex colours (our text writer has the common extension), and
  // its PLY writer takes no named per-vertex values: those go through our own writers.
  const bool scalars = format == MeshFormat::kPly && !mesh.scalars.empty();
  if (options.offset != Eigen::Vector3d::Zero() || (colors && format == MeshFormat::kObj) || scalars) {
    write_shifted_mesh(path, mesh, format, binary, normals, colors, options.offset);
    return;
  }

  SoupExporter exporter(mesh, normals, colors);
  // Writing to a stream lets atomic_write own the temporary file and the rename; the format is
  // chosen from the extension name instead of the (temporary) file name.
  atomic_write(path, [&](std::ostream& out) {
    OpenMeshMessages messages;
    if (!omio::IOManager().write(out, mesh_format_name(format), exporter, opt, kTextPrecision)) {
      const std::string said = messages.text();
      throw IoError(path, std::string("OpenMesh could not write the ") + mesh_format_name(format) + " file" +
                              (said.empty() ? "" : ": " + said));
    }
  });
}

TriangleMesh read_mesh(const std::string& path) {
  mesh_format_for(path);
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw IoError(path, "no such file");
  if (std::filesystem::file_size(path, ec) == 0) throw IoError(path, "empty file");

  SoupImporter importer;
  omio::Options opt = omio::Options::VertexNormal;
  opt += omio::Options::VertexColor;
  {
    OpenMeshMessages messages;
    if (!omio::IOManager().read(path, importer, opt)) {
      const std::string said = messages.text();
      throw IoError(
          path, "not a readable mesh file" + (said.empty() ? std::string() : " (OpenMesh: " + said + ")"));
    }
  }
  if (importer.bad_index()) throw IoError(path, "a face refers to a vertex that does not exist");
  TriangleMesh mesh = importer.take();
  // The readers report through `opt` what the file held; normals they did not find are not kept.
  if (!opt.vertex_has_normal()) mesh.normals.clear();
  if (!opt.vertex_has_color()) mesh.colors.clear();
  if (mesh_format_for(path) == MeshFormat::kPly) read_ply_scalars(path, &mesh);
  return mesh;
}

}  // namespace s2m
