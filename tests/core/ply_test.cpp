// Tests of the PLY reader/writer: round trips in every encoding, hand-computed bytes, every error
// the reader reports, and the real Stanford bunny scans.
#include "pipeline/core/ply.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

PlyProperty scalar(const std::string& name, PlyType type, std::vector<double> values) {
  PlyProperty p;
  p.name = name;
  p.type = type;
  p.values = std::move(values);
  return p;
}

// Every scalar type at its extremes and awkward values, a list property, an element scan2mesh
// never uses, comments and obj_info.
PlyData sample() {
  PlyData d;
  d.comments = {"made by ply_test", "", "  leading spaces kept"};
  d.obj_info = {"num_cols 2", "is_cyberware_data 1"};
  PlyElement v;
  v.name = "vertex";
  v.count = 3;
  v.properties.push_back(
      scalar("x", PlyType::kFloat32,
             {0.1f, -std::numeric_limits<float>::max(), std::numeric_limits<float>::denorm_min()}));
  v.properties.push_back(scalar("y", PlyType::kFloat64, {0.1, -1e-300, 1.0 / 3.0}));
  v.properties.push_back(scalar("c", PlyType::kInt8, {-128, 0, 127}));
  v.properties.push_back(scalar("uc", PlyType::kUInt8, {0, 128, 255}));
  v.properties.push_back(scalar("s", PlyType::kInt16, {-32768, -1, 32767}));
  v.properties.push_back(scalar("us", PlyType::kUInt16, {0, 1, 65535}));
  v.properties.push_back(scalar("i", PlyType::kInt32, {-2147483648.0, 7, 2147483647.0}));
  v.properties.push_back(scalar("u", PlyType::kUInt32, {0, 4000000000.0, 4294967295.0}));
  d.elements.push_back(v);
  PlyElement f;
  f.name = "face";
  f.count = 3;
  PlyProperty l;
  l.name = "vertex_indices";
  l.is_list = true;
  l.count_type = PlyType::kUInt8;
  l.type = PlyType::kInt32;
  l.values = {0, 1, 2, 2};
  l.list_offsets = {0, 0, 3, 4};
  f.properties.push_back(l);
  f.properties.push_back(scalar("quality", PlyType::kFloat32, {1.5f, -2.25f, 1e-7f}));
  d.elements.push_back(f);
  PlyElement extra;
  extra.name = "my_custom_element";
  extra.count = 1;
  extra.properties.push_back(scalar("weight", PlyType::kFloat64, {6.02214076e23}));
  d.elements.push_back(extra);
  return d;
}

void expect_same(const PlyData& a, const PlyData& b) {
  EXPECT_EQ(a.comments, b.comments);
  EXPECT_EQ(a.obj_info, b.obj_info);
  ASSERT_EQ(a.elements.size(), b.elements.size());
  for (size_t e = 0; e < a.elements.size(); ++e) {
    const PlyElement& ea = a.elements[e];
    const PlyElement& eb = b.elements[e];
    EXPECT_EQ(ea.name, eb.name);
    EXPECT_EQ(ea.count, eb.count);
    ASSERT_EQ(ea.properties.size(), eb.properties.size());
    for (size_t p = 0; p < ea.properties.size(); ++p) {
      const PlyProperty& pa = ea.properties[p];
      const PlyProperty& pb = eb.properties[p];
      EXPECT_EQ(pa.name, pb.name);
      EXPECT_EQ(pa.type, pb.type);
      EXPECT_EQ(pa.is_list, pb.is_list);
      if (pa.is_list) {
        EXPECT_EQ(pa.count_type, pb.count_type);
        EXPECT_EQ(pa.list_offsets, pb.list_offsets);
      }
      ASSERT_EQ(pa.values.size(), pb.values.size()) << pa.name;
      // Report the first difference only: a bunny scan has a quarter of a million values.
      const auto diff =
          std::mismatch(pa.values.begin(), pa.values.end(), pb.values.begin(),
                        [](double x, double y) { return x == y || (std::isnan(x) && std::isnan(y)); });
      if (diff.first != pa.values.end()) {
        ADD_FAILURE() << pa.name << "[" << (diff.first - pa.values.begin()) << "]: " << *diff.first << " vs "
                      << *diff.second;
      }
    }
  }
}

// Asserts that reading `path` throws an IoError whose message names the file and contains `what`.
void expect_read_error(const std::string& path, const std::string& what, long line = -1) {
  try {
    read_ply(path);
    ADD_FAILURE() << "no error reading " << path << " (expected: " << what << ")";
  } catch (const IoError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
    EXPECT_EQ(e.file(), path);
    if (line >= 0) {
      EXPECT_EQ(e.line(), line) << m;
    }
  }
}

std::string data_bytes(const std::string& path) {
  const std::string all = read_text_file(path);
  const size_t at = all.find("end_header\n");
  return all.substr(at + 11);
}

class PlyRoundTrip : public ::testing::TestWithParam<PlyFormat> {};

TEST_P(PlyRoundTrip, ExactValuesAndIdenticalBytes) {
  const std::string dir = test::scratch_dir("ply_round_trip_" + std::to_string(static_cast<int>(GetParam())));
  const PlyData original = sample();
  write_ply(dir + "/a.ply", original, GetParam());
  const PlyData read = read_ply(dir + "/a.ply");
  EXPECT_EQ(read.format, GetParam());
  expect_same(original, read);
  write_ply(dir + "/b.ply", read, GetParam());
  EXPECT_EQ(read_text_file(dir + "/a.ply"), read_text_file(dir + "/b.ply"));
}

INSTANTIATE_TEST_SUITE_P(AllEncodings, PlyRoundTrip,
                         ::testing::Values(PlyFormat::kAscii, PlyFormat::kBinaryLittleEndian,
                                           PlyFormat::kBinaryBigEndian));

TEST(Ply, EncodingsConvertIntoEachOther) {
  const std::string dir = test::scratch_dir("ply_convert");
  write_ply(dir + "/a.ply", sample(), PlyFormat::kAscii);
  write_ply(dir + "/b.ply", read_ply(dir + "/a.ply"), PlyFormat::kBinaryBigEndian);
  write_ply(dir + "/c.ply", read_ply(dir + "/b.ply"), PlyFormat::kBinaryLittleEndian);
  write_ply(dir + "/d.ply", read_ply(dir + "/c.ply"), PlyFormat::kAscii);
  EXPECT_EQ(read_text_file(dir + "/a.ply"), read_text_file(dir + "/d.ply"));
}

TEST(Ply, HandWrittenAsciiWithRangeGrid) {
  const std::string dir = test::scratch_dir("ply_ascii_grid");
  const std::string path = dir + "/grid.ply";
  write_file(path,
             "ply\r\n"
             "format ascii 1.0\r\n"
             "comment two rows, three columns\r\n"
             "obj_info num_cols 3\r\n"
             "obj_info num_rows 2\r\n"
             "element vertex 4\r\n"
             "property float x\r\n"
             "property float32 y\r\n"
             "property double z\r\n"
             "element range_grid 6\r\n"
             "property list uchar int vertex_indices\r\n"
             "end_header\r\n"
             "0.5 -1.25 3 \r\n"
             "+1e-3 2 -0.1\r\n"
             "1.0\t2.0   3.0\r\n"
             "nan inf -inf\r\n"
             "1 0\r\n0\r\n1 1\r\n1 2\r\n0\r\n1 3\r\n");
  const PlyData d = read_ply(path);
  EXPECT_EQ(d.format, PlyFormat::kAscii);
  EXPECT_EQ(d.comments, std::vector<std::string>{"two rows, three columns"});
  EXPECT_EQ(d.obj_info, (std::vector<std::string>{"num_cols 3", "num_rows 2"}));
  const PlyElement* v = d.find("vertex");
  ASSERT_NE(v, nullptr);
  ASSERT_EQ(v->count, 4u);
  const PlyProperty* x = v->find("x");
  const PlyProperty* y = v->find("y");
  const PlyProperty* z = v->find("z");
  ASSERT_TRUE(x && y && z);
  EXPECT_EQ(y->type, PlyType::kFloat32);  // the alias maps to the same type
  EXPECT_EQ(x->values[0], 0.5);
  EXPECT_EQ(y->values[0], -1.25);
  EXPECT_EQ(z->values[0], 3.0);
  EXPECT_EQ(x->values[1], static_cast<double>(1e-3f));  // float columns hold the float value
  EXPECT_EQ(z->values[1], -0.1);                        // double columns the double value
  EXPECT_TRUE(std::isnan(x->values[3]));
  EXPECT_EQ(y->values[3], std::numeric_limits<double>::infinity());
  EXPECT_EQ(z->values[3], -std::numeric_limits<double>::infinity());
  const PlyElement* g = d.find("range_grid");
  ASSERT_NE(g, nullptr);
  ASSERT_EQ(g->count, 6u);
  const PlyProperty* l = g->find("vertex_indices");
  ASSERT_NE(l, nullptr);
  EXPECT_TRUE(l->is_list);
  EXPECT_EQ(l->list_offsets, (std::vector<uint32_t>{0, 1, 1, 2, 3, 3, 4}));
  EXPECT_EQ(l->values, (std::vector<double>{0, 1, 2, 3}));
}

TEST(Ply, AllTypeNamesAndAliases) {
  const std::string dir = test::scratch_dir("ply_aliases");
  const std::string path = dir + "/t.ply";
  write_file(path,
             "ply\nformat ascii 1.0\nelement e 1\n"
             "property char a\nproperty int8 b\nproperty uchar c\nproperty uint8 d\n"
             "property short e\nproperty int16 f\nproperty ushort g\nproperty uint16 h\n"
             "property int i\nproperty int32 j\nproperty uint k\nproperty uint32 l\n"
             "property float m\nproperty float32 n\nproperty double o\nproperty float64 p\n"
             "end_header\n"
             "-1 -2 3 4 -5 -6 7 8 -9 -10 11 12 1.5 2.5 3.5 4.5\n");
  const PlyData d = read_ply(path);
  const PlyType expected[] = {PlyType::kInt8,    PlyType::kInt8,    PlyType::kUInt8,   PlyType::kUInt8,
                              PlyType::kInt16,   PlyType::kInt16,   PlyType::kUInt16,  PlyType::kUInt16,
                              PlyType::kInt32,   PlyType::kInt32,   PlyType::kUInt32,  PlyType::kUInt32,
                              PlyType::kFloat32, PlyType::kFloat32, PlyType::kFloat64, PlyType::kFloat64};
  const double values[] = {-1, -2, 3, 4, -5, -6, 7, 8, -9, -10, 11, 12, 1.5, 2.5, 3.5, 4.5};
  ASSERT_EQ(d.elements[0].properties.size(), 16u);
  for (int i = 0; i < 16; ++i) {
    EXPECT_EQ(d.elements[0].properties[i].type, expected[i]) << i;
    EXPECT_EQ(d.elements[0].properties[i].values[0], values[i]) << i;
  }
  EXPECT_STREQ(ply_type_name(PlyType::kInt8), "char");
  EXPECT_STREQ(ply_type_name(PlyType::kUInt16), "ushort");
  EXPECT_STREQ(ply_type_name(PlyType::kFloat64), "double");
  // The writer uses the original names, whatever the file said.
  write_ply(dir + "/w.ply", d, PlyFormat::kAscii);
  const std::string text = read_text_file(dir + "/w.ply");
  EXPECT_NE(text.find("property char b\n"), std::string::npos);
  EXPECT_NE(text.find("property double p\n"), std::string::npos);
  EXPECT_EQ(text.find("int8"), std::string::npos);
}

// One vertex: float 1.0, short -2, uint 0x01020304, double 1.0, list uchar ushort [258].
PlyData byte_sample() {
  PlyData d;
  PlyElement v;
  v.name = "vertex";
  v.count = 1;
  v.properties.push_back(scalar("x", PlyType::kFloat32, {1.0}));
  v.properties.push_back(scalar("s", PlyType::kInt16, {-2}));
  v.properties.push_back(scalar("u", PlyType::kUInt32, {16909060}));
  v.properties.push_back(scalar("d", PlyType::kFloat64, {1.0}));
  PlyProperty l;
  l.name = "l";
  l.is_list = true;
  l.count_type = PlyType::kUInt8;
  l.type = PlyType::kUInt16;
  l.values = {258};
  l.list_offsets = {0, 1};
  v.properties.push_back(l);
  d.elements.push_back(v);
  return d;
}

TEST(Ply, BigEndianBytesMatchHandComputed) {
  const std::string dir = test::scratch_dir("ply_big_endian");
  write_ply(dir + "/be.ply", byte_sample(), PlyFormat::kBinaryBigEndian);
  const std::string expected(
      "\x3F\x80\x00\x00"                  // float 1.0
      "\xFF\xFE"                          // short -2
      "\x01\x02\x03\x04"                  // uint 0x01020304
      "\x3F\xF0\x00\x00\x00\x00\x00\x00"  // double 1.0
      "\x01"                              // list length
      "\x01\x02",                         // ushort 258
      21);
  EXPECT_EQ(data_bytes(dir + "/be.ply"), expected);
  const std::string header = read_text_file(dir + "/be.ply").substr(0, 40);
  EXPECT_EQ(header.rfind("ply\nformat binary_big_endian 1.0\n", 0), 0u) << header;

  write_ply(dir + "/le.ply", byte_sample(), PlyFormat::kBinaryLittleEndian);
  const std::string expected_le(
      "\x00\x00\x80\x3F"
      "\xFE\xFF"
      "\x04\x03\x02\x01"
      "\x00\x00\x00\x00\x00\x00\xF0\x3F"
      "\x01"
      "\x02\x01",
      21);
  EXPECT_EQ(data_bytes(dir + "/le.ply"), expected_le);

  // And a hand-made big-endian file reads to the hand-computed values.
  write_file(dir + "/hand.ply",
             "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\nproperty short s\n"
             "property uint u\nproperty double d\nproperty list uchar ushort l\nend_header\n" +
                 expected);
  expect_same(byte_sample(), read_ply(dir + "/hand.ply"));
}

TEST(Ply, WriterIsDeterministicAndAsciiIsShortest) {
  const std::string dir = test::scratch_dir("ply_ascii_text");
  write_ply(dir + "/a.ply", byte_sample(), PlyFormat::kAscii);
  EXPECT_EQ(read_text_file(dir + "/a.ply"),
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty short s\nproperty uint u\n"
            "property double d\nproperty list uchar ushort l\nend_header\n1 -2 16909060 1 1 258\n");
}

TEST(Ply, ZeroCountElementsAndEmptyLists) {
  const std::string dir = test::scratch_dir("ply_zero");
  PlyData d;
  PlyElement v;
  v.name = "vertex";
  v.count = 0;
  v.properties.push_back(scalar("x", PlyType::kFloat32, {}));
  d.elements.push_back(v);
  for (PlyFormat f : {PlyFormat::kAscii, PlyFormat::kBinaryLittleEndian, PlyFormat::kBinaryBigEndian}) {
    write_ply(dir + "/z.ply", d, f);
    const PlyData r = read_ply(dir + "/z.ply");
    ASSERT_EQ(r.elements.size(), 1u);
    EXPECT_EQ(r.elements[0].count, 0u);
    EXPECT_TRUE(r.elements[0].properties[0].values.empty());
  }
}

TEST(Ply, WriterRejectsInconsistentData) {
  const std::string dir = test::scratch_dir("ply_bad_write");
  PlyData d = byte_sample();
  d.elements[0].properties[1].values = {70000};  // not a short
  EXPECT_THROW(write_ply(dir + "/x.ply", d, PlyFormat::kAscii), IoError);
  d = byte_sample();
  d.elements[0].properties[0].values = {1, 2};  // two values for one vertex
  EXPECT_THROW(write_ply(dir + "/x.ply", d, PlyFormat::kBinaryLittleEndian), IoError);
  d = byte_sample();
  d.comments = {"two\nlines"};
  EXPECT_THROW(write_ply(dir + "/x.ply", d, PlyFormat::kAscii), IoError);
  EXPECT_FALSE(file_exists(dir + "/x.ply"));
}

// --- errors ---------------------------------------------------------------------------------

const char* kHeader3 =
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float "
    "z\nend_header\n";

TEST(PlyErrors, MissingFile) {
  const std::string dir = test::scratch_dir("ply_err_missing");
  expect_read_error(dir + "/nope.ply", "no such file");
}

TEST(PlyErrors, EmptyFile) {
  const std::string dir = test::scratch_dir("ply_err_empty");
  write_file(dir + "/e.ply", "");
  expect_read_error(dir + "/e.ply", "empty file");
}

TEST(PlyErrors, TextFileRenamedPly) {
  const std::string dir = test::scratch_dir("ply_err_text");
  write_file(dir + "/notes.ply", "These are my notes.\nNothing to see here.\n");
  expect_read_error(dir + "/notes.ply", "not a PLY file");
  write_file(dir + "/obj.ply", "v 1 2 3\nv 4 5 6\nf 1 2 3\n");
  expect_read_error(dir + "/obj.ply", "not a PLY file");
}

TEST(PlyErrors, BadFormatLines) {
  const std::string dir = test::scratch_dir("ply_err_format");
  write_file(dir + "/a.ply", "ply\nformat ascii\nelement vertex 0\nproperty float x\nend_header\n");
  expect_read_error(dir + "/a.ply", "bad format line", 2);
  write_file(dir + "/b.ply", "ply\nformat binary_middle_endian 1.0\nelement vertex 0\nend_header\n");
  expect_read_error(dir + "/b.ply", "unsupported format 'binary_middle_endian'", 2);
  write_file(dir + "/c.ply", "ply\nformat ascii 2.0\nend_header\n");
  expect_read_error(dir + "/c.ply", "unsupported PLY version", 2);
  write_file(dir + "/d.ply", "ply\ncomment no format\nelement vertex 0\nend_header\n");
  expect_read_error(dir + "/d.ply", "element before the format line", 3);
  write_file(dir + "/e.ply", "ply\nformat ascii 1.0\nelement vertex many\nend_header\n");
  expect_read_error(dir + "/e.ply", "bad element count 'many'", 3);
  write_file(dir + "/f.ply",
             "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nfrobnicate\nend_header\n");
  expect_read_error(dir + "/f.ply", "unknown header keyword 'frobnicate'", 5);
}

TEST(PlyErrors, UnknownPropertyType) {
  const std::string dir = test::scratch_dir("ply_err_type");
  write_file(
      dir + "/a.ply",
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float128 y\nend_header\n1 2\n");
  expect_read_error(dir + "/a.ply", "unknown property type 'float128'", 5);
  write_file(dir + "/b.ply",
             "ply\nformat ascii 1.0\nelement face 1\nproperty list float int v\nend_header\n0\n");
  expect_read_error(dir + "/b.ply", "not an integer type", 4);
  write_file(dir + "/c.ply",
             "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar quad v\nend_header\n0\n");
  expect_read_error(dir + "/c.ply", "unknown property type 'quad'", 4);
}

TEST(PlyErrors, NoEndHeader) {
  const std::string dir = test::scratch_dir("ply_err_end");
  write_file(dir + "/a.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n1\n2\n");
  expect_read_error(dir + "/a.ply", "no end_header");
  write_file(dir + "/b.ply", "ply\nformat ascii 1.0\n");
  expect_read_error(dir + "/b.ply", "no end_header");
}

TEST(PlyErrors, TruncatedAscii) {
  const std::string dir = test::scratch_dir("ply_err_trunc_ascii");
  write_file(dir + "/a.ply", std::string(kHeader3) + "1 2 3\n4 5 6\n");
  expect_read_error(dir + "/a.ply", "truncated data: element 'vertex' has 2 of 3 entries");
  // Cut in the middle of a line, as a killed writer leaves it.
  write_file(dir + "/b.ply", std::string(kHeader3) + "1 2 3\n4 5 6\n7 8");
  expect_read_error(dir + "/b.ply", "truncated data: element 'vertex' has 2 of 3 entries");
}

TEST(PlyErrors, TruncatedBinary) {
  const std::string dir = test::scratch_dir("ply_err_trunc_bin");
  write_ply(dir + "/full.ply", sample(), PlyFormat::kBinaryLittleEndian);
  const std::string full = read_text_file(dir + "/full.ply");
  // The last element holds one double: cutting 3 bytes leaves it unread.
  write_file(dir + "/a.ply", full.substr(0, full.size() - 3));
  expect_read_error(dir + "/a.ply", "truncated data: element 'my_custom_element' has 0 of 1 entries");
  // Cut into the face list of the second face (a 3-index list: 1 + 12 bytes, then a float).
  const size_t vertex_bytes = 3 * (4 + 8 + 1 + 1 + 2 + 2 + 4 + 4);
  const size_t data_start = full.find("end_header\n") + 11;
  write_file(dir + "/b.ply", full.substr(0, data_start + vertex_bytes + (1 + 4) + 5));
  expect_read_error(dir + "/b.ply", "truncated data: element 'face' has 1 of 3 entries");
}

TEST(PlyErrors, DataAfterTheLastElement) {
  const std::string dir = test::scratch_dir("ply_err_extra");
  write_file(dir + "/a.ply", std::string(kHeader3) + "1 2 3\n4 5 6\n7 8 9\n10 11 12\n\n");
  expect_read_error(dir + "/a.ply", "data after the last element", 11);
  write_ply(dir + "/b.ply", byte_sample(), PlyFormat::kBinaryBigEndian);
  write_file(dir + "/c.ply", read_text_file(dir + "/b.ply") + "xyz");
  expect_read_error(dir + "/c.ply", "data after the last element: 3 bytes");
}

TEST(PlyErrors, WrongVertexCountBeforeAGrid) {
  const std::string dir = test::scratch_dir("ply_err_count");
  const std::string grid_tail = "element range_grid 2\nproperty list uchar int vertex_indices\nend_header\n";
  const std::string vertex_props = "property float x\nproperty float y\nproperty float z\n";
  // Header says 3 vertices, the file has 2: the first grid line is read as the third vertex.
  write_file(dir + "/more.ply", "ply\nformat ascii 1.0\nelement vertex 3\n" + vertex_props + grid_tail +
                                    "1 2 3\n4 5 6\n1 0\n1 1\n");
  expect_read_error(dir + "/more.ply", "element 'vertex' entry 3 of 3", 12);
  // Header says 1 vertex, the file has 2: the second vertex line is read as a grid cell.
  write_file(dir + "/less.ply", "ply\nformat ascii 1.0\nelement vertex 1\n" + vertex_props + grid_tail +
                                    "1 2 3\n4.5 5 6\n1 0\n1 1\n");
  expect_read_error(dir + "/less.ply", "element 'range_grid' entry 1 of 2", 11);
}

TEST(PlyErrors, BadAsciiValues) {
  const std::string dir = test::scratch_dir("ply_err_values");
  write_file(dir + "/a.ply", std::string(kHeader3) + "1 2 3\n4 abc 6\n7 8 9\n");
  expect_read_error(dir + "/a.ply", "bad float value 'abc' for property 'y'", 9);
  write_file(dir + "/b.ply", "ply\nformat ascii 1.0\nelement v 1\nproperty uchar c\nend_header\n256\n");
  expect_read_error(dir + "/b.ply", "out of range for uchar", 6);
  write_file(dir + "/c.ply", std::string(kHeader3) + "1 2 3 4\n4 5 6\n7 8 9\n");
  expect_read_error(dir + "/c.ply", "more values than the header declares", 8);
  write_file(dir + "/d.ply", "ply\nformat ascii 1.0\nelement v 1\nproperty int c\nend_header\n2.5\n");
  expect_read_error(dir + "/d.ply", "bad int value '2.5'", 6);
}

// --- real data ------------------------------------------------------------------------------

// More rows than one chunk, in every encoding, with a list element after them: the stream hands
// the rows over in order in chunks of kPlyChunkRows (list offsets from 0 in each), and gathering
// the chunks gives read_ply's table.
TEST(PlyStream, ChunksInFileOrderMakeTheWholeTable) {
  const std::string dir = test::scratch_dir("ply_stream");
  PlyData d;
  PlyElement v;
  v.name = "vertex";
  v.count = 2 * kPlyChunkRows + 7;
  PlyProperty x = scalar("x", PlyType::kFloat32, {});
  PlyProperty k = scalar("k", PlyType::kUInt16, {});
  for (size_t i = 0; i < v.count; ++i) {
    x.values.push_back(static_cast<float>(i) * 0.5f);
    k.values.push_back(static_cast<double>(i % 65536));
  }
  v.properties = {x, k};
  d.elements.push_back(v);
  PlyElement f;
  f.name = "face";
  f.count = kPlyChunkRows + 3;
  PlyProperty l;
  l.name = "vertex_indices";
  l.type = PlyType::kInt32;
  l.is_list = true;
  l.list_offsets.push_back(0);
  for (size_t i = 0; i < f.count; ++i) {
    for (size_t j = 0; j < i % 4; ++j) l.values.push_back(static_cast<double>(i + j));
    l.list_offsets.push_back(static_cast<uint32_t>(l.values.size()));
  }
  f.properties = {l};
  d.elements.push_back(f);
  for (PlyFormat format : {PlyFormat::kAscii, PlyFormat::kBinaryLittleEndian, PlyFormat::kBinaryBigEndian}) {
    const std::string path = dir + "/s" + std::to_string(static_cast<int>(format)) + ".ply";
    write_ply(path, d, format);
    std::vector<std::pair<size_t, size_t>> chunks;  // (element, first row)
    size_t vertex_rows = 0, face_rows = 0;
    bool in_order = true;
    const PlyData header =
        read_ply_stream(path, [&](const PlyData&, size_t element, size_t first, const PlyElement& c) {
          chunks.emplace_back(element, first);
          EXPECT_LE(c.count, kPlyChunkRows);
          if (element == 0) {
            in_order = in_order && first == vertex_rows;
            for (size_t i = 0; i < c.count; ++i)
              in_order =
                  in_order && c.properties[0].values[i] == d.elements[0].properties[0].values[first + i];
            vertex_rows += c.count;
          } else {
            in_order = in_order && first == face_rows;
            const PlyProperty& cl = c.properties[0];
            EXPECT_EQ(cl.list_offsets.front(), 0u);
            EXPECT_EQ(cl.list_offsets.size(), c.count + 1);
            for (size_t i = 0; i < c.count; ++i)
              in_order = in_order && cl.list_offsets[i + 1] - cl.list_offsets[i] == (first + i) % 4;
            face_rows += c.count;
          }
        });
    EXPECT_TRUE(in_order);
    EXPECT_EQ(vertex_rows, v.count);
    EXPECT_EQ(face_rows, f.count);
    const std::vector<std::pair<size_t, size_t>> expected = {
        {0, 0}, {0, kPlyChunkRows}, {0, 2 * kPlyChunkRows}, {1, 0}, {1, kPlyChunkRows}};
    EXPECT_EQ(chunks, expected);
    ASSERT_EQ(header.elements.size(), 2u);
    EXPECT_TRUE(header.elements[0].properties[0].values.empty());  // the header holds no values
    expect_same(d, read_ply(path));
  }
}

TEST(PlyBunny, Bun000HasVerticesAndRangeGrid) {
  const std::string bunny = test::bunny_dir();
  if (bunny.empty()) GTEST_SKIP() << "Stanford bunny data not found";
  const PlyData d = read_ply(bunny + "/bun000.ply");
  EXPECT_EQ(d.format, PlyFormat::kAscii);
  ASSERT_EQ(d.elements.size(), 2u);
  const PlyElement* v = d.find("vertex");
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->count, 40256u);
  EXPECT_EQ(v->find("x")->values[0], static_cast<double>(-0.06325f));
  EXPECT_EQ(v->find("z")->values[0], static_cast<double>(0.0420873f));
  const PlyElement* g = d.find("range_grid");
  ASSERT_NE(g, nullptr);
  EXPECT_EQ(g->count, 204800u);
  EXPECT_EQ(g->properties[0].values.size(), 40256u);  // one index per non-empty cell
  EXPECT_EQ(d.obj_info.size(), 15u);
  EXPECT_EQ(d.obj_info[4], "num_cols 512");
}

TEST(PlyBunny, AllScansParseQuicklyAndRoundTrip) {
  const std::string bunny = test::bunny_dir();
  if (bunny.empty()) GTEST_SKIP() << "Stanford bunny data not found";
  const std::string dir = test::scratch_dir("ply_bunny");
  const char* scans[] = {"bun000", "bun045", "bun090",   "bun180", "bun270",
                         "bun315", "chin",   "ear_back", "top2",   "top3"};
  double worst = 0;
  for (const char* s : scans) {
    const auto t0 = std::chrono::steady_clock::now();
    const PlyData d = read_ply(bunny + "/" + s + ".ply");
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    worst = std::max(worst, secs);
    std::printf("read_ply %s: %.1f ms\n", s, secs * 1e3);
    // The Stanford files re-written and read again are the same table.
    write_ply(dir + "/" + s + ".ply", d, PlyFormat::kBinaryBigEndian);
    expect_same(d, read_ply(dir + "/" + s + ".ply"));
  }
  RecordProperty("worst_parse_ms", std::to_string(worst * 1e3));
}

}  // namespace
}  // namespace s2m
