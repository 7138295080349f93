// Tests of the LAS reader: hand-built LAS 1.2 (formats 1, 3) and 1.4 (formats 6, 7, 64-bit count)
// files with known coordinates, colours and intensities; LAZ refused; corrupt headers, truncated
// and garbage files refused with IoError naming the file.
#include "pipeline/core/las.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "pipeline/core/errors.h"
#include "pipeline/core/scan_io.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

template <typename T>
void put(std::string* s, size_t at, T v) {
  if (s->size() < at + sizeof(T)) s->resize(at + sizeof(T), '\0');
  std::memcpy(&(*s)[at], &v, sizeof(T));  // the test host is little-endian, as LAS is
}

struct LasPoint {
  int32_t x, y, z;
  uint16_t intensity;
  uint16_t rgb[3];
};

struct LasSpec {
  int minor = 2;
  int format = 1;
  size_t record_length = 28;
  size_t vlr_bytes = 0;  // bytes between the header and the points (stand-in for VLRs)
  double scale[3] = {0.01, 0.01, 0.01};
  double offset[3] = {0, 0, 0};
  int64_t legacy_count = -1;  // -1: the number of points
  uint64_t count64 = 0;       // 1.4 only
};

size_t header_size(int minor) { return minor <= 2 ? 227 : minor == 3 ? 235 : 375; }

int rgb_offset(int format) {
  switch (format) {
    case 2:
      return 20;
    case 3:
    case 5:
      return 28;
    case 7:
    case 8:
    case 10:
      return 30;
    default:
      return -1;
  }
}

std::string make_las(const LasSpec& spec, const std::vector<LasPoint>& points) {
  std::string s(header_size(spec.minor), '\0');
  std::memcpy(&s[0], "LASF", 4);
  s[24] = 1;
  s[25] = static_cast<char>(spec.minor);
  put<uint16_t>(&s, 94, static_cast<uint16_t>(header_size(spec.minor)));
  put<uint32_t>(&s, 96, static_cast<uint32_t>(header_size(spec.minor) + spec.vlr_bytes));
  s[104] = static_cast<char>(spec.format);
  put<uint16_t>(&s, 105, static_cast<uint16_t>(spec.record_length));
  put<uint32_t>(&s, 107, static_cast<uint32_t>(spec.legacy_count < 0 ? points.size() : spec.legacy_count));
  for (int k = 0; k < 3; ++k) {
    put<double>(&s, 131 + 8 * k, spec.scale[k]);
    put<double>(&s, 155 + 8 * k, spec.offset[k]);
  }
  if (spec.minor >= 4) put<uint64_t>(&s, 247, spec.count64);
  s.append(spec.vlr_bytes, 'V');
  for (const LasPoint& p : points) {
    std::string r(spec.record_length, '\x7f');  // filler in the fields the reader must not use
    put<int32_t>(&r, 0, p.x);
    put<int32_t>(&r, 4, p.y);
    put<int32_t>(&r, 8, p.z);
    put<uint16_t>(&r, 12, p.intensity);
    if (rgb_offset(spec.format) >= 0) {
      for (int k = 0; k < 3; ++k) put<uint16_t>(&r, rgb_offset(spec.format) + 2 * k, p.rgb[k]);
    }
    s += r;
  }
  return s;
}

void expect_io_error(const std::string& path, const std::string& what) {
  try {
    read_point_cloud(path);
    ADD_FAILURE() << "no error for " << path << " (expected: " << what << ")";
  } catch (const IoError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
  }
}

TEST(Las, Version12Format1ScaleOffsetAndVlrGap) {
  const std::string dir = test::scratch_dir("las_12_1");
  LasSpec spec;
  spec.vlr_bytes = 54;
  spec.scale[0] = 0.001;
  spec.scale[1] = 0.01;
  spec.scale[2] = 0.5;
  spec.offset[0] = 10;
  spec.offset[1] = -20;
  spec.offset[2] = 100;
  const std::string path = dir + "/a.las";
  write_file(path, make_las(spec, {{1500, 250, -4, 7, {}}, {-2500, 0, 3, 65535, {}}}));
  const PointCloud c = read_point_cloud(path);
  ASSERT_EQ(c.size(), 2u);
  // 1500 * 0.001 + 10 = 11.5, 250 * 0.01 - 20 = -17.5, -4 * 0.5 + 100 = 98.
  EXPECT_FLOAT_EQ(c.points[0].x(), 11.5f);
  EXPECT_FLOAT_EQ(c.points[0].y(), -17.5f);
  EXPECT_FLOAT_EQ(c.points[0].z(), 98.0f);
  EXPECT_FLOAT_EQ(c.points[1].x(), 7.5f);
  EXPECT_FLOAT_EQ(c.points[1].y(), -20.0f);
  EXPECT_FLOAT_EQ(c.points[1].z(), 101.5f);
  ASSERT_EQ(c.intensity.size(), 2u);
  EXPECT_EQ(c.intensity[0], 7.0f);
  EXPECT_EQ(c.intensity[1], 65535.0f);
  EXPECT_TRUE(c.colors.empty());
  EXPECT_FALSE(c.grid.has_value());
  EXPECT_FALSE(c.sensor.origin.has_value());
}

TEST(Las, CoordinateOffsetComesOffInDoubleBeforeTheRounding) {
  const std::string dir = test::scratch_dir("las_offset");
  LasSpec spec;
  spec.scale[0] = spec.scale[1] = spec.scale[2] = 0.001;
  spec.offset[0] = 558000;
  spec.offset[1] = 5210000;
  spec.offset[2] = 0;
  const std::string path = dir + "/utm.las";
  // 558312.218, 5210000.125, 300.5: in float the easting would round to 558312.1875.
  write_file(path, make_las(spec, {{312218, 125, 300500, 1, {}}}));
  const PointCloud local = read_point_cloud(path, Eigen::Vector3d(558300, 5210000, 0));
  ASSERT_EQ(local.size(), 1u);
  EXPECT_EQ(local.points[0], Eigen::Vector3f(12.218f, 0.125f, 300.5f));
  EXPECT_EQ(read_point_cloud(path).points[0].x(), 558312.1875f);
}

TEST(Las, Version12Format3SixteenBitColourAndExtraBytes) {
  const std::string dir = test::scratch_dir("las_12_3");
  LasSpec spec;
  spec.format = 3;
  spec.record_length = 38;  // 34 standard bytes + 4 extra bytes per point
  const std::string path = dir + "/b.las";
  write_file(path,
             make_las(spec, {{100, 200, 300, 1, {65535, 0, 32896}}, {-100, -200, -300, 2, {257, 514, 771}}}));
  const PointCloud c = read_point_cloud(path);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_FLOAT_EQ(c.points[1].z(), -3.0f);
  ASSERT_EQ(c.colors.size(), 2u);
  // 16-bit channels: round(v / 257).
  EXPECT_EQ(c.colors[0][0], 255);
  EXPECT_EQ(c.colors[0][1], 0);
  EXPECT_EQ(c.colors[0][2], 128);
  EXPECT_EQ(c.colors[1][0], 1);
  EXPECT_EQ(c.colors[1][1], 2);
  EXPECT_EQ(c.colors[1][2], 3);
}

TEST(Las, EightBitColoursAreKept) {
  const std::string dir = test::scratch_dir("las_8bit");
  LasSpec spec;
  spec.format = 2;
  spec.record_length = 26;
  const std::string path = dir + "/c.las";
  write_file(path, make_las(spec, {{0, 0, 0, 0, {255, 10, 0}}, {1, 1, 1, 0, {3, 200, 99}}}));
  const PointCloud c = read_point_cloud(path);
  ASSERT_EQ(c.colors.size(), 2u);
  EXPECT_EQ(c.colors[0][1], 10);
  EXPECT_EQ(c.colors[1][0], 3);
  EXPECT_EQ(c.colors[1][2], 99);
}

TEST(Las, Version14Format6SixtyFourBitCount) {
  const std::string dir = test::scratch_dir("las_14_6");
  LasSpec spec;
  spec.minor = 4;
  spec.format = 6;
  spec.record_length = 30;
  spec.legacy_count = 0;  // formats 6-10 leave the legacy count at 0
  spec.count64 = 3;
  spec.offset[0] = 1000;
  const std::string path = dir + "/d.las";
  write_file(path, make_las(spec, {{1, 2, 3, 11, {}}, {4, 5, 6, 12, {}}, {-7, -8, -9, 13, {}}}));
  const PointCloud c = read_point_cloud(path);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_FLOAT_EQ(c.points[0].x(), 1000.01f);
  EXPECT_FLOAT_EQ(c.points[2].y(), -0.08f);
  EXPECT_FLOAT_EQ(c.points[2].z(), -0.09f);
  EXPECT_EQ(c.intensity[2], 13.0f);
  EXPECT_TRUE(c.colors.empty());
}

TEST(Las, Version14Format7Colour) {
  const std::string dir = test::scratch_dir("las_14_7");
  LasSpec spec;
  spec.minor = 4;
  spec.format = 7;
  spec.record_length = 36;
  spec.legacy_count = 0;
  spec.count64 = 2;
  const std::string path = dir + "/e.las";
  write_file(path, make_las(spec, {{10, 20, 30, 500, {65535, 65535, 0}}, {0, 0, 0, 600, {0, 12850, 65535}}}));
  const PointCloud c = read_point_cloud(path);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_FLOAT_EQ(c.points[0].z(), 0.3f);
  EXPECT_EQ(c.intensity[1], 600.0f);
  ASSERT_EQ(c.colors.size(), 2u);
  EXPECT_EQ(c.colors[0][0], 255);
  EXPECT_EQ(c.colors[0][2], 0);
  EXPECT_EQ(c.colors[1][1], 50);  // 12850 / 257
  EXPECT_EQ(c.colors[1][2], 255);
}

TEST(Las, LazIsRefusedWithAHint) {
  const std::string dir = test::scratch_dir("las_laz");
  LasSpec spec;
  spec.format = 1 | 0x80;  // LASzip's compressed bit
  const std::string flagged = dir + "/f.las";
  write_file(flagged, make_las(spec, {{0, 0, 0, 0, {}}}));
  expect_io_error(flagged, "LAZ (compressed LAS) is not supported");
  expect_io_error(flagged, "laszip");
  const std::string laz = dir + "/g.laz";
  write_file(laz, "anything");
  expect_io_error(laz, "LAZ (compressed LAS) is not supported");
  EXPECT_FALSE(is_point_cloud_file(laz));
}

TEST(Las, CorruptHeadersAreIoErrors) {
  const std::string dir = test::scratch_dir("las_bad");
  const std::string good = make_las(LasSpec{}, {{1, 2, 3, 4, {}}, {5, 6, 7, 8, {}}});
  auto with = [&](const std::string& name, const std::function<void(std::string*)>& edit,
                  const std::string& what) {
    std::string bytes = good;
    edit(&bytes);
    const std::string path = dir + "/" + name + ".las";
    write_file(path, bytes);
    expect_io_error(path, what);
  };
  with(
      "signature", [](std::string* s) { (*s)[0] = 'X'; }, "no \"LASF\" signature");
  with(
      "short", [](std::string* s) { s->resize(100); }, "truncated LAS header");
  with(
      "version", [](std::string* s) { (*s)[24] = 2; }, "unsupported LAS version 2.2");
  with(
      "format", [](std::string* s) { (*s)[104] = 11; }, "unsupported LAS point data record format 11");
  with(
      "record", [](std::string* s) { put<uint16_t>(s, 105, 20); }, "record length 20 is below the 28 bytes");
  with(
      "count", [](std::string* s) { put<uint32_t>(s, 107, 4000000000u); }, "declares 4000000000 points");
  with(
      "cut", [](std::string* s) { s->pop_back(); }, "truncated LAS point data");
  with(
      "offset", [](std::string* s) { put<uint32_t>(s, 96, 1u << 30); }, "offset to point data");
  with(
      "below", [](std::string* s) { put<uint32_t>(s, 96, 100); }, "offset to point data 100");
  with(
      "scale", [](std::string* s) { put<double>(s, 139, 0.0); }, "bad LAS Y scale");
  with(
      "hsize", [](std::string* s) { put<uint16_t>(s, 94, 200); }, "header size 200");
  with(
      "hbig", [](std::string* s) { put<uint16_t>(s, 94, 60000); }, "truncated LAS header");
  LasSpec v14;
  v14.minor = 4;
  v14.format = 6;
  v14.record_length = 30;
  v14.count64 = uint64_t{1} << 62;  // would be an exabyte allocation if trusted
  const std::string huge = dir + "/huge.las";
  write_file(huge, make_las(v14, {{0, 0, 0, 0, {}}}));
  expect_io_error(huge, "truncated LAS point data");
}

// Every prefix and a thousand single-byte corruptions of a valid file: each is read or refused
// with IoError, never a crash or another exception.
TEST(Las, PrefixesAndCorruptionsNeverCrash) {
  const std::string dir = test::scratch_dir("las_fuzz");
  LasSpec spec;
  spec.minor = 4;
  spec.format = 7;
  spec.record_length = 36;
  spec.count64 = 2;
  const std::string good = make_las(spec, {{1, 2, 3, 4, {1, 2, 3}}, {5, 6, 7, 8, {4, 5, 6}}});
  const std::string path = dir + "/p.las";
  auto try_read = [&](const std::string& bytes) {
    write_file(path, bytes);
    try {
      const PointCloud c = read_las(path);
      EXPECT_LE(c.size() * 36, bytes.size());
    } catch (const IoError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    }
  };
  for (size_t n = 0; n < good.size(); ++n) try_read(good.substr(0, n));
  std::mt19937 rng(7);
  for (int t = 0; t < 1000; ++t) {
    std::string bytes = good;
    bytes[rng() % bytes.size()] = static_cast<char>(rng());
    try_read(bytes);
  }
}

}  // namespace
}  // namespace s2m
