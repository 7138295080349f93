// Tests of scans delivered as meshes: area-weighted vertex normals of a known tetrahedron and
// square, OBJ (index forms, negative indices, polygons), STL ASCII and binary with corner
// welding, PLY with faces, and malformed files refused with file and line.
#include "pipeline/core/mesh_scan.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <string>

#include "pipeline/core/errors.h"
#include "pipeline/core/scan_io.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

void expect_error(const std::string& path, const std::string& what, long line = -1) {
  try {
    read_point_cloud(path);
    ADD_FAILURE() << "no error for " << path << " (expected: " << what << ")";
  } catch (const IoError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
    if (line >= 0) {
      EXPECT_EQ(e.line(), line) << m;
    }
  }
}

// The tetrahedron (0,0,0), (1,0,0), (0,1,0), (0,0,1), faces wound counter-clockwise seen from
// outside. Vector areas: -z/2, -y/2, -x/2 for the three axis faces and (1,1,1)/2 for the slanted
// one, so the area-weighted vertex normals are -(1,1,1)/sqrt(3), +x, +y and +z (an unweighted
// average would tilt the last three toward (1,1,1)).
const Eigen::Vector3f kTetra[4] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
const int kTetraFaces[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};

Eigen::Vector3f expected_tetra_normal(const Eigen::Vector3f& p) {
  if (p == kTetra[0]) return -Eigen::Vector3f::Ones().normalized();
  return p;  // each other corner is a unit axis vector, and its normal is that axis
}

void expect_tetra(const PointCloud& c) {
  ASSERT_EQ(c.size(), 4u);
  ASSERT_EQ(c.normals.size(), 4u);
  bool seen[4] = {false, false, false, false};
  for (size_t i = 0; i < 4; ++i) {
    int which = -1;
    for (int k = 0; k < 4; ++k) {
      if (c.points[i] == kTetra[k]) which = k;
    }
    ASSERT_GE(which, 0) << c.points[i].transpose();
    seen[which] = true;
    EXPECT_LT((c.normals[i] - expected_tetra_normal(c.points[i])).norm(), 1e-6f) << c.normals[i].transpose();
  }
  EXPECT_TRUE(seen[0] && seen[1] && seen[2] && seen[3]);
}

std::string ascii_stl_tetra(const std::string& facet_normal) {
  std::string s = "solid tetra\n";
  for (const auto& f : kTetraFaces) {
    s += "  facet normal " + facet_normal + "\n    outer loop\n";
    for (const int v : f) {
      const Eigen::Vector3f& p = kTetra[v];
      s += "      vertex " + std::to_string(p.x()) + " " + std::to_string(p.y()) + " " +
           std::to_string(p.z()) + "\n";
    }
    s += "    endloop\n  endfacet\n";
  }
  return s + "endsolid tetra\n";
}

std::string binary_stl(const std::string& header80, const std::vector<std::array<Eigen::Vector3f, 3>>& tris) {
  std::string s = header80;
  s.resize(80, ' ');
  const uint32_t n = static_cast<uint32_t>(tris.size());
  s.append(reinterpret_cast<const char*>(&n), 4);
  for (const auto& t : tris) {
    const float normal[3] = {9, 9, 9};  // wrong on purpose: the winding decides
    s.append(reinterpret_cast<const char*>(normal), 12);
    for (const auto& p : t) s.append(reinterpret_cast<const char*>(p.data()), 12);
    s.append(2, '\0');
  }
  return s;
}

TEST(MeshScan, AreaWeightedNormalsOfATetrahedronAndAPolygon) {
  PolygonSoup tetra;
  tetra.vertices.assign(kTetra, kTetra + 4);
  for (const auto& f : kTetraFaces) {
    tetra.indices.insert(tetra.indices.end(), f, f + 3);
    tetra.offsets.push_back(static_cast<uint32_t>(tetra.indices.size()));
  }
  expect_tetra(cloud_from_polygons(tetra));
  // An L-shaped hexagon (non-convex, in the plane z = 2) and a vertex no face touches.
  PolygonSoup l;
  l.vertices = {{0, 0, 2}, {2, 0, 2}, {2, 1, 2}, {1, 1, 2}, {1, 2, 2}, {0, 2, 2}, {5, 5, 5}};
  l.indices = {0, 1, 2, 3, 4, 5};
  l.offsets = {0, 6};
  const std::vector<Eigen::Vector3f> n = area_weighted_vertex_normals(l);
  for (int i = 0; i < 6; ++i) EXPECT_LT((n[i] - Eigen::Vector3f(0, 0, 1)).norm(), 1e-6f) << i;
  EXPECT_EQ(n[6], Eigen::Vector3f::Zero());
}

TEST(MeshScan, ObjIndexFormsNegativeIndicesAndIgnoredStatements) {
  const std::string dir = test::scratch_dir("mesh_obj");
  const std::string path = dir + "/tetra.obj";
  write_file(path,
             "# a tetrahedron\nmtllib none.mtl\no tetra\n"
             "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1 1.0\n"
             "vt 0 0\nvn 0 0 1\ng side\nusemtl red\ns 1\n"
             "f 1/1/1 3//1 2\n"
             "f -4 -3/1 -1  # relative: 1 2 4\n"
             "f 1 4 3\nf 2 3 4\nl 1 2\n");
  expect_tetra(read_point_cloud(path));
  const std::string points = dir + "/points.obj";
  write_file(points, "v 1 2 3\nv 4 5 6\n");
  const PointCloud c = read_point_cloud(points);
  EXPECT_EQ(c.size(), 2u);
  EXPECT_TRUE(c.normals.empty());  // no face, no orientation
}

TEST(MeshScan, StlAsciiAndBinaryWeldCorners) {
  const std::string dir = test::scratch_dir("mesh_stl");
  const std::string ascii = dir + "/tetra_ascii.stl";
  write_file(ascii, ascii_stl_tetra("0 0 0"));
  expect_tetra(read_point_cloud(ascii));
  std::vector<std::array<Eigen::Vector3f, 3>> tris;
  for (const auto& f : kTetraFaces) tris.push_back({kTetra[f[0]], kTetra[f[1]], kTetra[f[2]]});
  // A binary file whose header starts with "solid" is still binary: its size says so.
  const std::string binary = dir + "/tetra_binary.stl";
  write_file(binary, binary_stl("solid but binary", tris));
  expect_tetra(read_point_cloud(binary));
  // -0 and +0 are the same position: two triangles sharing an edge give 4 vertices, not 5.
  const std::string zeros = dir + "/zeros.stl";
  write_file(zeros,
             binary_stl("", {{Eigen::Vector3f(0, 0, 0), Eigen::Vector3f(1, 0, 0), Eigen::Vector3f(0, 1, 0)},
                             {Eigen::Vector3f(-0.0f, 1, 0), Eigen::Vector3f(1, 0, -0.0f),
                              Eigen::Vector3f(1, 1, 0)}}));
  const PointCloud z = read_point_cloud(zeros);
  EXPECT_EQ(z.size(), 4u);
  for (const Eigen::Vector3f& n : z.normals) EXPECT_LT((n - Eigen::Vector3f(0, 0, 1)).norm(), 1e-6f);
}

TEST(MeshScan, PlyWithFaces) {
  const std::string dir = test::scratch_dir("mesh_ply");
  // The cube [0,1]^3 with outward quads: every corner touches three faces of equal area, so its
  // normal points along (corner - centre).
  std::string cube =
      "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
      "property float z\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 8; ++i)
    cube += std::to_string(i & 1) + " " + std::to_string((i >> 1) & 1) + " " + std::to_string((i >> 2) & 1) +
            "\n";
  cube += "4 0 2 3 1\n4 4 5 7 6\n4 0 1 5 4\n4 2 6 7 3\n4 0 4 6 2\n4 1 3 7 5\n";
  const std::string path = dir + "/cube.ply";
  write_file(path, cube);
  const PointCloud c = read_point_cloud(path);
  ASSERT_EQ(c.size(), 8u);
  ASSERT_EQ(c.normals.size(), 8u);
  for (size_t i = 0; i < 8; ++i) {
    const Eigen::Vector3f expected = (c.points[i] - Eigen::Vector3f::Constant(0.5f)).normalized();
    EXPECT_LT((c.normals[i] - expected).norm(), 1e-6f) << i;
  }
  // Normals in the file win over the faces; an empty face element leaves a point cloud alone.
  const std::string with_normals = dir + "/normals.ply";
  write_file(
      with_normals,
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n0 0 0 1 0 0\n1 0 0 1 0 0\n0 1 0 1 0 0\n3 0 1 2\n");
  const PointCloud w = read_point_cloud(with_normals);
  for (const Eigen::Vector3f& n : w.normals) EXPECT_EQ(n, Eigen::Vector3f(1, 0, 0));
  const std::string no_faces = dir + "/no_faces.ply";
  write_file(no_faces,
             "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 0\nproperty list uchar int vertex_indices\nend_header\n1 2 3\n");
  EXPECT_TRUE(read_point_cloud(no_faces).normals.empty());
  const std::string bad = dir + "/bad_face.ply";
  write_file(
      bad,
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  expect_error(bad, "face refers to vertex 3, but there are 3 vertices");
}

TEST(MeshScan, Errors) {
  const std::string dir = test::scratch_dir("mesh_bad");
  auto file = [&](const std::string& name, const std::string& text) {
    const std::string path = dir + "/" + name;
    write_file(path, text);
    return path;
  };
  expect_error(file("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"), "face vertex 4 out of range", 4);
  expect_error(file("before.obj", "v 0 0 0\nf -1 -2 -3\n"), "reaches before the first vertex", 2);
  // The most negative index: negating it overflowed, and the index went through unchecked.
  expect_error(file("min.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9223372036854775808\n"),
               "face vertex -9223372036854775808 reaches before the first vertex", 4);
  expect_error(file("zero.obj", "v 0 0 0\nf 0 1 1\n"), "bad face vertex '0'", 2);
  expect_error(file("two.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n"), "face with 2 vertices", 3);
  expect_error(file("number.obj", "v 0 zero 0\n"), "bad number 'zero'", 1);
  expect_error(file("short.obj", "v 0 0\n"), "expected \"v x y z [w]\"", 1);
  std::string cut =
      binary_stl("", {{Eigen::Vector3f(0, 0, 0), Eigen::Vector3f(1, 0, 0), Eigen::Vector3f(0, 1, 0)}});
  cut.pop_back();
  expect_error(file("cut.stl", cut),
               "binary STL header declares 1 triangles (134 bytes), the file has 133 bytes");
  expect_error(file("tiny.stl", "abc"), "not an STL file");
  expect_error(
      file("two.stl",
           "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\n"),
      "has 2 vertices (expected 3)", 7);
  expect_error(file("open.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"),
               "has no endfacet");
  expect_error(file("word.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 q\n"), "bad number 'q'",
               4);
}

// Every prefix of valid OBJ and STL files is read or refused with IoError, never a crash.
TEST(MeshScan, PrefixesNeverCrash) {
  const std::string dir = test::scratch_dir("mesh_prefix");
  const std::string obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf -4 -1 -2\nf 2 3 4\n";
  std::vector<std::array<Eigen::Vector3f, 3>> tris;
  for (const auto& f : kTetraFaces) tris.push_back({kTetra[f[0]], kTetra[f[1]], kTetra[f[2]]});
  const std::string stls[2] = {ascii_stl_tetra("0 0 1"), binary_stl("", tris)};
  auto survive = [&](const std::string& path, const std::string& bytes) {
    write_file(path, bytes);
    try {
      const PointCloud c = read_point_cloud(path);
      EXPECT_LE(c.size(), 12u);
    } catch (const IoError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    }
  };
  for (size_t n = 0; n <= obj.size(); ++n) survive(dir + "/p.obj", obj.substr(0, n));
  for (const std::string& stl : stls) {
    for (size_t n = 0; n <= stl.size(); n += 3) survive(dir + "/p.stl", stl.substr(0, n));
  }
}

}  // namespace
}  // namespace s2m
