// Tests of PointCloud file I/O: PLY mapping (range grids, sensor info, intensity names), ASCII XYZ,
// PCD and KITTI .bin, against hand-written files with known values, round trips, and the real
// bunny and lidar-pair scans. LAS, PTX/PTS and meshes have their own tests.
#include "pipeline/core/scan_io.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

void expect_error(const std::function<void()>& f, const std::string& path, const std::string& what,
                  long line = -1) {
  try {
    f();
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

void expect_read_error(const std::string& path, const std::string& what, long line = -1) {
  expect_error([&] { read_point_cloud(path); }, path, what, line);
}

void expect_same(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (std::isnan(a.points[i][k])) {
        EXPECT_TRUE(std::isnan(b.points[i][k]));
      } else {
        EXPECT_EQ(a.points[i][k], b.points[i][k]) << i;
      }
    }
  }
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.colors, b.colors);
  EXPECT_EQ(a.intensity, b.intensity);
  ASSERT_EQ(a.grid.has_value(), b.grid.has_value());
  if (a.grid) {
    EXPECT_EQ(a.grid->rows, b.grid->rows);
    EXPECT_EQ(a.grid->cols, b.grid->cols);
    EXPECT_EQ(a.grid->index, b.grid->index);
  }
  EXPECT_EQ(a.sensor.origin, b.sensor.origin);
  EXPECT_EQ(a.sensor.view_direction, b.sensor.view_direction);
}

// A 2 x 3 organised cloud with every attribute.
PointCloud full_cloud() {
  PointCloud c;
  c.points = {{0.1f, -2.5f, 3e-8f}, {1, 2, 3}, {-0.25f, 1e6f, 7}, {4, 5, 6}};
  c.normals = {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {0.6f, 0.8f, 0}};
  c.colors = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {12, 34, 56}};
  c.intensity = {0.5f, 1.0f, 0.0f, 0.125f};
  RangeGrid g;
  g.rows = 2;
  g.cols = 3;
  g.index = {0, -1, 1, 2, -1, 3};
  c.grid = g;
  c.sensor.origin = Eigen::Vector3d(0.1, -0.2, 1.0 / 3.0);
  c.sensor.view_direction = Eigen::Vector3d(0, 0, 1);
  return c;
}

const char* kGridPly =
    "ply\n"
    "format ascii 1.0\n"
    "obj_info num_cols 3\n"
    "obj_info num_rows 2\n"
    "obj_info sensor_origin 0 0.5 -1\n"
    "obj_info view_direction 0 0 1\n"
    "element vertex 4\n"
    "property float x\n"
    "property float y\n"
    "property float z\n"
    "property float confidence\n"
    "element range_grid 6\n"
    "property list uchar int vertex_indices\n"
    "end_header\n"
    "0.5 1 2 0.9\n"
    "1.5 1 2 0.8\n"
    "0.5 2 2 0.7\n"
    "1.5 2 nan 0.6\n"
    "1 0\n0\n1 1\n1 2\n0\n1 3\n";

TEST(ScanIo, HandWrittenRangeGridPly) {
  const std::string dir = test::scratch_dir("scan_io_grid");
  write_file(dir + "/g.ply", kGridPly);
  const PointCloud c = read_point_cloud(dir + "/g.ply");
  ASSERT_EQ(c.size(), 4u);
  EXPECT_EQ(c.points[1], Eigen::Vector3f(1.5f, 1, 2));
  EXPECT_TRUE(std::isnan(c.points[3].z()));  // kept: preprocess drops and counts them
  EXPECT_FALSE(c.has_normals());
  EXPECT_TRUE(c.colors.empty());
  EXPECT_EQ(c.intensity, (std::vector<float>{0.9f, 0.8f, 0.7f, 0.6f}));  // confidence
  ASSERT_TRUE(c.grid.has_value());
  EXPECT_EQ(c.grid->rows, 2);
  EXPECT_EQ(c.grid->cols, 3);
  EXPECT_EQ(c.grid->index, (std::vector<int32_t>{0, -1, 1, 2, -1, 3}));
  EXPECT_EQ(c.grid->at(1, 0), 2);
  ASSERT_TRUE(c.sensor.origin.has_value());
  EXPECT_EQ(*c.sensor.origin, Eigen::Vector3d(0, 0.5, -1));
  ASSERT_TRUE(c.sensor.view_direction.has_value());
  EXPECT_EQ(*c.sensor.view_direction, Eigen::Vector3d(0, 0, 1));
}

TEST(ScanIo, RangeGridErrors) {
  const std::string dir = test::scratch_dir("scan_io_grid_errors");
  const std::string good = kGridPly;
  auto variant = [&](const std::string& name, const std::string& from, const std::string& to) {
    std::string s = good;
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    s.replace(at, from.size(), to);
    write_file(dir + "/" + name, s);
    return dir + "/" + name;
  };
  expect_read_error(variant("index.ply", "1 3\n", "1 4\n"), "refers to vertex 4, but there are 4 vertices");
  expect_read_error(variant("rows.ply", "num_rows 2", "num_rows 3"),
                    "range_grid has 6 cells, but num_rows x num_cols");
  expect_read_error(variant("nocols.ply", "obj_info num_cols 3\n", ""),
                    "without obj_info num_cols and num_rows");
  expect_read_error(variant("two.ply", "1 3\n", "2 3 1\n"), "lists 2 vertices");
  expect_read_error(variant("origin.ply", "sensor_origin 0 0.5 -1", "sensor_origin 0 0.5"),
                    "sensor_origin needs 3");
  expect_read_error(variant("projection.ply", "sensor_origin 0 0.5 -1", "projection rational 3 4 12 0 1"),
                    "obj_info projection");
  // A side beyond int with no cells (0 x 3e9) was converted to int anyway (UBSan in the fuzz build).
  write_file(dir + "/side.ply",
             "ply\nformat ascii 1.0\nobj_info num_cols 0\nobj_info num_rows 3000000000\nelement vertex 0\n"
             "property float x\nproperty float y\nproperty float z\nelement range_grid 0\n"
             "property list uchar int vertex_indices\nend_header\n");
  expect_read_error(dir + "/side.ply", "bad range grid size 3000000000.000000 x 0.000000");
  expect_read_error(variant("nan.ply", "num_rows 2", "num_rows nan"), "bad range grid size");
}

TEST(ScanIo, PlyVertexProperties) {
  const std::string dir = test::scratch_dir("scan_io_props");
  write_file(
      dir + "/p.ply",
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\n"
      "property float nx\nproperty float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\n"
      "property uchar blue\nproperty float intensity\nproperty float confidence\nproperty int label\n"
      "end_header\n"
      "0.1 0.2 0.3 0 0 1 10 20 30 0.25 9 7\n"
      "1 2 3 1 0 0 255 0 128 0.75 9 8\n");
  const PointCloud c = read_point_cloud(dir + "/p.ply");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.points[0], Eigen::Vector3f(0.1f, 0.2f, 0.3f));
  ASSERT_TRUE(c.has_normals());
  EXPECT_EQ(c.normals[1], Eigen::Vector3f(1, 0, 0));
  ASSERT_EQ(c.colors.size(), 2u);
  EXPECT_EQ(c.colors[1], (Eigen::Matrix<uint8_t, 3, 1>(255, 0, 128)));
  EXPECT_EQ(c.intensity, (std::vector<float>{0.25f, 0.75f}));  // intensity wins over confidence
  EXPECT_FALSE(c.grid.has_value());
  EXPECT_FALSE(c.sensor.origin.has_value());
}

TEST(ScanIo, PlyWithoutCoordinatesOrVertices) {
  const std::string dir = test::scratch_dir("scan_io_noxyz");
  write_file(
      dir + "/a.ply",
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n");
  expect_read_error(dir + "/a.ply", "lacks property z");
  write_file(dir + "/b.ply",
             "ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int v\nend_header\n");
  expect_read_error(dir + "/b.ply", "no vertex element");
  write_file(dir + "/c.ply",
             "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float "
             "z\nend_header\n");
  EXPECT_TRUE(read_point_cloud(dir + "/c.ply").empty());
}

class CloudRoundTrip : public ::testing::TestWithParam<PlyFormat> {};

TEST_P(CloudRoundTrip, PlyKeepsEverything) {
  const std::string dir = test::scratch_dir("scan_io_rt_" + std::to_string(static_cast<int>(GetParam())));
  const PointCloud c = full_cloud();
  write_point_cloud(dir + "/c.ply", c, GetParam());
  const PointCloud r = read_point_cloud(dir + "/c.ply");
  expect_same(c, r);
  EXPECT_EQ(read_ply(dir + "/c.ply").format, GetParam());
  write_point_cloud(dir + "/d.ply", r, GetParam());
  EXPECT_EQ(read_text_file(dir + "/c.ply"), read_text_file(dir + "/d.ply"));
}

INSTANTIATE_TEST_SUITE_P(AllEncodings, CloudRoundTrip,
                         ::testing::Values(PlyFormat::kAscii, PlyFormat::kBinaryLittleEndian,
                                           PlyFormat::kBinaryBigEndian));

// Larger than the reader's chunks, organised with holes, every attribute: the streaming path of
// read_point_cloud gives what the whole table read by read_ply gives, in every encoding.
TEST(ScanIo, StreamedPlyEqualsTheWholeTable) {
  const std::string dir = test::scratch_dir("scan_io_stream");
  PointCloud c;
  RangeGrid g;
  g.rows = 300;
  g.cols = 500;  // 150,000 cells, more than two chunks
  for (int r = 0; r < g.rows; ++r) {
    for (int col = 0; col < g.cols; ++col) {
      if ((r * 7 + col * 3) % 11 == 0) {
        g.index.push_back(-1);
        continue;
      }
      g.index.push_back(static_cast<int32_t>(c.points.size()));
      c.points.emplace_back(0.01f * col, 0.01f * r, -1.0f - 0.001f * ((r + col) % 13));
      c.normals.emplace_back(0, 0, 1);
      c.colors.emplace_back(r % 256, col % 256, (r + col) % 256);
      c.intensity.push_back(0.5f * static_cast<float>(col % 9));
    }
  }
  c.grid = g;
  c.sensor.origin = Eigen::Vector3d(0, 0, 0);
  c.sensor.view_direction = Eigen::Vector3d(0, 0, 1);
  for (PlyFormat format : {PlyFormat::kAscii, PlyFormat::kBinaryLittleEndian, PlyFormat::kBinaryBigEndian}) {
    const std::string path = dir + "/c" + std::to_string(static_cast<int>(format)) + ".ply";
    write_point_cloud(path, c, format);
    const PointCloud streamed = read_point_cloud(path);
    expect_same(c, streamed);
    expect_same(cloud_from_ply(read_ply(path), path, Eigen::Vector3d::Zero()), streamed);
  }
}

TEST(ScanIo, WriteRejectsInconsistentCloud) {
  const std::string dir = test::scratch_dir("scan_io_bad_cloud");
  PointCloud c = full_cloud();
  c.normals.pop_back();
  expect_error([&] { write_point_cloud(dir + "/c.ply", c); }, dir + "/c.ply",
               "normals has 3 entries for 4 points");
  c = full_cloud();
  c.grid->index[0] = 9;
  expect_error([&] { write_point_cloud(dir + "/c.pcd", c); }, dir + "/c.pcd", "refers to point 9");
  EXPECT_FALSE(file_exists(dir + "/c.ply"));
}

TEST(ScanIo, FormatByExtension) {
  EXPECT_TRUE(is_point_cloud_file("a/b/scan.ply"));
  EXPECT_TRUE(is_point_cloud_file("SCAN.PLY"));
  EXPECT_TRUE(is_point_cloud_file("x.Xyz"));
  EXPECT_TRUE(is_point_cloud_file("x.pcd"));
  EXPECT_FALSE(is_point_cloud_file("ply"));
  EXPECT_FALSE(is_point_cloud_file("x.ply.bak"));
  // Every new reader's extension, and the point formats a scan folder takes by default.
  for (const char* f : {"k.bin", "l.LAS", "s.ptx", "t.pts"}) {
    EXPECT_TRUE(is_point_cloud_file(f)) << f;
    EXPECT_TRUE(is_point_format_file(f)) << f;
  }
  for (const char* f : {"m.obj", "m.STL"}) {
    EXPECT_TRUE(is_point_cloud_file(f)) << f;
    EXPECT_FALSE(is_point_format_file(f)) << f;  // a folder's reference meshes are not scans by default
  }
  EXPECT_TRUE(is_point_format_file("a.ply"));
  EXPECT_FALSE(is_point_cloud_file("c.laz"));
  EXPECT_FALSE(is_point_cloud_file("x.off"));
  const std::string dir = test::scratch_dir("scan_io_ext");
  write_file(dir + "/x.off", "OFF\n");
  expect_read_error(dir + "/x.off", "unsupported point cloud format '.off' (expected .ply, .xyz, .pcd, .bin");
}

TEST(ScanIo, PlyScalarIntensityAndPriority) {
  const std::string dir = test::scratch_dir("scan_io_scalar_intensity");
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\n";
  write_file(dir + "/cc.ply", header + "property float scalar_intensity\nend_header\n0 0 0 70\n1 2 3 187\n");
  const PointCloud c = read_point_cloud(dir + "/cc.ply");
  EXPECT_EQ(c.intensity, (std::vector<float>{70.0f, 187.0f}));
  // intensity, then scalar_intensity, then confidence.
  write_file(dir + "/both.ply", header +
                                    "property float confidence\nproperty float scalar_intensity\n"
                                    "property float intensity\nend_header\n0 0 0 1 2 3\n1 2 3 4 5 6\n");
  EXPECT_EQ(read_point_cloud(dir + "/both.ply").intensity, (std::vector<float>{3.0f, 6.0f}));
  write_file(dir + "/two.ply", header +
                                   "property float confidence\nproperty float scalar_intensity\nend_header\n"
                                   "0 0 0 1 2\n1 2 3 4 5\n");
  EXPECT_EQ(read_point_cloud(dir + "/two.ply").intensity, (std::vector<float>{2.0f, 5.0f}));
  // Written back (as a preprocess output is), the intensity is kept under its standard name.
  write_point_cloud(dir + "/out.ply", c);
  const PlyData out = read_ply(dir + "/out.ply");
  ASSERT_NE(out.find("vertex"), nullptr);
  EXPECT_NE(out.find("vertex")->find("intensity"), nullptr);
  EXPECT_EQ(read_point_cloud(dir + "/out.ply").intensity, c.intensity);
}

// --- KITTI .bin -------------------------------------------------------------------------------

TEST(ScanIoKitti, RecordsAndSensorAtOrigin) {
  const std::string dir = test::scratch_dir("scan_io_kitti");
  const float records[3][4] = {{1.5f, -2.25f, 0.125f, 0.5f}, {0, 0, 0, 0}, {-40.0f, 12.0f, -1.75f, 0.99f}};
  write_file(dir + "/000000.bin", std::string(reinterpret_cast<const char*>(records), sizeof(records)));
  const PointCloud c = read_point_cloud(dir + "/000000.bin");
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.points[0], Eigen::Vector3f(1.5f, -2.25f, 0.125f));
  EXPECT_EQ(c.points[1], Eigen::Vector3f(0, 0, 0));  // a no-return is kept for preprocess to count
  EXPECT_EQ(c.points[2], Eigen::Vector3f(-40.0f, 12.0f, -1.75f));
  EXPECT_EQ(c.intensity, (std::vector<float>{0.5f, 0.0f, 0.99f}));
  ASSERT_TRUE(c.sensor.origin.has_value());
  EXPECT_EQ(*c.sensor.origin, Eigen::Vector3d::Zero());
  EXPECT_FALSE(c.grid.has_value());
  write_file(dir + "/empty.bin", "");
  EXPECT_EQ(read_point_cloud(dir + "/empty.bin").size(), 0u);
  write_file(dir + "/odd.bin", std::string(reinterpret_cast<const char*>(records), 47));
  expect_read_error(dir + "/odd.bin", "size 47 bytes is not a multiple of 16");
  expect_read_error(dir + "/missing.bin", "missing.bin");
}

// --- Real data ---------------------------------------------------------------------------------

TEST(ScanIoLidarPair, SourceLoadsWithIntensity) {
  const std::string data = test::datasets_dir();
  const std::string path = data + "/lidar-pair/source.ply";
  if (data.empty() || !file_exists(path)) GTEST_SKIP() << "lidar-pair data not found";
  const PointCloud c = read_point_cloud(path);
  EXPECT_EQ(c.size(), 69792u);
  ASSERT_EQ(c.intensity.size(), 69792u);
  // Values measured with an independent reader of the same file: 5,107 no-returns at exactly
  // (0,0,0), intensity 0..187, the first three 70, 18, 71.
  EXPECT_EQ(std::count(c.points.begin(), c.points.end(), Eigen::Vector3f::Zero()), 5107);
  EXPECT_EQ(*std::min_element(c.intensity.begin(), c.intensity.end()), 0.0f);
  EXPECT_EQ(*std::max_element(c.intensity.begin(), c.intensity.end()), 187.0f);
  EXPECT_EQ(c.intensity[0], 70.0f);
  EXPECT_EQ(c.intensity[1], 18.0f);
  EXPECT_EQ(c.intensity[2], 71.0f);
}

// --- XYZ ------------------------------------------------------------------------------------

TEST(ScanIoXyz, ReadsCommentsBlankLinesAndNormals) {
  const std::string dir = test::scratch_dir("scan_io_xyz");
  write_file(dir + "/a.xyz",
             "# exported points\n\n1 2 3\n  -0.5\t0.25 1e-3  # trailing comment\r\n\n4 5 6\n");
  const PointCloud a = read_point_cloud(dir + "/a.xyz");
  ASSERT_EQ(a.size(), 3u);
  EXPECT_EQ(a.points[1], Eigen::Vector3f(-0.5f, 0.25f, 1e-3f));
  EXPECT_FALSE(a.has_normals());
  write_file(dir + "/b.xyz", "1 2 3 0 0 1\n4 5 6 0 1 0\n");
  const PointCloud b = read_point_cloud(dir + "/b.xyz");
  ASSERT_TRUE(b.has_normals());
  EXPECT_EQ(b.normals[1], Eigen::Vector3f(0, 1, 0));
  write_file(dir + "/c.xyz", "");
  EXPECT_TRUE(read_point_cloud(dir + "/c.xyz").empty());
}

TEST(ScanIoXyz, MalformedLinesGiveTheLineNumber) {
  const std::string dir = test::scratch_dir("scan_io_xyz_bad");
  write_file(dir + "/a.xyz", "1 2 3\n# c\n4 5\n");
  expect_read_error(dir + "/a.xyz", "expected 3 (x y z) or 6", 3);
  write_file(dir + "/b.xyz", "1 2 3\n4 five 6\n");
  expect_read_error(dir + "/b.xyz", "bad number 'five'", 2);
  write_file(dir + "/c.xyz", "1 2 3\n\n1 2 3 0 0 1\n");
  expect_read_error(dir + "/c.xyz", "found 6 numbers, but line 1 has 3", 3);
  expect_read_error(dir + "/missing.xyz", "no such file");
}

// Georeferenced coordinates through every text and binary reader with an offset: the offset comes
// off in double, before the rounding to float, so the local values keep their digits.
TEST(ScanIoOffset, EveryReaderSubtractsTheOffsetBeforeRounding) {
  const std::string dir = test::scratch_dir("scan_io_offset");
  const Eigen::Vector3d offset(558300, 5210000, 0);
  // Local values (what the offset leaves) exactly representable in float, so the answer is exact.
  const std::vector<Eigen::Vector3d> local = {{12.21875, -3.125, 300.125}, {-7.03125, 0.375, 299.75}};
  std::string xyz, pts, obj;
  for (const auto& l : local) {
    const Eigen::Vector3d g = l + offset;
    char line[128];
    std::snprintf(line, sizeof line, "%.17g %.17g %.17g", g.x(), g.y(), g.z());
    xyz += std::string(line) + "\n";
    pts += std::string(line) + " 7\n";
    obj += "v " + std::string(line) + "\n";
  }
  xyz += "0 0 0\n";  // a no-return: stays at (0, 0, 0), not moved to -offset
  write_file(dir + "/a.xyz", xyz);
  write_file(dir + "/a.pts", pts);
  write_file(dir + "/a.obj", obj + "f 1 2 1\n");
  PlyData ply;
  PlyElement vertex{"vertex", local.size(), {}};
  for (int k = 0; k < 3; ++k) {
    PlyProperty p;
    p.name = std::string(1, "xyz"[k]);
    p.type = PlyType::kFloat64;
    for (const auto& l : local) p.values.push_back(l[k] + offset[k]);
    vertex.properties.push_back(p);
  }
  ply.elements.push_back(vertex);
  ply.obj_info.push_back("sensor_origin 558310 5210001 302");
  write_ply(dir + "/a.ply", ply, PlyFormat::kBinaryLittleEndian);

  for (const char* name : {"a.xyz", "a.pts", "a.obj", "a.ply"}) {
    const PointCloud c = read_point_cloud(dir + "/" + name, offset);
    ASSERT_GE(c.size(), local.size()) << name;
    for (size_t i = 0; i < local.size(); ++i)
      EXPECT_EQ(c.points[i], local[i].cast<float>()) << name << " point " << i;
    // Without the offset a float steps by 0.0625 in x and 0.5 in y there: the local digits are gone.
    const PointCloud plain = read_point_cloud(dir + "/" + name);
    EXPECT_NE(plain.points[0].cast<double>() - offset, local[0]) << name;
  }
  EXPECT_EQ(read_point_cloud(dir + "/a.xyz", offset).points[2], Eigen::Vector3f::Zero());
  EXPECT_EQ(*read_point_cloud(dir + "/a.ply", offset).sensor.origin, Eigen::Vector3d(10, 1, 302));
  // A zero offset reads what the plain reader reads, bit for bit.
  EXPECT_EQ(read_point_cloud(dir + "/a.xyz", Eigen::Vector3d::Zero()).points,
            read_point_cloud(dir + "/a.xyz").points);
}

TEST(ScanIo, PlyKeepsTheSensorProjectionAndMovesItWithTheOffset) {
  const std::string dir = test::scratch_dir("scan_io_projection");
  PointCloud c = full_cloud();
  SensorProjection proj;
  proj.rows = 3;
  proj.cols = 4;
  proj.cells = 12;
  proj.rms_pixels = 0.125;
  // A pinhole looking along -z: u = 2 - 10 x / z, v = 1 + 10 y / z.
  proj.rational << 10, 0, -2, 0, 0, 0, -1, 0, 0, -10, -1, 0, 0, 0, -1, 0;
  c.projection = proj;
  write_point_cloud(dir + "/c.ply", c);
  const PointCloud r = read_point_cloud(dir + "/c.ply");
  ASSERT_TRUE(r.projection);
  EXPECT_EQ(r.projection->rational, proj.rational);
  EXPECT_EQ(r.projection->cells, 12u);
  const Eigen::Vector3d p(0.05, -0.02, -1);
  EXPECT_TRUE(proj.project(p)->isApprox(Eigen::Vector2d(2.5, 1.2)));
  // Read with an offset, the same point in local coordinates keeps its pixel.
  const Eigen::Vector3d offset(1000, -20, 3);
  const PointCloud moved = read_point_cloud(dir + "/c.ply", offset);
  EXPECT_LT((*moved.projection->project(p - offset) - *proj.project(p)).norm(), 1e-9);
}

TEST(ScanIoXyz, RoundTrip) {
  const std::string dir = test::scratch_dir("scan_io_xyz_rt");
  PointCloud c = full_cloud();
  write_point_cloud(dir + "/c.xyz", c);
  const PointCloud r = read_point_cloud(dir + "/c.xyz");
  EXPECT_EQ(r.points, c.points);
  EXPECT_EQ(r.normals, c.normals);
  EXPECT_EQ(read_text_file(dir + "/c.xyz").substr(0, 26), "0.1 -2.5 3e-08 0 0 1\n1 2 3");
}

// --- PCD ------------------------------------------------------------------------------------

template <typename T>
void put(std::string* s, T v) {
  s->append(reinterpret_cast<const char*>(&v), sizeof(T));
}

TEST(ScanIoPcd, AsciiWithColourAndIntensity) {
  const std::string dir = test::scratch_dir("scan_io_pcd_ascii");
  // rgb as PCL prints it (the packed integer) and as the float whose bits hold it.
  float packed_float = 0;
  const uint32_t bits = 0x00102030;
  std::memcpy(&packed_float, &bits, 4);
  char fbuf[64];
  std::snprintf(fbuf, sizeof(fbuf), "%.9g", packed_float);
  write_file(dir + "/a.pcd",
             std::string("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n") +
                 "FIELDS x y z rgb intensity\nSIZE 4 4 4 4 4\nTYPE F F F F F\nCOUNT 1 1 1 1 1\n"
                 "WIDTH 2\nHEIGHT 1\nVIEWPOINT 1 2 3 1 0 0 0\nPOINTS 2\nDATA ascii\n"
                 "0.5 -1 2 16711680 0.25\n" +
                 "1 2 3 " + fbuf + " 7\n");
  const PointCloud c = read_point_cloud(dir + "/a.pcd");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.points[0], Eigen::Vector3f(0.5f, -1, 2));
  ASSERT_EQ(c.colors.size(), 2u);
  EXPECT_EQ(c.colors[0], (Eigen::Matrix<uint8_t, 3, 1>(255, 0, 0)));
  EXPECT_EQ(c.colors[1], (Eigen::Matrix<uint8_t, 3, 1>(0x10, 0x20, 0x30)));
  EXPECT_EQ(c.intensity, (std::vector<float>{0.25f, 7.0f}));
  ASSERT_TRUE(c.sensor.origin.has_value());
  EXPECT_EQ(*c.sensor.origin, Eigen::Vector3d(1, 2, 3));
  EXPECT_FALSE(c.grid.has_value());
}

TEST(ScanIoPcd, BinaryHandMadeWithSizesAndPadding) {
  const std::string dir = test::scratch_dir("scan_io_pcd_bin");
  // x y z as doubles, a 2-float field we do not use, normals as floats, intensity as ushort.
  std::string data;
  const double xyz[2][3] = {{0.1, 0.2, 0.3}, {-1, -2, -3}};
  for (int i = 0; i < 2; ++i) {
    for (double v : xyz[i]) put(&data, v);
    put(&data, 9.0f);
    put(&data, 9.0f);
    put(&data, 0.0f);
    put(&data, 0.0f);
    put(&data, 1.0f);
    put(&data, static_cast<uint16_t>(1000 + i));
  }
  const std::string header =
      "VERSION .7\nFIELDS x y z extra normal_x normal_y normal_z intensity\nSIZE 8 8 8 4 4 4 4 2\n"
      "TYPE F F F F F F F U\nCOUNT 1 1 1 2 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n";
  write_file(dir + "/b.pcd", header + data);
  const PointCloud c = read_point_cloud(dir + "/b.pcd");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.points[0], Eigen::Vector3f(0.1f, 0.2f, 0.3f));
  EXPECT_EQ(c.points[1], Eigen::Vector3f(-1, -2, -3));
  ASSERT_TRUE(c.has_normals());
  EXPECT_EQ(c.normals[1], Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(c.intensity, (std::vector<float>{1000, 1001}));
  EXPECT_FALSE(c.sensor.origin.has_value());

  write_file(dir + "/short.pcd", header + data.substr(0, data.size() - 1));
  expect_read_error(dir + "/short.pcd", "truncated PCD data: 1 of 2 points");
  write_file(dir + "/long.pcd", header + data + "x");
  expect_read_error(dir + "/long.pcd", "data after the last PCD point");
}

TEST(ScanIoPcd, OrganisedNanCellsAreEmptyGridCells) {
  const std::string dir = test::scratch_dir("scan_io_pcd_org");
  write_file(dir + "/o.pcd",
             "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 2\n"
             "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 6\nDATA ascii\n"
             "1 1 1\nnan nan nan\n2 2 2\n3 3 3\n4 4 4\nnan nan nan\n");
  const PointCloud c = read_point_cloud(dir + "/o.pcd");
  ASSERT_EQ(c.size(), 4u);
  EXPECT_EQ(c.points[3], Eigen::Vector3f(4, 4, 4));
  ASSERT_TRUE(c.grid.has_value());
  EXPECT_EQ(c.grid->rows, 2);
  EXPECT_EQ(c.grid->cols, 3);
  EXPECT_EQ(c.grid->index, (std::vector<int32_t>{0, -1, 1, 2, 3, -1}));
}

TEST(ScanIoPcd, Errors) {
  const std::string dir = test::scratch_dir("scan_io_pcd_err");
  const std::string head =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n";
  write_file(dir + "/c.pcd", head + "DATA binary_compressed\n");
  expect_read_error(dir + "/c.pcd", "binary_compressed is unsupported", 9);
  write_file(dir + "/a.pcd", head + "DATA ascii\n1 2 3\n");
  expect_read_error(dir + "/a.pcd", "truncated PCD data: 1 of 2 points");
  write_file(dir + "/b.pcd", head + "DATA ascii\n1 2 3\n4 5\n");
  expect_read_error(dir + "/b.pcd", "expected 3 values, found 2", 11);
  write_file(dir + "/d.pcd", head + "DATA ascii\n1 2 3\n4 5 6\n7 8 9\n");
  expect_read_error(dir + "/d.pcd", "data after the last PCD point", 12);
  write_file(dir + "/e.pcd",
             "VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2\n");
  expect_read_error(dir + "/e.pcd", "no x, y and z fields");
  write_file(dir + "/f.pcd",
             "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2 3\n");
  expect_read_error(dir + "/f.pcd", "unsupported TYPE F SIZE 3");
  write_file(dir + "/g.pcd", "hello world\n");
  expect_read_error(dir + "/g.pcd", "not a PCD file", 1);
  write_file(dir + "/h.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\n");
  expect_read_error(dir + "/h.pcd", "no DATA line");
}

// Counts whose products wrap around size_t, or that the data cannot hold, must
// be refused before anything is read or allocated (the inputs are also in the fuzz corpus).
TEST(ScanIoPcd, CorruptCountsAreRefusedBeforeReadingOrAllocating) {
  const std::string dir = test::scratch_dir("scan_io_pcd_counts");
  const std::string fields = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";
  // 2^62 points of 12 bytes: the byte count wraps to 0, which matched the empty data.
  write_file(dir + "/wrap.pcd", fields + "WIDTH 4611686018427387904\nHEIGHT 1\nDATA binary\n");
  expect_read_error(dir + "/wrap.pcd", "truncated PCD data: 0 of 4611686018427387904 points");
  // 2^32 x 2^32 wraps to 0 points.
  write_file(dir + "/dims.pcd", fields + "WIDTH 4294967296\nHEIGHT 4294967296\nDATA ascii\n");
  expect_read_error(dir + "/dims.pcd", "WIDTH x HEIGHT = 4294967296 x 4294967296 is too large");
  // An organised header of 10^10 cells with one point line: the grid is not allocated up front.
  write_file(dir + "/grid.pcd", fields + "WIDTH 100000\nHEIGHT 100000\nDATA ascii\n1 2 3\n");
  expect_read_error(dir + "/grid.pcd", "truncated PCD data: 1 of 10000000000 points");
  // A grid dimension beyond int32 cannot be a RangeGrid.
  write_file(dir + "/tall.pcd", fields + "WIDTH 0\nHEIGHT 5000000000\nDATA ascii\n");
  expect_read_error(dir + "/tall.pcd", "too large for a range grid");
}

TEST(ScanIoPcd, BinaryRoundTripUnorganisedAndOrganised) {
  const std::string dir = test::scratch_dir("scan_io_pcd_rt");
  PointCloud c = full_cloud();
  c.sensor.view_direction.reset();  // PCD keeps the origin only
  // The grid lists the points in order, so the organised file reads back to the same cloud.
  write_point_cloud(dir + "/o.pcd", c);
  const std::string bytes = read_text_file(dir + "/o.pcd");
  EXPECT_NE(bytes.find("WIDTH 3\nHEIGHT 2\n"), std::string::npos);
  EXPECT_NE(bytes.find("DATA binary\n"), std::string::npos);
  expect_same(c, read_point_cloud(dir + "/o.pcd"));

  c.grid.reset();
  write_point_cloud(dir + "/u.pcd", c);
  EXPECT_NE(read_text_file(dir + "/u.pcd").find("WIDTH 4\nHEIGHT 1\n"), std::string::npos);
  expect_same(c, read_point_cloud(dir + "/u.pcd"));
}

// --- real data ------------------------------------------------------------------------------

TEST(ScanIoBunny, Bun000PointsAndGrid) {
  const std::string bunny = test::bunny_dir();
  if (bunny.empty()) GTEST_SKIP() << "Stanford bunny data not found";
  const PointCloud c = read_point_cloud(bunny + "/bun000.ply");
  EXPECT_EQ(c.size(), 40256u);
  ASSERT_TRUE(c.grid.has_value());
  EXPECT_EQ(c.grid->rows, 400);
  EXPECT_EQ(c.grid->cols, 512);
  std::vector<int> hits(c.size(), 0);
  size_t filled = 0;
  for (const int32_t i : c.grid->index) {
    if (i < 0) continue;
    ++filled;
    ++hits[static_cast<size_t>(i)];
  }
  EXPECT_EQ(filled, 40256u);
  EXPECT_EQ(std::count(hits.begin(), hits.end(), 1), 40256);  // every point sits in exactly one cell

  // A range-grid scan round-trips through our binary PLY.
  const std::string dir = test::scratch_dir("scan_io_bunny");
  write_point_cloud(dir + "/bun000.ply", c);
  expect_same(c, read_point_cloud(dir + "/bun000.ply"));
}

}  // namespace
}  // namespace s2m
