// Tests of the PTX and PTS readers: a hand-made 2 x 3 PTX scan with a no-return and a rotated,
// translated registration (coordinates, grid cells and scanner origin worked out by hand), PTS
// with 4 and 7 columns and counted blocks, and malformed files refused with file and line.
#include "pipeline/core/ptx.h"

#include <gtest/gtest.h>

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

// 3 columns x 2 rows. The transform turns the scanner frame 90 degrees about z (local x -> y,
// local y -> -x) and moves it to (10, 20, 30): p' = (x, y, z) * M = (-y + 10, x + 20, z + 30).
const char* const kHeader =
    "3\n"
    "2\n"
    "10 20 30\n"
    "0 1 0\n"
    "-1 0 0\n"
    "0 0 1\n"
    "0 1 0 0\n"
    "-1 0 0 0\n"
    "0 0 1 0\n"
    "10 20 30 1\n";

// Column by column: (col 0: rows 0, 1), (col 1: rows 0, 1), (col 2: rows 0, 1).
const char* const kPoints =
    "1 2 3 0.5\n"
    "0 0 0 0.5\n"
    "4 0 0 0.25\n"
    "0 5 0 0.75\n"
    "0 0 6 1\n"
    "-1 -1 -1 0.125\n";

TEST(Ptx, GridTransformNoReturnAndOrigin) {
  const std::string dir = test::scratch_dir("ptx_grid");
  const std::string path = dir + "/scan.ptx";
  write_file(path, std::string(kHeader) + kPoints);
  const PointCloud c = read_point_cloud(path);
  ASSERT_EQ(c.size(), 6u);
  const Eigen::Vector3f expected[6] = {{8, 21, 33}, {0, 0, 0},    {10, 24, 30},
                                       {5, 20, 30}, {10, 20, 36}, {11, 19, 29}};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(c.points[i], expected[i]) << i;
  const float intensity[6] = {0.5f, 0.5f, 0.25f, 0.75f, 1.0f, 0.125f};
  ASSERT_EQ(c.intensity.size(), 6u);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(c.intensity[i], intensity[i]) << i;
  EXPECT_TRUE(c.colors.empty());
  ASSERT_TRUE(c.grid.has_value());
  EXPECT_EQ(c.grid->rows, 2);
  EXPECT_EQ(c.grid->cols, 3);
  EXPECT_EQ(c.grid->at(0, 0), 0);
  EXPECT_EQ(c.grid->at(1, 0), 1);  // the no-return keeps its cell
  EXPECT_EQ(c.grid->at(0, 1), 2);
  EXPECT_EQ(c.grid->at(1, 1), 3);
  EXPECT_EQ(c.grid->at(0, 2), 4);
  EXPECT_EQ(c.grid->at(1, 2), 5);
  ASSERT_TRUE(c.sensor.origin.has_value());
  EXPECT_EQ(*c.sensor.origin, Eigen::Vector3d(10, 20, 30));
}

TEST(Ptx, OffsetComesOffTheRegisteredPointsAndTheOriginButNotTheNoReturn) {
  const std::string dir = test::scratch_dir("ptx_offset");
  const std::string path = dir + "/scan.ptx";
  write_file(path, std::string(kHeader) + kPoints);
  const PointCloud c = read_point_cloud(path, Eigen::Vector3d(10, 20, 0));
  ASSERT_EQ(c.size(), 6u);
  EXPECT_EQ(c.points[0], Eigen::Vector3f(-2, 1, 33));  // (8, 21, 33) - (10, 20, 0)
  EXPECT_EQ(c.points[1], Eigen::Vector3f(0, 0, 0));    // the no-return stays where preprocess drops it
  EXPECT_EQ(c.points[5], Eigen::Vector3f(1, -1, 29));
  EXPECT_EQ(*c.sensor.origin, Eigen::Vector3d(0, 0, 30));
}

TEST(Ptx, ColoursIntegerAndFraction) {
  const std::string dir = test::scratch_dir("ptx_rgb");
  const std::string ints = dir + "/ints.ptx";
  write_file(ints, std::string(kHeader) +
                       "1 2 3 0.5 255 0 7\n0 0 0 0.5 0 0 0\n4 0 0 0.25 1 1 1\n"
                       "0 5 0 0.75 10 20 30\n0 0 6 1 0 0 0\n-1 -1 -1 0.125 200 100 50\n");
  const PointCloud a = read_point_cloud(ints);
  ASSERT_EQ(a.colors.size(), 6u);
  EXPECT_EQ(a.colors[0], (Eigen::Matrix<uint8_t, 3, 1>(255, 0, 7)));
  EXPECT_EQ(a.colors[2], (Eigen::Matrix<uint8_t, 3, 1>(1, 1, 1)));
  EXPECT_EQ(a.colors[5], (Eigen::Matrix<uint8_t, 3, 1>(200, 100, 50)));
  const std::string fractions = dir + "/fractions.ptx";
  write_file(fractions, std::string(kHeader) +
                            "1 2 3 0.5 1 0 0.5\n0 0 0 0.5 0 0 0\n4 0 0 0.25 1 1 1\n"
                            "0 5 0 0.75 0.2 0.4 0.6\n0 0 6 1 0 0 0\n-1 -1 -1 0.125 1 1 1\n");
  const PointCloud b = read_point_cloud(fractions);
  ASSERT_EQ(b.colors.size(), 6u);
  EXPECT_EQ(b.colors[0], (Eigen::Matrix<uint8_t, 3, 1>(255, 0, 128)));
  EXPECT_EQ(b.colors[2], (Eigen::Matrix<uint8_t, 3, 1>(255, 255, 255)));
  EXPECT_EQ(b.colors[3], (Eigen::Matrix<uint8_t, 3, 1>(51, 102, 153)));
}

TEST(Ptx, Errors) {
  const std::string dir = test::scratch_dir("ptx_bad");
  auto file = [&](const std::string& name, const std::string& text) {
    const std::string path = dir + "/" + name + ".ptx";
    write_file(path, text);
    return path;
  };
  const std::string h = kHeader, p = kPoints;
  expect_error(file("two", h + p + h + p), "holds 2 scans; split it");
  expect_error(file("short", h + p.substr(0, p.find("-1 -1"))), "truncated PTX data: 5 of 6 point lines");
  expect_error(file("number", h + "1 2 x 0.5\n" + p), "bad number 'x'", 11);
  expect_error(file("columns", h + "1 2 3 0.5 1\n" + p), "expected 4 (x y z intensity) or 7", 11);
  expect_error(file("mixed", h + "1 2 3 0.5\n0 0 0 0.5 1 2 3\n"), "but line 11 has 4", 12);
  expect_error(file("cols", "three\n2\n"), "expected the number of columns", 1);
  expect_error(file("huge", "100000\n100000\n"), "rows is too large", 2);
  expect_error(file("axis", "3\n2\n10 20 30\n0 1\n"), "expected 3 numbers for the scanner X axis", 4);
  // A column-vector matrix (translation in the last column) must not be applied as a row-vector one.
  expect_error(
      file("transposed", "3\n2\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 0 0 10\n0 1 0 20\n0 0 1 30\n0 0 0 1\n" + p),
      "transform row 1 must end in 0", 7);
  expect_error(file("header", "3\n2\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 0 0 0\n"), "expected transform row 2");
  expect_error(file("colour", h + "1 2 3 0.5 256 0 0\n"), "colour value outside 0..255", 11);
  expect_error(file("extra", h + p + "1 1 1 0.5\n"), "more point lines than the header's 3 columns x 2 rows",
               17);
  expect_error(file("empty", ""), "empty file");
  expect_error(file("blank", "\n\n"), "no PTX header");
}

// Every prefix of a valid file is read or refused with IoError; never a crash or a hang.
TEST(Ptx, PrefixesNeverCrash) {
  const std::string dir = test::scratch_dir("ptx_prefix");
  const std::string good = std::string(kHeader) + kPoints;
  const std::string path = dir + "/p.ptx";
  for (size_t n = 0; n <= good.size(); ++n) {
    write_file(path, good.substr(0, n));
    try {
      EXPECT_EQ(read_ptx(path).size(), 6u);
    } catch (const IoError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    }
  }
  std::mt19937 rng(3);
  for (int t = 0; t < 500; ++t) {
    std::string bytes = good;
    bytes[rng() % bytes.size()] = "0123456789 .-\nx"[rng() % 15];
    write_file(path, bytes);
    try {
      read_ptx(path);
    } catch (const IoError&) {
    }
  }
}

TEST(Pts, FourColumnsWithCountKeepIntensityAsRead) {
  const std::string dir = test::scratch_dir("pts_4");
  const std::string path = dir + "/a.pts";
  write_file(path, "3\r\n1 2 3 -2048\r\n4.5 5 6 2047\r\n\r\n-7 8 9e1 0\r\n");
  const PointCloud c = read_point_cloud(path);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.points[1], Eigen::Vector3f(4.5f, 5, 6));
  EXPECT_EQ(c.points[2], Eigen::Vector3f(-7, 8, 90));
  ASSERT_EQ(c.intensity.size(), 3u);
  EXPECT_EQ(c.intensity[0], -2048.0f);
  EXPECT_EQ(c.intensity[1], 2047.0f);
  EXPECT_TRUE(c.colors.empty());
  EXPECT_FALSE(c.grid.has_value());
  EXPECT_FALSE(c.sensor.origin.has_value());
}

TEST(Pts, SevenColumnsWithoutCountAndCountedBlocks) {
  const std::string dir = test::scratch_dir("pts_7");
  const std::string seven = dir + "/b.pts";
  write_file(seven, "0 0 0 -5 255 128 0\n1 1 1 12 0 64 255\n");
  const PointCloud a = read_point_cloud(seven);
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(a.intensity[0], -5.0f);
  EXPECT_EQ(a.intensity[1], 12.0f);
  ASSERT_EQ(a.colors.size(), 2u);
  EXPECT_EQ(a.colors[0], (Eigen::Matrix<uint8_t, 3, 1>(255, 128, 0)));
  EXPECT_EQ(a.colors[1], (Eigen::Matrix<uint8_t, 3, 1>(0, 64, 255)));
  const std::string six = dir + "/c.pts";
  write_file(six, "1\n1 2 3 10 20 30\n2\n4 5 6 40 50 60\n7 8 9 70 80 90\n");
  const PointCloud b = read_point_cloud(six);
  ASSERT_EQ(b.size(), 3u);
  EXPECT_TRUE(b.intensity.empty());
  EXPECT_EQ(b.points[2], Eigen::Vector3f(7, 8, 9));
  EXPECT_EQ(b.colors[2], (Eigen::Matrix<uint8_t, 3, 1>(70, 80, 90)));
  const std::string three = dir + "/d.pts";
  write_file(three, "1 2 3\n4 5 6\n");
  EXPECT_EQ(read_point_cloud(three).size(), 2u);
}

TEST(Pts, Errors) {
  const std::string dir = test::scratch_dir("pts_bad");
  auto file = [&](const std::string& name, const std::string& text) {
    const std::string path = dir + "/" + name + ".pts";
    write_file(path, text);
    return path;
  };
  expect_error(file("short", "3\n1 2 3 0\n4 5 6 0\n"), "line 1 announced 3 points, the file holds 2");
  expect_error(file("beyond", "1\n1 2 3 0\n4 5 6 0\n"), "point line beyond the count on line 1", 3);
  expect_error(file("early", "2\n1 2 3 0\n5\n"), "line 1 announced 2 points and only 1 came", 3);
  expect_error(file("mixed", "1 2 3 0\n1 2 3\n"), "found 3 numbers, but line 1 has 4", 2);
  expect_error(file("five", "1 2 3 4 5\n"), "found 5", 1);
  expect_error(file("number", "1 2 3 0\n1 2 y 0\n"), "bad number 'y'", 2);
  expect_error(file("count", "abc\n"), "expected a point count", 1);
  expect_error(file("fit", "99999999999\n1 2 3\n"), "announced 99999999999 points, the file holds 1");
  expect_error(file("colour", "1 2 3 0 1 2 -3\n"), "colour value outside 0..255", 1);
  expect_error(file("late", "1 2 3\n1\n"), "count line after points that had none", 2);
}

}  // namespace
}  // namespace s2m
