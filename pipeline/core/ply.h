// PLY files as a generic element/property table: ascii, binary little- and big-endian, every PLY
// scalar type and list properties. Elements and properties scan2mesh does not use are kept, so a
// file read and written back loses nothing. See docs/io.md for why this reader is our own.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace s2m {

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };
enum class PlyType { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kFloat32, kFloat64 };

// One property column of an element. Values are held as double, which represents every PLY
// scalar type exactly. For a list property, values holds all items back to back and
// list_offsets (count + 1 entries) says where element i's items start and end.
struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;
  bool is_list = false;
  PlyType count_type = PlyType::kUInt8;  // list length type
  std::vector<double> values;
  std::vector<uint32_t> list_offsets;
};

struct PlyElement {
  std::string name;
  size_t count = 0;
  std::vector<PlyProperty> properties;

  const PlyProperty* find(const std::string& property) const;
  PlyProperty* find(const std::string& property);
};

struct PlyData {
  PlyFormat format = PlyFormat::kBinaryLittleEndian;  // as read; write_ply takes its own
  std::vector<std::string> comments;  // text after "comment "
  std::vector<std::string> obj_info;  // text after "obj_info "
  std::vector<PlyElement> elements;

  const PlyElement* find(const std::string& element) const;
  PlyElement* find(const std::string& element);
};

// Throws IoError naming the file (and header line where it applies): missing, empty, not PLY,
// unsupported format or type, truncated data, counts that do not match the header.
PlyData read_ply(const std::string& path);

// The same reading without holding the values: the file is read in blocks and each element's
// rows are handed to `sink` in file order, in chunks of at most kPlyChunkRows rows (`chunk` is the
// element with just those rows' values; list offsets start at 0 in each chunk; an element with no
// rows comes as one empty chunk; elements without properties do not come). Returns the header
// (elements and properties without values). Same errors as read_ply, thrown when reached.
inline constexpr size_t kPlyChunkRows = 65536;

// Appends a chunk's rows to an element of the same properties (list offsets shifted on).
void append_rows(PlyElement* to, const PlyElement& chunk);
PlyData read_ply_stream(const std::string& path,
                        const std::function<void(const PlyData& header, size_t element, size_t first_row,
                                                 const PlyElement& chunk)>& sink);

// Writes atomically (temporary name, then rename). Output is byte-identical for equal input.
void write_ply(const std::string& path, const PlyData& data, PlyFormat format);

const char* ply_type_name(PlyType type);  // "float", "uchar", ...

}  // namespace s2m
