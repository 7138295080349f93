// Tests for pipeline/core/mesh_io: round trips through PLY (binary, ascii), OBJ, OFF and STL, each
// file cross-read by CGAL's polygon-soup reader (and our own PLY reader), plus error cases.
#include "pipeline/core/mesh_io.h"

#include <CGAL/IO/polygon_soup_io.h>
#include <CGAL/Simple_cartesian.h>
#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/mesh_check.h"
#include "pipeline/core/ply.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

namespace fs = std::filesystem;
using Kernel = CGAL::Simple_cartesian<double>;

// A regular octahedron (6 vertices, 8 faces, counter-clockwise seen from outside) with its exact
// outward vertex normals, shifted off the origin and scaled by a value that is not a float, so
// coordinate precision shows.
TriangleMesh octahedron() {
  TriangleMesh m;
  const Eigen::Vector3d c(0.1, -2.3, 7.0);
  const double r = 0.123456789;
  const std::array<Eigen::Vector3d, 6> dirs = {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(-1, 0, 0),
                                               Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, -1, 0),
                                               Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, -1)};
  for (const auto& d : dirs) {
    m.vertices.push_back(c + r * d);
    m.normals.push_back(d);
  }
  // +x=0 -x=1 +y=2 -y=3 +z=4 -z=5
  m.faces = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  return m;
}

struct Soup {
  std::vector<Kernel::Point_3> points;
  std::vector<std::vector<size_t>> polygons;
};

Soup read_with_cgal(const std::string& path) {
  Soup soup;
  EXPECT_TRUE(CGAL::IO::read_polygon_soup(path, soup.points, soup.polygons)) << path;
  return soup;
}

void expect_same_geometry(const TriangleMesh& expected, const TriangleMesh& got, bool normals) {
  ASSERT_EQ(got.vertex_count(), expected.vertex_count());
  ASSERT_EQ(got.face_count(), expected.face_count());
  for (size_t i = 0; i < expected.vertices.size(); ++i) {
    // Files hold float coordinates: the value read back is the float nearest to the input.
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(got.vertices[i][k], static_cast<double>(static_cast<float>(expected.vertices[i][k]))) << i;
    }
  }
  for (size_t f = 0; f < expected.faces.size(); ++f) EXPECT_EQ(got.faces[f], expected.faces[f]) << f;
  if (normals) {
    ASSERT_TRUE(got.has_normals());
    for (size_t i = 0; i < expected.normals.size(); ++i)
      EXPECT_LT((got.normals[i] - expected.normals[i]).norm(), 1e-6);
  }
}

struct Case {
  std::string name;
  std::string ext;
  bool binary;
  bool normals;  // whether the format stores vertex normals
};

class MeshRoundTrip : public ::testing::TestWithParam<Case> {};

TEST_P(MeshRoundTrip, CountsCoordinatesNormalsAndSecondReader) {
  const Case c = GetParam();
  const std::string dir = test::scratch_dir("mesh_io_" + c.name);
  const std::string path = dir + "/mesh." + c.ext;
  const TriangleMesh mesh = octahedron();
  MeshWriteOptions options;
  options.binary = c.binary;
  write_mesh(path, mesh, options);

  const TriangleMesh back = read_mesh(path);
  if (c.ext == "stl") {
    // STL stores three corners per facet; the reader merges equal corners back into 6 vertices.
    // Their order is the reader's, so compare as sets through the faces' corner positions.
    ASSERT_EQ(back.vertex_count(), mesh.vertex_count());
    ASSERT_EQ(back.face_count(), mesh.face_count());
    EXPECT_FALSE(back.has_normals());
    for (size_t f = 0; f < mesh.faces.size(); ++f) {
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d& want = mesh.vertices[mesh.faces[f][k]];
        const Eigen::Vector3d& got = back.vertices[back.faces[f][k]];
        for (int d = 0; d < 3; ++d) {
          EXPECT_EQ(got[d], static_cast<double>(static_cast<float>(want[d])))
              << "face " << f << " corner " << k;
        }
      }
    }
  } else {
    expect_same_geometry(mesh, back, c.normals);
  }

  const Soup soup = read_with_cgal(path);
  EXPECT_EQ(soup.points.size(), mesh.vertex_count());
  EXPECT_EQ(soup.polygons.size(), mesh.face_count());
  for (const auto& poly : soup.polygons) EXPECT_EQ(poly.size(), 3u);

  if (c.ext == "ply") {
    const PlyData ply = read_ply(path);
    EXPECT_EQ(ply.format, c.binary ? PlyFormat::kBinaryLittleEndian : PlyFormat::kAscii);
    ASSERT_NE(ply.find("vertex"), nullptr);
    ASSERT_NE(ply.find("face"), nullptr);
    EXPECT_EQ(ply.find("vertex")->count, mesh.vertex_count());
    EXPECT_EQ(ply.find("face")->count, mesh.face_count());
    EXPECT_NE(ply.find("vertex")->find("nx"), nullptr);
    EXPECT_EQ(ply.find("vertex")->find("x")->type, PlyType::kFloat32);
  }
  if (c.ext == "stl" && c.binary) {
    // Binary STL: 80-byte header, uint32 count, 50 bytes per facet.
    EXPECT_EQ(fs::file_size(path), 84u + 50u * mesh.face_count());
  }

  // Deterministic bytes, and no temporary left behind.
  const std::string first = sha256_file(path);
  write_mesh(path, mesh, options);
  EXPECT_EQ(sha256_file(path), first);
  for (const auto& entry : fs::directory_iterator(dir)) {
    EXPECT_EQ(entry.path().filename().string().find(kTempMarker), std::string::npos) << entry.path();
  }
}

INSTANTIATE_TEST_SUITE_P(Formats, MeshRoundTrip,
                         ::testing::Values(Case{"ply_binary", "ply", true, true},
                                           Case{"ply_ascii", "ply", false, true},
                                           Case{"obj", "obj", false, true}, Case{"off", "off", false, true},
                                           Case{"stl", "stl", true, false}),
                         [](const ::testing::TestParamInfo<Case>& info) { return info.param.name; });

// Vertex colours survive PLY (binary and text), OBJ and OFF exactly, with and without normals and
// through the coordinate-offset writers; STL, which has none, reads back without colours.
TEST(MeshIo, VertexColoursRoundTripInEveryFormatThatHasThem) {
  TriangleMesh m = octahedron();
  for (size_t i = 0; i < m.vertex_count(); ++i)
    m.colors.emplace_back(static_cast<uint8_t>(40 * i), static_cast<uint8_t>(255 - 17 * i),
                          static_cast<uint8_t>(i * i));
  const std::string dir = test::scratch_dir("mesh_io_colours");
  const auto file = [&](const std::string& name) { return dir + "/" + name; };
  for (const std::string ext : {".ply", ".obj", ".off"}) {
    for (const bool binary : {true, false}) {
      for (const bool normals : {true, false}) {
        for (const bool offset : {false, true}) {
          MeshWriteOptions o;
          o.binary = binary;
          o.normals = normals;
          if (offset) o.offset = Eigen::Vector3d(500000, 4000000, 100);
          const std::string path = file("c" + ext);
          write_mesh(path, m, o);
          const TriangleMesh back = read_mesh(path);
          const std::string what =
              ext + (binary ? " binary" : " text") + (normals ? " normals" : "") + (offset ? " offset" : "");
          ASSERT_TRUE(back.has_colors()) << what;
          EXPECT_EQ(back.colors, m.colors) << what;
          EXPECT_EQ(back.has_normals(), normals) << what;
          EXPECT_EQ(back.faces, m.faces) << what;
        }
      }
    }
  }
  MeshWriteOptions no_colours;
  no_colours.colors = false;
  write_mesh(file("n.ply"), m, no_colours);
  EXPECT_FALSE(read_mesh(file("n.ply")).has_colors());
  write_mesh(file("s.stl"), m);
  EXPECT_FALSE(read_mesh(file("s.stl")).has_colors());
  write_mesh(file("plain.ply"), octahedron());
  EXPECT_TRUE(read_mesh(file("plain.ply")).colors.empty());
}

// Named per-vertex values survive PLY (with and without an offset) and follow their vertices
// when unused vertices are dropped; OBJ has no place for them.
TEST(MeshIo, VertexScalarsRoundTripThroughPly) {
  TriangleMesh m = octahedron();
  m.scalars.push_back({"distance_to_data", {0.5f, 1.5f, 2.5f, 3.5f, 4.5f, 5.5f}});
  m.scalars.push_back({"scan_count", {1, 2, 3, 4, 5, 6}});
  const std::string dir = test::scratch_dir("mesh_io_scalars");
  for (const bool offset : {false, true}) {
    MeshWriteOptions o;
    if (offset) o.offset = Eigen::Vector3d(1000, 0, 0);
    write_mesh(dir + "/s.ply", m, o);
    const TriangleMesh back = read_mesh(dir + "/s.ply");
    ASSERT_EQ(back.scalars.size(), 2u) << offset;
    EXPECT_EQ(back.scalars[0].name, "distance_to_data");
    EXPECT_EQ(back.scalars[0].values, m.scalars[0].values);
    EXPECT_EQ(back.scalars[1].values, m.scalars[1].values);
    EXPECT_TRUE(back.has_normals());
    EXPECT_EQ(back.faces, m.faces);
    if (!offset) {
      for (size_t i = 0; i < m.vertex_count(); ++i)
        for (int k = 0; k < 3; ++k)
          EXPECT_EQ(back.vertices[i][k], static_cast<double>(static_cast<float>(m.vertices[i][k])));
    }
  }
  write_mesh(dir + "/s.obj", m);
  EXPECT_TRUE(read_mesh(dir + "/s.obj").scalars.empty());
  TriangleMesh unused = m;
  unused.vertices.insert(unused.vertices.begin(), Eigen::Vector3d(9, 9, 9));
  unused.normals.insert(unused.normals.begin(), Eigen::Vector3d(0, 0, 1));
  for (auto& s : unused.scalars) s.values.insert(s.values.begin(), -1.0f);
  for (auto& f : unused.faces)
    for (int32_t& v : f) ++v;
  EXPECT_EQ(remove_unreferenced_vertices(unused), 1u);
  EXPECT_EQ(unused.scalars[0].values, m.scalars[0].values);
}

TEST(MeshIo, NormalsCanBeLeftOut) {
  const std::string dir = test::scratch_dir("mesh_io_no_normals");
  MeshWriteOptions options;
  options.normals = false;
  for (const std::string ext : {"ply", "obj", "off"}) {
    write_mesh(dir + "/m." + ext, octahedron(), options);
    const TriangleMesh back = read_mesh(dir + "/m." + ext);
    EXPECT_EQ(back.vertex_count(), 6u) << ext;
    EXPECT_FALSE(back.has_normals()) << ext;
  }
}

// A change of units on export: (v + offset) x scale in every format (not v x scale + offset),
// normals unchanged; with and without an offset (our own writers, OpenMesh's).
TEST(MeshIo, ScaleMultipliesTheVerticesAfterTheOffset) {
  const std::string dir = test::scratch_dir("mesh_io_scale");
  const TriangleMesh mesh = octahedron();
  for (const Eigen::Vector3d& offset : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(5, -3, 2)}) {
    MeshWriteOptions options;
    options.offset = offset;
    options.scale = 1000;
    for (const std::string ext : {"ply", "obj", "off"}) {
      write_mesh(dir + "/m." + ext, mesh, options);
      const TriangleMesh back = read_mesh(dir + "/m." + ext);
      ASSERT_EQ(back.vertex_count(), mesh.vertex_count()) << ext;
      for (size_t i = 0; i < mesh.vertex_count(); ++i) {
        const Eigen::Vector3d want = (mesh.vertices[i] + offset) * 1000;
        // read_mesh reads float coordinates: the offset is small enough for them
        EXPECT_LT((back.vertices[i] - want).norm(), 1e-6 * (1 + want.norm())) << ext << " vertex " << i;
        EXPECT_LT((back.normals[i] - mesh.normals[i]).norm(), 1e-6) << ext << " vertex " << i;
      }
    }
  }
  MeshWriteOptions bad;
  bad.scale = 0;
  EXPECT_THROW(write_mesh(dir + "/bad.ply", mesh, bad), IoError);
}

// Three triangles on one edge: a non-manifold mesh OpenMesh's halfedge structure cannot hold.
// It must still be written and read back as it is, with the same counts in CGAL's reader.
TEST(MeshIo, NonManifoldMeshKeepsEveryFace) {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0}, {0.5, 0, 1}};
  m.faces = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const std::string dir = test::scratch_dir("mesh_io_nonmanifold");
  for (const std::string ext : {"ply", "obj", "off", "stl"}) {
    const std::string path = dir + "/m." + ext;
    write_mesh(path, m);
    const TriangleMesh back = read_mesh(path);
    EXPECT_EQ(back.vertex_count(), 5u) << ext;
    EXPECT_EQ(back.face_count(), 3u) << ext;
    const Soup soup = read_with_cgal(path);
    EXPECT_EQ(soup.points.size(), 5u) << ext;
    EXPECT_EQ(soup.polygons.size(), 3u) << ext;
  }
}

TEST(MeshIo, QuadsAreSplitIntoTriangles) {
  const std::string dir = test::scratch_dir("mesh_io_quads");
  const std::string path = dir + "/quad.off";
  std::ofstream(path) << "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
  const TriangleMesh m = read_mesh(path);
  ASSERT_EQ(m.vertex_count(), 4u);
  ASSERT_EQ(m.face_count(), 2u);
  EXPECT_EQ(m.faces[0], (std::array<int32_t, 3>{0, 1, 2}));
  EXPECT_EQ(m.faces[1], (std::array<int32_t, 3>{0, 2, 3}));
}

TEST(MeshIo, FormatFromExtension) {
  EXPECT_EQ(mesh_format_for("a/b/mesh.PLY"), MeshFormat::kPly);
  EXPECT_EQ(mesh_format_for("mesh.obj"), MeshFormat::kObj);
  EXPECT_EQ(mesh_format_for("mesh.Off"), MeshFormat::kOff);
  EXPECT_EQ(mesh_format_for("mesh.stl"), MeshFormat::kStl);
  EXPECT_STREQ(mesh_format_name(MeshFormat::kStl), "stl");
  EXPECT_STREQ(mesh_format_name(MeshFormat::kOff), "off");
}

TEST(MeshIo, BadExtensionIsAnIoErrorNamingTheFile) {
  const std::string dir = test::scratch_dir("mesh_io_bad_ext");
  try {
    write_mesh(dir + "/mesh.vrml", octahedron());
    FAIL() << "no error";
  } catch (const IoError& e) {
    EXPECT_EQ(e.file(), dir + "/mesh.vrml");
    EXPECT_NE(std::string(e.what()).find(".ply"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(file_exists(dir + "/mesh.vrml"));
  EXPECT_THROW(read_mesh(dir + "/mesh.xyz"), IoError);
}

TEST(MeshIo, MissingEmptyOrGarbageFileIsAnIoError) {
  const std::string dir = test::scratch_dir("mesh_io_missing");
  try {
    read_mesh(dir + "/nothing.ply");
    FAIL() << "no error";
  } catch (const IoError& e) {
    EXPECT_EQ(e.file(), dir + "/nothing.ply");
    EXPECT_NE(e.reason().find("no such file"), std::string::npos) << e.what();
  }
  std::ofstream(dir + "/empty.obj").close();
  EXPECT_THROW(read_mesh(dir + "/empty.obj"), IoError);
  std::ofstream(dir + "/garbage.ply") << "this is not a ply file\n";
  EXPECT_THROW(read_mesh(dir + "/garbage.ply"), IoError);
}

TEST(MeshIo, FaceIndexOutOfRangeIsRejectedBeforeWriting) {
  TriangleMesh m = octahedron();
  m.faces.push_back({0, 1, 6});
  const std::string dir = test::scratch_dir("mesh_io_bad_index");
  EXPECT_THROW(write_mesh(dir + "/m.ply", m), IoError);
  EXPECT_FALSE(file_exists(dir + "/m.ply"));
}

}  // namespace
}  // namespace s2m
