// LAS reader over the whole file in memory: the public header fields it needs are read at their
// fixed offsets, every size is checked against the file size before anything is allocated.
#include "pipeline/core/las.h"

#include <cmath>
#include <cstdint>
#include <cstring>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"

namespace s2m {

namespace {

// Public header sizes by minor version (1.0-1.2, 1.3 adds the waveform offset, 1.4 the EVLRs and
// 64-bit counts).
constexpr size_t kHeaderSize12 = 227;
constexpr size_t kHeaderSize13 = 235;
constexpr size_t kHeaderSize14 = 375;

// LAS is little-endian on disk whatever the host.
template <typename T>
T le(const unsigned char* p) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if constexpr (__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__) {
    for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  }
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

struct PointLayout {
  size_t min_length;  // bytes of the standard fields
  int rgb_offset;     // byte offset of red, green, blue (uint16 each), or -1
};

// Formats 0-5 are the legacy layout (20 core bytes), 6-10 the 1.4 layout (30 core bytes).
PointLayout layout_of(int format) {
  switch (format) {
    case 0:
      return {20, -1};
    case 1:
      return {28, -1};
    case 2:
      return {26, 20};
    case 3:
      return {34, 28};
    case 4:
      return {57, -1};
    case 5:
      return {63, 28};
    case 6:
      return {30, -1};
    case 7:
      return {36, 30};
    case 8:
      return {38, 30};
    case 9:
      return {59, -1};
    case 10:
      return {67, 30};
    default:
      return {0, -1};
  }
}

// LAS colours are 16-bit; files written from 8-bit sources often keep 0..255, so a file whose
// channels never exceed 255 is taken as 8-bit.
uint8_t to_byte(uint16_t v, bool sixteen_bit) {
  return sixteen_bit ? static_cast<uint8_t>((v + 128u) / 257u) : static_cast<uint8_t>(v);
}

}  // namespace

PointCloud read_las(const std::string& path, const Eigen::Vector3d& shift) {
  const std::string buf = read_text_file(path);
  const auto* data = reinterpret_cast<const unsigned char*>(buf.data());
  const size_t size = buf.size();
  if (size < 4 || std::memcmp(data, "LASF", 4) != 0)
    throw IoError(path, "not a LAS file (no \"LASF\" signature)");
  if (size < kHeaderSize12)
    throw IoError(path, "truncated LAS header: " + std::to_string(size) + " bytes, expected at least 227");
  const int major = data[24], minor = data[25];
  const std::string version = std::to_string(major) + "." + std::to_string(minor);
  if (major != 1 || minor > 4)
    throw IoError(path, "unsupported LAS version " + version + " (expected 1.0 to 1.4)");
  const size_t header_size = le<uint16_t>(data + 94);
  const size_t need = minor <= 2 ? kHeaderSize12 : minor == 3 ? kHeaderSize13 : kHeaderSize14;
  if (header_size < need) {
    throw IoError(path, "LAS " + version + " header size " + std::to_string(header_size) + " is below the " +
                            std::to_string(need) + " bytes that version needs");
  }
  if (header_size > size)
    throw IoError(path, "truncated LAS header: header size " + std::to_string(header_size) + ", file " +
                            std::to_string(size) + " bytes");
  const size_t point_offset = le<uint32_t>(data + 96);
  const int format_byte = data[104];
  // LASzip marks compressed data by setting bit 7 (and bit 6 in some writers) of the format id.
  if (format_byte & 0xC0) {
    throw IoError(path,
                  "LAZ (compressed LAS) is not supported: decompress it to .las first (laszip -i IN.laz -o "
                  "OUT.las, or pdal translate IN.laz OUT.las)");
  }
  const int format = format_byte;
  const size_t record_length = le<uint16_t>(data + 105);
  const PointLayout layout = layout_of(format);
  if (layout.min_length == 0)
    throw IoError(
        path, "unsupported LAS point data record format " + std::to_string(format) + " (expected 0 to 10)");
  if (record_length < layout.min_length) {
    throw IoError(path, "point data record length " + std::to_string(record_length) + " is below the " +
                            std::to_string(layout.min_length) + " bytes of format " + std::to_string(format));
  }
  uint64_t count = le<uint32_t>(data + 107);
  if (minor >= 4) {
    // 1.4 writers must fill the 64-bit count; the legacy one is 0 for formats 6-10.
    const uint64_t count64 = le<uint64_t>(data + 247);
    if (count64 != 0 || count == 0) count = count64;
  }
  const double scale[3] = {le<double>(data + 131), le<double>(data + 139), le<double>(data + 147)};
  const double offset[3] = {le<double>(data + 155), le<double>(data + 163), le<double>(data + 171)};
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(scale[k]) || scale[k] == 0 || !std::isfinite(offset[k])) {
      throw IoError(path, std::string("bad LAS ") + "XYZ"[k] + " scale " + std::to_string(scale[k]) +
                              " or offset " + std::to_string(offset[k]) +
                              " (expected finite, scale non-zero)");
    }
  }
  if (point_offset < header_size || point_offset > size) {
    throw IoError(path, "offset to point data " + std::to_string(point_offset) +
                            " is outside the file (header " + std::to_string(header_size) + " bytes, file " +
                            std::to_string(size) + " bytes)");
  }
  // Divide rather than multiply: a corrupt count must not overflow into a plausible size.
  if (count > (size - point_offset) / record_length) {
    throw IoError(path, "truncated LAS point data: the header declares " + std::to_string(count) +
                            " points of " + std::to_string(record_length) + " bytes from byte " +
                            std::to_string(point_offset) + ", the file has " + std::to_string(size) +
                            " bytes");
  }
  const size_t n = static_cast<size_t>(count);
  PointCloud cloud;
  cloud.points.resize(n);
  cloud.intensity.resize(n);
  const unsigned char* base = data + point_offset;
  bool sixteen_bit = false;
  for (size_t i = 0; i < n; ++i) {
    const unsigned char* p = base + i * record_length;
    double v[3];
    for (int k = 0; k < 3; ++k) v[k] = static_cast<double>(le<int32_t>(p + 4 * k)) * scale[k] + offset[k];
    cloud.points[i] = local_point(v[0], v[1], v[2], shift);
    cloud.intensity[i] = static_cast<float>(le<uint16_t>(p + 12));
    if (layout.rgb_offset >= 0) {
      for (int k = 0; k < 3; ++k)
        sixteen_bit = sixteen_bit || le<uint16_t>(p + layout.rgb_offset + 2 * k) > 255;
    }
  }
  if (layout.rgb_offset >= 0) {
    cloud.colors.resize(n);
    for (size_t i = 0; i < n; ++i) {
      const unsigned char* p = base + i * record_length + layout.rgb_offset;
      for (int k = 0; k < 3; ++k) cloud.colors[i][k] = to_byte(le<uint16_t>(p + 2 * k), sixteen_bit);
    }
  }
  return cloud;
}

}  // namespace s2m
