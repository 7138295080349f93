// PointCloud <-> files: PLY through the generic PLY table, ASCII XYZ, PCD (v0.7) and KITTI .bin
// parsed here; LAS, PTX/PTS and OBJ/STL meshes through their own units.
#include "pipeline/core/scan_io.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <optional>
#include <ostream>
#include <string_view>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/las.h"
#include "pipeline/core/mesh_scan.h"
#include "pipeline/core/ptx.h"
#include "pipeline/core/text.h"

namespace s2m {

namespace {

std::string vec_text(const Eigen::Vector3d& v) {
  std::string s;
  char buf[32];
  for (int i = 0; i < 3; ++i) {
    if (i) s.push_back(' ');
    s.append(buf, std::to_chars(buf, buf + sizeof(buf), v[i]).ptr);
  }
  return s;
}

void append_float(std::string* out, float v) {
  char buf[32];
  out->append(buf, std::to_chars(buf, buf + sizeof(buf), v).ptr);
}

// Why a cloud cannot be written as it is, or "" when it can.
std::string cloud_problem(const PointCloud& c) {
  const size_t n = c.points.size();
  auto count = [&](const char* what, size_t m) {
    return std::string(what) + " has " + std::to_string(m) + " entries for " + std::to_string(n) + " points";
  };
  if (!c.normals.empty() && c.normals.size() != n) return count("normals", c.normals.size());
  if (!c.colors.empty() && c.colors.size() != n) return count("colors", c.colors.size());
  if (!c.intensity.empty() && c.intensity.size() != n) return count("intensity", c.intensity.size());
  if (c.grid && !c.grid->empty()) {
    const RangeGrid& g = *c.grid;
    if (g.rows < 0 || g.cols < 0 ||
        g.index.size() != static_cast<size_t>(g.rows) * static_cast<size_t>(g.cols)) {
      return "range grid has " + std::to_string(g.index.size()) + " cells for " + std::to_string(g.rows) +
             " x " + std::to_string(g.cols);
    }
    for (const int32_t i : g.index) {
      if (i < -1 || (i >= 0 && static_cast<size_t>(i) >= n)) {
        return "range grid cell refers to point " + std::to_string(i) + " of " + std::to_string(n);
      }
    }
  }
  return "";
}

// ---------------------------------------------------------------------------------------------
// PLY mapping

const PlyProperty* scalar(const PlyElement& e, const char* name, const std::string& path) {
  const PlyProperty* p = e.find(name);
  if (p && p->is_list)
    throw IoError(path, std::string("vertex property '") + name + "' is a list, expected a scalar");
  return p;
}

// "KEY v1 v2 v3" from obj_info, when present.
bool obj_info_values(const PlyData& ply, std::string_view key, size_t n, std::vector<double>* out,
                     const std::string& path) {
  for (const std::string& info : ply.obj_info) {
    const std::vector<std::string_view> w = split_words(info);
    if (w.empty() || w[0] != key) continue;
    if (w.size() != n + 1) {
      throw IoError(
          path, "obj_info " + std::string(key) + " needs " + std::to_string(n) + " value(s): '" + info + "'");
    }
    out->resize(n);
    for (size_t i = 0; i < n; ++i) {
      if (!parse_number(w[i + 1], &(*out)[i]))
        throw IoError(path, "obj_info " + std::string(key) + ": bad number '" + std::string(w[i + 1]) + "'");
    }
    return true;
  }
  return false;
}

// The grid's size from obj_info num_cols / num_rows, checked against the range_grid element's
// cell count; every cell empty (-1).
RangeGrid grid_shape(const PlyData& ply, const PlyElement& cells, const std::string& path) {
  std::vector<double> cols, rows;
  if (!obj_info_values(ply, "num_cols", 1, &cols, path) ||
      !obj_info_values(ply, "num_rows", 1, &rows, path)) {
    throw IoError(path, "element range_grid without obj_info num_cols and num_rows");
  }
  // Each side must fit the grid's int (a 0 x 3e9 grid has no cells but still a row count).
  constexpr double kMaxSide = std::numeric_limits<int32_t>::max();
  if (!(cols[0] >= 0 && cols[0] <= kMaxSide) || !(rows[0] >= 0 && rows[0] <= kMaxSide) ||
      std::floor(cols[0]) != cols[0] || std::floor(rows[0]) != rows[0] || cols[0] * rows[0] > 4e9) {
    throw IoError(path, "bad range grid size " + std::to_string(rows[0]) + " x " + std::to_string(cols[0]));
  }
  RangeGrid g;
  g.rows = static_cast<int>(rows[0]);
  g.cols = static_cast<int>(cols[0]);
  const size_t n_cells = static_cast<size_t>(g.rows) * static_cast<size_t>(g.cols);
  if (cells.count != n_cells) {
    throw IoError(path, "range_grid has " + std::to_string(cells.count) +
                            " cells, but num_rows x num_cols = " + std::to_string(g.rows) + " x " +
                            std::to_string(g.cols) + " = " + std::to_string(n_cells));
  }
  bool has_list = false;
  for (const PlyProperty& p : cells.properties) has_list = has_list || p.is_list;
  if (!has_list) throw IoError(path, "element range_grid has no list property of vertex indices");
  g.index.assign(n_cells, -1);
  return g;
}

// Cells first_cell.. of the grid from `rows` (the range_grid element or a chunk of it): each lists
// 0 or 1 vertex index below vertex_count.
void fill_grid_cells(const PlyElement& rows, size_t first_cell, size_t vertex_count, const std::string& path,
                     RangeGrid* g) {
  const PlyProperty* list = nullptr;
  for (const PlyProperty& p : rows.properties) {
    if (p.is_list) {
      list = &p;
      break;
    }
  }
  const size_t n = list->list_offsets.size() - 1;
  for (size_t k = 0; k < n; ++k) {
    const size_t c = first_cell + k;
    const uint32_t b = list->list_offsets[k], f = list->list_offsets[k + 1];
    if (f - b > 1) {
      throw IoError(path, "range_grid cell " + std::to_string(c) + " lists " + std::to_string(f - b) +
                              " vertices (expected 0 or 1)");
    }
    if (f == b) continue;
    const double v = list->values[b];
    if (v < 0 || v >= static_cast<double>(vertex_count)) {
      throw IoError(path, "range_grid cell " + std::to_string(c) + " refers to vertex " +
                              std::to_string(static_cast<long long>(v)) + ", but there are " +
                              std::to_string(vertex_count) + " vertices");
    }
    g->index[c] = static_cast<int32_t>(v);
  }
}

RangeGrid grid_from_ply(const PlyData& ply, const PlyElement& cells, size_t vertex_count,
                        const std::string& path) {
  RangeGrid g = grid_shape(ply, cells, path);
  fill_grid_cells(cells, 0, vertex_count, path, &g);
  return g;
}

uint8_t color_channel(double v, PlyType t) {
  // Float colour channels are the 0..1 convention; integer ones are 0..255.
  if (t == PlyType::kFloat32 || t == PlyType::kFloat64) v *= 255.0;
  if (!(v > 0)) return 0;
  if (v >= 255) return 255;
  return static_cast<uint8_t>(std::lround(v));
}

PlyProperty scalar_property(const std::string& name, PlyType type, size_t n) {
  PlyProperty p;
  p.name = name;
  p.type = type;
  p.values.reserve(n);
  return p;
}

// ---------------------------------------------------------------------------------------------
// XYZ

PointCloud read_xyz(const std::string& path, const Eigen::Vector3d& offset) {
  const bool shifted = offset != Eigen::Vector3d::Zero();
  const std::string buf = read_text_file(path);
  PointCloud cloud;
  LineReader lines(buf);
  std::string_view line;
  size_t columns = 0;
  long first_line = 0;
  while (lines.next(&line)) {
    const size_t hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    const std::vector<std::string_view> w = split_words(line);
    if (w.empty()) continue;
    if (w.size() != 3 && w.size() != 6) {
      throw IoError(path,
                    "expected 3 (x y z) or 6 (x y z nx ny nz) numbers, found " + std::to_string(w.size()),
                    lines.line_no());
    }
    if (columns == 0) {
      columns = w.size();
      first_line = lines.line_no();
    } else if (w.size() != columns) {
      throw IoError(path,
                    "found " + std::to_string(w.size()) + " numbers, but line " + std::to_string(first_line) +
                        " has " + std::to_string(columns),
                    lines.line_no());
    }
    // Parsed as float unless shifted (text -> double -> float can round differently), as double
    // when the offset must come off first.
    float v[6];
    double d[3];
    for (size_t i = 0; i < w.size(); ++i) {
      const bool ok = shifted && i < 3 ? parse_number(w[i], &d[i]) : parse_number(w[i], &v[i]);
      if (!ok) throw IoError(path, "bad number '" + std::string(w[i]) + "'", lines.line_no());
    }
    cloud.points.push_back(shifted ? local_point(d[0], d[1], d[2], offset)
                                   : Eigen::Vector3f(v[0], v[1], v[2]));
    if (columns == 6) cloud.normals.emplace_back(v[3], v[4], v[5]);
  }
  return cloud;
}

std::string encode_xyz(const PointCloud& cloud) {
  std::string out;
  out.reserve(cloud.size() * (cloud.has_normals() ? 60 : 30));
  for (size_t i = 0; i < cloud.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (k) out.push_back(' ');
      append_float(&out, cloud.points[i][k]);
    }
    if (cloud.has_normals()) {
      for (int k = 0; k < 3; ++k) {
        out.push_back(' ');
        append_float(&out, cloud.normals[i][k]);
      }
    }
    out.push_back('\n');
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// KITTI Velodyne .bin: bare little-endian float32 records x y z reflectance, sensor at the origin.

PointCloud read_kitti_bin(const std::string& path, const Eigen::Vector3d& offset) {
  constexpr size_t kRecord = 16;
  const std::string buf = read_text_file(path);
  if (buf.size() % kRecord != 0) {
    throw IoError(path,
                  "size " + std::to_string(buf.size()) +
                      " bytes is not a multiple of 16 (KITTI .bin records are float32 x y z intensity)");
  }
  const size_t n = buf.size() / kRecord;
  PointCloud cloud;
  cloud.points.resize(n);
  cloud.intensity.resize(n);
  auto load = [&](size_t at) {
    unsigned char b[4];
    std::memcpy(b, buf.data() + at, 4);
    if constexpr (__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__) {
      std::swap(b[0], b[3]);
      std::swap(b[1], b[2]);
    }
    float f;
    std::memcpy(&f, b, 4);
    return f;
  };
  for (size_t i = 0; i < n; ++i) {
    const size_t at = i * kRecord;
    cloud.points[i] = local_point(load(at), load(at + 4), load(at + 8), offset);
    cloud.intensity[i] = load(i * kRecord + 12);
  }
  cloud.sensor.origin = Eigen::Vector3d::Zero() - offset;  // the sensor, in the local frame (0 - 0 = +0)
  return cloud;
}

// Area-weighted vertex normals from a PLY face element, for scans delivered as meshes.
std::vector<Eigen::Vector3f> ply_face_normals(const PlyElement& faces,
                                              const std::vector<Eigen::Vector3f>& points,
                                              const std::string& path) {
  const PlyProperty* list = faces.find("vertex_indices");
  if (!list) list = faces.find("vertex_index");
  if (!list || !list->is_list)
    throw IoError(path, "face element has no list property vertex_indices (or vertex_index)");
  PolygonSoup mesh;
  mesh.vertices = points;
  mesh.offsets = list->list_offsets;
  mesh.indices.resize(list->values.size());
  for (size_t k = 0; k < list->values.size(); ++k) {
    const double v = list->values[k];
    if (!(v >= 0 && v < static_cast<double>(points.size()))) {
      throw IoError(path, "face refers to vertex " + std::to_string(static_cast<long long>(v)) +
                              ", but there are " + std::to_string(points.size()) + " vertices");
    }
    mesh.indices[k] = static_cast<int32_t>(v);
  }
  return area_weighted_vertex_normals(mesh);
}

// ---------------------------------------------------------------------------------------------
// PCD

struct PcdField {
  std::string name;
  char type = 'F';  // F, I or U
  int size = 4;
  int count = 1;
  size_t offset = 0;  // byte offset within a binary point; token index within an ascii line
};

struct PcdHeader {
  std::vector<PcdField> fields;
  size_t width = 0, height = 0, points = 0;
  bool have_viewpoint = false;
  double viewpoint[7] = {0, 0, 0, 1, 0, 0, 0};
  std::string data;
  size_t data_offset = 0;
  long lines = 0;
  size_t point_bytes = 0;
  size_t point_tokens = 0;
};

PcdHeader parse_pcd_header(const std::string& path, std::string_view buf) {
  if (buf.empty()) throw IoError(path, "empty file");
  PcdHeader h;
  LineReader lines(buf);
  std::string_view line;
  bool have_size = false, have_type = false, have_count = false, have_width = false, have_height = false,
       have_points = false, have_fields = false;
  std::vector<std::string_view> sizes, types, counts;
  while (h.data.empty()) {
    if (!lines.next(&line)) throw IoError(path, "PCD header has no DATA line", lines.line_no());
    const long ln = lines.line_no();
    const std::vector<std::string_view> w = split_words(line);
    if (w.empty() || w[0].front() == '#') continue;
    const std::string_view key = w[0];
    auto need_size = [&](size_t* out) {
      unsigned long long v = 0;
      if (w.size() != 2 || !parse_number(w[1], &v))
        throw IoError(path, "bad " + std::string(key) + " line", ln);
      *out = static_cast<size_t>(v);
    };
    if (key == "VERSION") {
      // Every version from 0.5 on has the same layout for what we read.
    } else if (key == "FIELDS" || key == "COLUMNS") {
      for (size_t i = 1; i < w.size(); ++i) {
        PcdField f;
        f.name = std::string(w[i]);
        h.fields.push_back(f);
      }
      have_fields = true;
    } else if (key == "SIZE") {
      sizes.assign(w.begin() + 1, w.end());
      have_size = true;
    } else if (key == "TYPE") {
      types.assign(w.begin() + 1, w.end());
      have_type = true;
    } else if (key == "COUNT") {
      counts.assign(w.begin() + 1, w.end());
      have_count = true;
    } else if (key == "WIDTH") {
      need_size(&h.width);
      have_width = true;
    } else if (key == "HEIGHT") {
      need_size(&h.height);
      have_height = true;
    } else if (key == "POINTS") {
      need_size(&h.points);
      have_points = true;
    } else if (key == "VIEWPOINT") {
      if (w.size() != 8) throw IoError(path, "VIEWPOINT needs 7 numbers (tx ty tz qw qx qy qz)", ln);
      for (int i = 0; i < 7; ++i) {
        if (!parse_number(w[i + 1], &h.viewpoint[i]))
          throw IoError(path, "bad VIEWPOINT number '" + std::string(w[i + 1]) + "'", ln);
      }
      h.have_viewpoint = true;
    } else if (key == "DATA") {
      if (w.size() != 2) throw IoError(path, "bad DATA line", ln);
      if (w[1] == "binary_compressed") {
        throw IoError(path, "PCD DATA binary_compressed is unsupported (save it as binary or ascii)", ln);
      }
      if (w[1] != "ascii" && w[1] != "binary")
        throw IoError(path, "unsupported PCD DATA '" + std::string(w[1]) + "'", ln);
      h.data = std::string(w[1]);
    } else {
      throw IoError(path, "not a PCD file or unknown PCD header keyword '" + std::string(key) + "'", ln);
    }
  }
  h.data_offset = lines.position();
  h.lines = lines.line_no();
  if (!have_fields || h.fields.empty()) throw IoError(path, "PCD header has no FIELDS line");
  if (!have_size || !have_type) throw IoError(path, "PCD header needs SIZE and TYPE lines");
  if (!have_width) throw IoError(path, "PCD header has no WIDTH line");
  if (!have_height) h.height = 1;
  const size_t n = h.fields.size();
  if (sizes.size() != n || types.size() != n || (have_count && counts.size() != n)) {
    throw IoError(path, "PCD header: FIELDS, SIZE, TYPE and COUNT must have the same number of entries");
  }
  for (size_t i = 0; i < n; ++i) {
    PcdField& f = h.fields[i];
    unsigned size = 0, count = 1;
    if (!parse_number(sizes[i], &size) || (have_count && !parse_number(counts[i], &count))) {
      throw IoError(path, "PCD header: bad SIZE or COUNT for field '" + f.name + "'");
    }
    if (types[i].size() != 1 || std::string_view("FIU").find(types[i][0]) == std::string_view::npos) {
      throw IoError(path, "PCD header: bad TYPE '" + std::string(types[i]) + "' for field '" + f.name + "'");
    }
    f.type = types[i][0];
    f.size = static_cast<int>(size);
    f.count = static_cast<int>(count);
    const bool ok =
        f.type == 'F' ? (size == 4 || size == 8) : (size == 1 || size == 2 || size == 4 || size == 8);
    if (!ok)
      throw IoError(path, "PCD header: unsupported TYPE " + std::string(1, f.type) + " SIZE " +
                              std::to_string(size) + " for field '" + f.name + "'");
    f.offset = h.data == "binary" ? h.point_bytes : h.point_tokens;
    h.point_bytes += static_cast<size_t>(size) * count;
    h.point_tokens += count;
  }
  // WIDTH x HEIGHT must not wrap around into a small, plausible point count.
  if (h.height != 0 && h.width > std::numeric_limits<size_t>::max() / h.height) {
    throw IoError(path, "PCD header: WIDTH x HEIGHT = " + std::to_string(h.width) + " x " +
                            std::to_string(h.height) + " is too large");
  }
  if (!have_points) h.points = h.width * h.height;
  if (h.points != h.width * h.height) {
    throw IoError(path, "PCD header: POINTS " + std::to_string(h.points) + " is not WIDTH x HEIGHT = " +
                            std::to_string(h.width) + " x " + std::to_string(h.height));
  }
  return h;
}

double pcd_binary_value(const unsigned char* p, const PcdField& f) {
  // PCD binary data is written in the writer's native order; every PCL platform is little-endian.
  auto get = [&](auto v) {
    std::memcpy(&v, p, sizeof(v));
    return static_cast<double>(v);
  };
  switch (f.type) {
    case 'F':
      return f.size == 4 ? get(float()) : get(double());
    case 'I':
      return f.size == 1   ? get(int8_t())
             : f.size == 2 ? get(int16_t())
             : f.size == 4 ? get(int32_t())
                           : get(int64_t());
    default:
      return f.size == 1   ? get(uint8_t())
             : f.size == 2 ? get(uint16_t())
             : f.size == 4 ? get(uint32_t())
                           : get(uint64_t());
  }
}

// Packed 0x00RRGGBB colour: PCL stores it in a float's bits (TYPE F) or as an unsigned int (TYPE U).
uint32_t packed_rgb_binary(const unsigned char* p, const PcdField& f) {
  uint32_t v = 0;
  if (f.size == 4) std::memcpy(&v, p, 4);
  return v;
}

PointCloud read_pcd(const std::string& path, const Eigen::Vector3d& offset) {
  const std::string buf = read_text_file(path);
  const PcdHeader h = parse_pcd_header(path, buf);
  auto field = [&](const char* name) -> const PcdField* {
    for (const PcdField& f : h.fields) {
      if (f.name == name) return &f;
    }
    return nullptr;
  };
  const PcdField* fx = field("x");
  const PcdField* fy = field("y");
  const PcdField* fz = field("z");
  if (!fx || !fy || !fz) throw IoError(path, "PCD has no x, y and z fields");
  const PcdField* fn[3] = {field("normal_x"), field("normal_y"), field("normal_z")};
  const bool normals = fn[0] && fn[1] && fn[2];
  const PcdField* frgb = field("rgb");
  if (!frgb) frgb = field("rgba");
  const PcdField* fint = field("intensity");
  for (const PcdField* f : {fx, fy, fz, fn[0], fn[1], fn[2], frgb, fint}) {
    if (f && f->count != 1)
      throw IoError(path,
                    "PCD field '" + f->name + "' has COUNT " + std::to_string(f->count) + ", expected 1");
  }
  if (frgb && frgb->size != 4)
    throw IoError(path, "PCD field '" + frgb->name + "' must have SIZE 4 (packed colour)");

  const bool organised = h.height > 1;
  if (organised && (h.width > static_cast<size_t>(std::numeric_limits<int32_t>::max()) ||
                    h.height > static_cast<size_t>(std::numeric_limits<int32_t>::max()))) {
    throw IoError(path, "organised PCD of WIDTH x HEIGHT = " + std::to_string(h.width) + " x " +
                            std::to_string(h.height) + " is too large for a range grid");
  }
  PointCloud cloud;
  cloud.points.reserve(std::min(h.points, buf.size() / 3));
  if (organised) {
    // Cells are added as points are read, so a corrupt POINTS allocates nothing the data lacks.
    RangeGrid g;
    g.rows = static_cast<int>(h.height);
    g.cols = static_cast<int>(h.width);
    g.index.reserve(std::min(h.points, buf.size() / 3));
    cloud.grid = std::move(g);
  }
  if (h.have_viewpoint)
    cloud.sensor.origin = Eigen::Vector3d(h.viewpoint[0], h.viewpoint[1], h.viewpoint[2]) - offset;

  // One point's values, whatever the encoding.
  double xyz[3], nrm[3], inten = 0;
  uint32_t rgb = 0;
  auto add_point = [&]() {
    if (organised) {
      const bool empty_cell = std::isnan(xyz[0]) || std::isnan(xyz[1]) || std::isnan(xyz[2]);
      cloud.grid->index.push_back(empty_cell ? -1 : static_cast<int32_t>(cloud.points.size()));
      if (empty_cell) return;
    }
    cloud.points.push_back(local_point(xyz[0], xyz[1], xyz[2], offset));
    if (normals)
      cloud.normals.emplace_back(static_cast<float>(nrm[0]), static_cast<float>(nrm[1]),
                                 static_cast<float>(nrm[2]));
    if (frgb) cloud.colors.emplace_back((rgb >> 16) & 0xff, (rgb >> 8) & 0xff, rgb & 0xff);
    if (fint) cloud.intensity.push_back(static_cast<float>(inten));
  };

  if (h.data == "binary") {
    const size_t available = buf.size() - h.data_offset;
    // Divide rather than multiply: a corrupt POINTS must not wrap around into a plausible size.
    if (h.point_bytes != 0 && h.points > available / h.point_bytes) {
      throw IoError(path, "truncated PCD data: " + std::to_string(available / h.point_bytes) + " of " +
                              std::to_string(h.points) + " points");
    }
    const size_t need = h.points * h.point_bytes;
    if (available < need) {
      throw IoError(path,
                    "truncated PCD data: " + std::to_string(h.point_bytes ? available / h.point_bytes : 0) +
                        " of " + std::to_string(h.points) + " points");
    }
    if (available > need) {
      throw IoError(path, "data after the last PCD point: " + std::to_string(available - need) +
                              " bytes more than POINTS declares");
    }
    const unsigned char* base = reinterpret_cast<const unsigned char*>(buf.data()) + h.data_offset;
    for (size_t i = 0; i < h.points; ++i) {
      const unsigned char* p = base + i * h.point_bytes;
      xyz[0] = pcd_binary_value(p + fx->offset, *fx);
      xyz[1] = pcd_binary_value(p + fy->offset, *fy);
      xyz[2] = pcd_binary_value(p + fz->offset, *fz);
      if (normals) {
        for (int k = 0; k < 3; ++k) nrm[k] = pcd_binary_value(p + fn[k]->offset, *fn[k]);
      }
      if (frgb) rgb = packed_rgb_binary(p + frgb->offset, *frgb);
      if (fint) inten = pcd_binary_value(p + fint->offset, *fint);
      add_point();
    }
    return cloud;
  }

  LineReader lines(buf, h.data_offset);
  std::string_view line;
  size_t i = 0;
  std::vector<std::string_view> w;
  auto number = [&](const PcdField& f) {
    double v = 0;
    if (!parse_number(w[f.offset], &v)) {
      throw IoError(path, "bad number '" + std::string(w[f.offset]) + "' for field '" + f.name + "'",
                    h.lines + lines.line_no());
    }
    return v;
  };
  while (lines.next(&line)) {
    w = split_words(line);
    if (w.empty()) continue;
    const long ln = h.lines + lines.line_no();
    if (i == h.points)
      throw IoError(path, "data after the last PCD point (POINTS is " + std::to_string(h.points) + ")", ln);
    if (w.size() != h.point_tokens) {
      throw IoError(
          path, "expected " + std::to_string(h.point_tokens) + " values, found " + std::to_string(w.size()),
          ln);
    }
    xyz[0] = number(*fx);
    xyz[1] = number(*fy);
    xyz[2] = number(*fz);
    if (normals) {
      for (int k = 0; k < 3; ++k) nrm[k] = number(*fn[k]);
    }
    if (frgb) {
      const std::string_view t = w[frgb->offset];
      bool ok = false;
      // PCL writes a packed colour as its integer even when TYPE is F; other writers print the float
      // whose bits hold it. A plain integer token is the former.
      const bool integer_token =
          !t.empty() && std::all_of(t.begin(), t.end(), [](char c) { return c >= '0' && c <= '9'; });
      if (frgb->type == 'F' && !integer_token) {
        float f = 0;
        ok = parse_number(t, &f);
        std::memcpy(&rgb, &f, 4);
      } else {
        ok = parse_number(t, &rgb);
      }
      if (!ok) throw IoError(path, "bad colour value '" + std::string(t) + "'", ln);
    }
    if (fint) inten = number(*fint);
    add_point();
    ++i;
  }
  if (i < h.points)
    throw IoError(path,
                  "truncated PCD data: " + std::to_string(i) + " of " + std::to_string(h.points) + " points");
  return cloud;
}

std::string encode_pcd(const PointCloud& cloud) {
  const size_t n = cloud.size();
  const bool normals = cloud.has_normals();
  const bool colors = !cloud.colors.empty();
  const bool inten = !cloud.intensity.empty();
  // An organised PCD can hold a grid only when every point sits in exactly one cell.
  bool organised = false;
  if (cloud.grid && !cloud.grid->empty()) {
    std::vector<char> seen(n, 0);
    size_t filled = 0;
    organised = true;
    for (const int32_t i : cloud.grid->index) {
      if (i < 0) continue;
      if (seen[i]) organised = false;
      seen[i] = 1;
      ++filled;
    }
    organised = organised && filled == n;
  }
  std::string fields = "x y z", size = "4 4 4", type = "F F F", count = "1 1 1";
  if (normals) {
    fields += " normal_x normal_y normal_z";
    size += " 4 4 4";
    type += " F F F";
    count += " 1 1 1";
  }
  if (colors) {
    fields += " rgb";
    size += " 4";
    type += " F";
    count += " 1";
  }
  if (inten) {
    fields += " intensity";
    size += " 4";
    type += " F";
    count += " 1";
  }
  const size_t width = organised ? static_cast<size_t>(cloud.grid->cols) : n;
  const size_t height = organised ? static_cast<size_t>(cloud.grid->rows) : 1;
  const Eigen::Vector3d origin = cloud.sensor.origin.value_or(Eigen::Vector3d::Zero());
  std::string out = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS " + fields + "\nSIZE " +
                    size + "\nTYPE " + type + "\nCOUNT " + count + "\nWIDTH " + std::to_string(width) +
                    "\nHEIGHT " + std::to_string(height) + "\nVIEWPOINT " + vec_text(origin) +
                    " 1 0 0 0\nPOINTS " + std::to_string(width * height) + "\nDATA binary\n";
  auto put = [&](float v) { out.append(reinterpret_cast<const char*>(&v), 4); };
  auto put_point = [&](size_t i) {
    for (int k = 0; k < 3; ++k) put(cloud.points[i][k]);
    if (normals) {
      for (int k = 0; k < 3; ++k) put(cloud.normals[i][k]);
    }
    if (colors) {
      const uint32_t rgb =
          (uint32_t{cloud.colors[i][0]} << 16) | (uint32_t{cloud.colors[i][1]} << 8) | cloud.colors[i][2];
      out.append(reinterpret_cast<const char*>(&rgb), 4);
    }
    if (inten) put(cloud.intensity[i]);
  };
  if (organised) {
    const size_t fields_n = 3 + (normals ? 3 : 0) + (colors ? 1 : 0) + (inten ? 1 : 0);
    for (const int32_t i : cloud.grid->index) {
      if (i >= 0) {
        put_point(static_cast<size_t>(i));
      } else {
        for (size_t k = 0; k < fields_n; ++k) put(std::numeric_limits<float>::quiet_NaN());
      }
    }
  } else {
    for (size_t i = 0; i < n; ++i) put_point(i);
  }
  return out;
}

void write_bytes(const std::string& path, const std::string& bytes) {
  atomic_write(
      path, [&](std::ostream& out) { out.write(bytes.data(), static_cast<std::streamsize>(bytes.size())); });
}

}  // namespace

bool is_point_format_file(const std::string& path) {
  const std::string ext = lower_extension(path);
  return ext == ".ply" || ext == ".xyz" || ext == ".pcd" || ext == ".bin" || ext == ".las" || ext == ".ptx" ||
         ext == ".pts";
}

bool is_point_cloud_file(const std::string& path) {
  const std::string ext = lower_extension(path);
  return is_point_format_file(path) || ext == ".obj" || ext == ".stl";
}

namespace {

// The vertex properties a cloud takes, by position in the vertex element (-1 = absent), checked
// once from the header.
struct VertexColumns {
  int x = -1, y = -1, z = -1, nx = -1, ny = -1, nz = -1, r = -1, g = -1, b = -1, intensity = -1;
  PlyType r_type = PlyType::kUInt8, g_type = PlyType::kUInt8, b_type = PlyType::kUInt8;
};

int column_of(const PlyElement& v, const PlyProperty* p) {
  return p ? static_cast<int>(p - v.properties.data()) : -1;
}

VertexColumns vertex_columns(const PlyElement& v, const std::string& path) {
  VertexColumns c;
  const PlyProperty* x = scalar(v, "x", path);
  const PlyProperty* y = scalar(v, "y", path);
  const PlyProperty* z = scalar(v, "z", path);
  if (!x || !y || !z)
    throw IoError(path, "vertex element lacks property " + std::string(!x ? "x" : !y ? "y" : "z"));
  c.x = column_of(v, x), c.y = column_of(v, y), c.z = column_of(v, z);
  const PlyProperty* nx = scalar(v, "nx", path);
  const PlyProperty* ny = scalar(v, "ny", path);
  const PlyProperty* nz = scalar(v, "nz", path);
  if ((nx || ny || nz) && !(nx && ny && nz))
    throw IoError(path, "vertex element has some but not all of nx ny nz");
  c.nx = column_of(v, nx), c.ny = column_of(v, ny), c.nz = column_of(v, nz);
  const PlyProperty* r = scalar(v, "red", path);
  const PlyProperty* g = scalar(v, "green", path);
  const PlyProperty* b = scalar(v, "blue", path);
  if (r && g && b) {
    c.r = column_of(v, r), c.g = column_of(v, g), c.b = column_of(v, b);
    c.r_type = r->type, c.g_type = g->type, c.b_type = b->type;
  }
  const PlyProperty* s = scalar(v, "intensity", path);
  if (!s) s = scalar(v, "scalar_intensity", path);  // CloudCompare's name for a scalar field "intensity"
  if (!s) s = scalar(v, "confidence", path);
  c.intensity = column_of(v, s);
  return c;
}

// Appends the rows of `rows` (the vertex element, or a chunk of it) to the cloud's columns.
void append_vertex_rows(const PlyElement& rows, const VertexColumns& c, const Eigen::Vector3d& offset,
                        PointCloud* cloud) {
  const auto column = [&](int k) -> const std::vector<double>& { return rows.properties[k].values; };
  const size_t n = column(c.x).size();
  const std::vector<double>&x = column(c.x), &y = column(c.y), &z = column(c.z);
  for (size_t i = 0; i < n; ++i) cloud->points.push_back(local_point(x[i], y[i], z[i], offset));
  if (c.nx >= 0) {
    const std::vector<double>&nx = column(c.nx), &ny = column(c.ny), &nz = column(c.nz);
    for (size_t i = 0; i < n; ++i)
      cloud->normals.emplace_back(static_cast<float>(nx[i]), static_cast<float>(ny[i]),
                                  static_cast<float>(nz[i]));
  }
  if (c.r >= 0) {
    const std::vector<double>&r = column(c.r), &g = column(c.g), &b = column(c.b);
    for (size_t i = 0; i < n; ++i)
      cloud->colors.emplace_back(color_channel(r[i], c.r_type), color_channel(g[i], c.g_type),
                                 color_channel(b[i], c.b_type));
  }
  if (c.intensity >= 0) {
    const std::vector<double>& s = column(c.intensity);
    for (size_t i = 0; i < n; ++i) cloud->intensity.push_back(static_cast<float>(s[i]));
  }
}

// What the other elements and the header add: normals from faces (unless the file has its own),
// the range grid, the sensor's origin and view direction.
void finish_cloud(const PlyData& ply, const VertexColumns& c, size_t n, const std::string& path,
                  const Eigen::Vector3d& offset, PointCloud* cloud) {
  // A mesh's winding gives its vertices a reference orientation, unless the file has normals.
  const PlyElement* faces = ply.find("face");
  if (faces && faces->count > 0) {
    if (c.nx < 0) cloud->normals = ply_face_normals(*faces, cloud->points, path);
    cloud->mesh_normals = cloud->has_normals();
  }
  if (const PlyElement* cells = ply.find("range_grid")) cloud->grid = grid_from_ply(ply, *cells, n, path);
  std::vector<double> vals;
  if (obj_info_values(ply, "sensor_origin", 3, &vals, path))
    cloud->sensor.origin = Eigen::Vector3d(vals[0], vals[1], vals[2]) - offset;
  if (obj_info_values(ply, "view_direction", 3, &vals, path)) {
    cloud->sensor.view_direction = Eigen::Vector3d(vals[0], vals[1], vals[2]);
  }
  for (const std::string& info : ply.obj_info) {
    if (info.rfind("projection ", 0) != 0) continue;
    try {
      cloud->projection = SensorProjection::parse(info).shifted(offset);
    } catch (const std::invalid_argument& e) {
      throw IoError(path, std::string("obj_info ") + e.what());
    }
  }
}

void reserve_columns(const VertexColumns& c, size_t n, PointCloud* cloud) {
  cloud->points.reserve(n);
  if (c.nx >= 0) cloud->normals.reserve(n);
  if (c.r >= 0) cloud->colors.reserve(n);
  if (c.intensity >= 0) cloud->intensity.reserve(n);
}

// The PLY read in chunks straight into the cloud's float columns and grid: the vertex values are
// never all held as doubles. Faces (needed whole for the normals) are gathered as read_ply would.
PointCloud read_ply_cloud(const std::string& path, const Eigen::Vector3d& offset) {
  PointCloud cloud;
  VertexColumns columns;
  bool have_vertex = false;
  PlyData kept;  // the face element, whole
  std::optional<RangeGrid> grid;
  const PlyData header =
      read_ply_stream(path, [&](const PlyData& h, size_t element, size_t first_row, const PlyElement& chunk) {
        const PlyElement& e = h.elements[element];
        if (e.name == "vertex") {
          if (first_row == 0) {
            columns = vertex_columns(e, path);
            have_vertex = true;
            reserve_columns(columns, e.count, &cloud);
          }
          append_vertex_rows(chunk, columns, offset, &cloud);
        } else if (e.name == "range_grid") {
          if (first_row == 0) grid.emplace(grid_shape(h, e, path));
          const PlyElement* v = h.find("vertex");
          fill_grid_cells(chunk, first_row, v ? v->count : 0, path, &*grid);
        } else if (e.name == "face") {
          PlyElement* to = kept.find(e.name);
          if (!to) {
            kept.elements.push_back(chunk);
            kept.elements.back().count = e.count;
            return;
          }
          append_rows(to, chunk);
        }
      });
  if (!have_vertex) {
    const PlyElement* v = header.find("vertex");
    if (!v) throw IoError(path, "PLY has no vertex element");
    columns = vertex_columns(*v, path);  // no properties, or no rows: the same checks
  }
  kept.obj_info = header.obj_info;
  kept.comments = header.comments;
  if (const PlyElement* e = header.find("face"); e && !kept.find("face")) kept.elements.push_back(*e);
  // A range_grid declared without properties never came as chunks: the checks say what is wrong.
  if (const PlyElement* cells = header.find("range_grid"); cells && !grid)
    grid.emplace(grid_shape(header, *cells, path));
  finish_cloud(kept, columns, cloud.points.size(), path, offset, &cloud);
  if (grid) cloud.grid = std::move(grid);
  return cloud;
}

}  // namespace

PointCloud cloud_from_ply(const PlyData& ply, const std::string& path, const Eigen::Vector3d& offset) {
  const PlyElement* v = ply.find("vertex");
  if (!v) throw IoError(path, "PLY has no vertex element");
  const VertexColumns columns = vertex_columns(*v, path);
  PointCloud cloud;
  reserve_columns(columns, v->count, &cloud);
  append_vertex_rows(*v, columns, offset, &cloud);
  finish_cloud(ply, columns, v->count, path, offset, &cloud);
  return cloud;
}

PlyData cloud_to_ply(const PointCloud& cloud) {
  if (const std::string problem = cloud_problem(cloud); !problem.empty())
    throw Error("cloud_to_ply: " + problem);
  const size_t n = cloud.size();
  PlyData ply;
  PlyElement v;
  v.name = "vertex";
  v.count = n;
  auto add_vec = [&](const std::vector<Eigen::Vector3f>& src, const char* a, const char* b, const char* c) {
    const char* names[3] = {a, b, c};
    for (int k = 0; k < 3; ++k) {
      PlyProperty p = scalar_property(names[k], PlyType::kFloat32, n);
      for (const Eigen::Vector3f& q : src) p.values.push_back(q[k]);
      v.properties.push_back(std::move(p));
    }
  };
  add_vec(cloud.points, "x", "y", "z");
  if (cloud.has_normals()) add_vec(cloud.normals, "nx", "ny", "nz");
  if (!cloud.colors.empty()) {
    const char* names[3] = {"red", "green", "blue"};
    for (int k = 0; k < 3; ++k) {
      PlyProperty p = scalar_property(names[k], PlyType::kUInt8, n);
      for (const auto& c : cloud.colors) p.values.push_back(c[k]);
      v.properties.push_back(std::move(p));
    }
  }
  if (!cloud.intensity.empty()) {
    PlyProperty p = scalar_property("intensity", PlyType::kFloat32, n);
    p.values.assign(cloud.intensity.begin(), cloud.intensity.end());
    v.properties.push_back(std::move(p));
  }
  ply.elements.push_back(std::move(v));
  if (cloud.grid && !cloud.grid->empty()) {
    const RangeGrid& g = *cloud.grid;
    ply.obj_info.push_back("num_cols " + std::to_string(g.cols));
    ply.obj_info.push_back("num_rows " + std::to_string(g.rows));
    PlyElement cells;
    cells.name = "range_grid";
    cells.count = g.index.size();
    PlyProperty p;
    p.name = "vertex_indices";
    p.type = PlyType::kInt32;
    p.is_list = true;
    p.count_type = PlyType::kUInt8;
    p.list_offsets.reserve(cells.count + 1);
    p.list_offsets.push_back(0);
    for (const int32_t i : g.index) {
      if (i >= 0) p.values.push_back(i);
      p.list_offsets.push_back(static_cast<uint32_t>(p.values.size()));
    }
    cells.properties.push_back(std::move(p));
    ply.elements.push_back(std::move(cells));
  }
  if (cloud.sensor.origin) ply.obj_info.push_back("sensor_origin " + vec_text(*cloud.sensor.origin));
  if (cloud.sensor.view_direction)
    ply.obj_info.push_back("view_direction " + vec_text(*cloud.sensor.view_direction));
  if (cloud.projection) ply.obj_info.push_back(cloud.projection->to_text());
  return ply;
}

PointCloud read_point_cloud(const std::string& path, const Eigen::Vector3d& offset) {
  const std::string ext = lower_extension(path);
  if (ext == ".ply") return read_ply_cloud(path, offset);
  if (ext == ".xyz") return read_xyz(path, offset);
  if (ext == ".pcd") return read_pcd(path, offset);
  if (ext == ".bin") return read_kitti_bin(path, offset);
  if (ext == ".las") return read_las(path, offset);
  if (ext == ".ptx") return read_ptx(path, offset);
  if (ext == ".pts") return read_pts(path, offset);
  if (ext == ".obj") return cloud_from_polygons(read_obj_polygons(path, offset));
  if (ext == ".stl") return cloud_from_polygons(read_stl_polygons(path, offset));
  if (ext == ".laz") {
    throw IoError(path,
                  "LAZ (compressed LAS) is not supported: decompress it to .las first (laszip -i IN.laz -o "
                  "OUT.las, or pdal translate IN.laz OUT.las)");
  }
  throw IoError(
      path, "unsupported point cloud format '" + ext + "' (expected " + std::string(kScanExtensions) + ")");
}

void write_point_cloud(const std::string& path, const PointCloud& cloud, PlyFormat ply_format) {
  if (const std::string problem = cloud_problem(cloud); !problem.empty()) throw IoError(path, problem);
  const std::string ext = lower_extension(path);
  if (ext == ".ply") {
    write_ply(path, cloud_to_ply(cloud), ply_format);
  } else if (ext == ".xyz") {
    write_bytes(path, encode_xyz(cloud));
  } else if (ext == ".pcd") {
    write_bytes(path, encode_pcd(cloud));
  } else {
    throw IoError(path, "unsupported point cloud format '" + ext + "' (expected .ply, .xyz or .pcd)");
  }
}

}  // namespace s2m
