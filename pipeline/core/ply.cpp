// PLY reader and writer over an in-memory buffer: the header is parsed line by line, ascii data
// with std::from_chars, binary data with memcpy plus a byte swap for big-endian files.
#include "pipeline/core/ply.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <ostream>
#include <string_view>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/text.h"

namespace s2m {

namespace {

struct TypeName {
  const char* name;
  PlyType type;
};

// The original PLY names and the sized aliases; the first name of each type is the one written.
constexpr TypeName kTypeNames[] = {
    {"char", PlyType::kInt8},       {"uchar", PlyType::kUInt8},    {"short", PlyType::kInt16},
    {"ushort", PlyType::kUInt16},   {"int", PlyType::kInt32},      {"uint", PlyType::kUInt32},
    {"float", PlyType::kFloat32},   {"double", PlyType::kFloat64}, {"int8", PlyType::kInt8},
    {"uint8", PlyType::kUInt8},     {"int16", PlyType::kInt16},    {"uint16", PlyType::kUInt16},
    {"int32", PlyType::kInt32},     {"uint32", PlyType::kUInt32},  {"float32", PlyType::kFloat32},
    {"float64", PlyType::kFloat64},
};

bool parse_type(std::string_view s, PlyType* type) {
  for (const TypeName& t : kTypeNames) {
    if (s == t.name) {
      *type = t.type;
      return true;
    }
  }
  return false;
}

size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUInt8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUInt16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUInt32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 0;
}

bool is_integer(PlyType t) { return t != PlyType::kFloat32 && t != PlyType::kFloat64; }

double type_min(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
      return -128.0;
    case PlyType::kInt16:
      return -32768.0;
    case PlyType::kInt32:
      return -2147483648.0;
    case PlyType::kUInt8:
    case PlyType::kUInt16:
    case PlyType::kUInt32:
      return 0.0;
    case PlyType::kFloat32:
      return -std::numeric_limits<float>::max();
    case PlyType::kFloat64:
      return -std::numeric_limits<double>::max();
  }
  return 0.0;
}

double type_max(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
      return 127.0;
    case PlyType::kUInt8:
      return 255.0;
    case PlyType::kInt16:
      return 32767.0;
    case PlyType::kUInt16:
      return 65535.0;
    case PlyType::kInt32:
      return 2147483647.0;
    case PlyType::kUInt32:
      return 4294967295.0;
    case PlyType::kFloat32:
      return std::numeric_limits<float>::max();
    case PlyType::kFloat64:
      return std::numeric_limits<double>::max();
  }
  return 0.0;
}

std::string quoted(std::string_view s) { return "'" + std::string(s) + "'"; }

// ---------------------------------------------------------------------------------------------
// Header



// Text after a keyword ("comment", "obj_info") and the one separator character that follows it.
std::string text_after_keyword(std::string_view line, size_t keyword_length) {
  if (line.size() <= keyword_length) return "";
  return std::string(line.substr(keyword_length + 1));
}

struct Header {
  PlyData data;
  size_t data_offset = 0;  // first byte after the end_header line
  long lines = 0;          // number of header lines (end_header included)
};

Header parse_header(const std::string& path, std::string_view buf) {
  if (buf.empty()) throw IoError(path, "empty file");
  Header h;
  size_t pos = 0;
  long line_no = 0;
  bool have_format = false;
  bool done = false;
  PlyElement* current = nullptr;
  while (!done) {
    if (pos >= buf.size()) throw IoError(path, "header has no end_header line", line_no);
    size_t eol = buf.find('\n', pos);
    const size_t next = eol == std::string_view::npos ? buf.size() : eol + 1;
    if (eol == std::string_view::npos) eol = buf.size();
    std::string_view line = buf.substr(pos, eol - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos = next;
    ++line_no;
    const std::vector<std::string_view> w = split_words(line);
    if (line_no == 1) {
      if (w.size() != 1 || w[0] != "ply")
        throw IoError(path, "not a PLY file (no \"ply\" magic on the first line)");
      // Without an end_header anywhere the rest of the checks would report a confusing line.
      if (buf.find("\nend_header") == std::string_view::npos)
        throw IoError(path, "header has no end_header line");
      continue;
    }
    if (w.empty()) continue;  // blank header lines are tolerated
    const std::string_view key = w[0];
    if (key == "format") {
      if (have_format) throw IoError(path, "second format line", line_no);
      if (w.size() != 3) throw IoError(path, "bad format line (expected \"format TYPE 1.0\")", line_no);
      if (w[1] == "ascii") {
        h.data.format = PlyFormat::kAscii;
      } else if (w[1] == "binary_little_endian") {
        h.data.format = PlyFormat::kBinaryLittleEndian;
      } else if (w[1] == "binary_big_endian") {
        h.data.format = PlyFormat::kBinaryBigEndian;
      } else {
        throw IoError(path, "unsupported format " + quoted(w[1]), line_no);
      }
      if (w[2] != "1.0" && w[2] != "1")
        throw IoError(path, "unsupported PLY version " + quoted(w[2]), line_no);
      have_format = true;
    } else if (key == "comment") {
      h.data.comments.push_back(text_after_keyword(line, key.size()));
    } else if (key == "obj_info") {
      h.data.obj_info.push_back(text_after_keyword(line, key.size()));
    } else if (key == "element") {
      if (!have_format) throw IoError(path, "element before the format line", line_no);
      if (w.size() != 3) throw IoError(path, "bad element line (expected \"element NAME COUNT\")", line_no);
      PlyElement e;
      e.name = std::string(w[1]);
      if (h.data.find(e.name)) throw IoError(path, "element " + quoted(e.name) + " declared twice", line_no);
      unsigned long long count = 0;
      const auto r = std::from_chars(w[2].data(), w[2].data() + w[2].size(), count);
      if (r.ec != std::errc() || r.ptr != w[2].data() + w[2].size()) {
        throw IoError(path, "bad element count " + quoted(w[2]), line_no);
      }
      e.count = static_cast<size_t>(count);
      h.data.elements.push_back(std::move(e));
      current = &h.data.elements.back();
    } else if (key == "property") {
      if (!current) throw IoError(path, "property before any element", line_no);
      PlyProperty p;
      if (w.size() >= 2 && w[1] == "list") {
        if (w.size() != 5)
          throw IoError(path, "bad list property line (expected \"property list COUNT_TYPE TYPE NAME\")",
                        line_no);
        if (!parse_type(w[2], &p.count_type))
          throw IoError(path, "unknown property type " + quoted(w[2]), line_no);
        if (!is_integer(p.count_type))
          throw IoError(path, "list count type " + quoted(w[2]) + " is not an integer type", line_no);
        if (!parse_type(w[3], &p.type)) throw IoError(path, "unknown property type " + quoted(w[3]), line_no);
        p.is_list = true;
        p.name = std::string(w[4]);
      } else {
        if (w.size() != 3)
          throw IoError(path, "bad property line (expected \"property TYPE NAME\")", line_no);
        if (!parse_type(w[1], &p.type)) throw IoError(path, "unknown property type " + quoted(w[1]), line_no);
        p.name = std::string(w[2]);
      }
      if (current->find(p.name)) {
        throw IoError(path,
                      "property " + quoted(p.name) + " declared twice in element " + quoted(current->name),
                      line_no);
      }
      current->properties.push_back(std::move(p));
    } else if (key == "end_header") {
      if (w.size() != 1) throw IoError(path, "bad end_header line", line_no);
      if (!have_format) throw IoError(path, "header has no format line", line_no);
      done = true;
    } else {
      throw IoError(path, "unknown header keyword " + quoted(key), line_no);
    }
  }
  h.data_offset = pos;
  h.lines = line_no;
  return h;
}

// ---------------------------------------------------------------------------------------------
// ASCII data

class AsciiParser {
 public:
  AsciiParser(const std::string& path, std::string_view buf, size_t offset, long first_line)
      : path_(path), p_(buf.data() + offset), end_(buf.data() + buf.size()), line_(first_line) {}

  void parse(PlyData* data) {
    for (PlyElement& e : data->elements) parse_element(&e);
    skip_blank_lines();
    if (p_ < end_) {
      const std::string last =
          data->elements.empty() ? std::string("header") : "element " + quoted(data->elements.back().name);
      throw IoError(path_,
                    "data after the last element (" + last +
                        " ends before this line; do the header's counts match the data?)",
                    line_);
    }
  }

 private:
  void parse_element(PlyElement* e) {
    if (e->properties.empty()) return;  // such an element has nothing on its lines
    const size_t guess = std::min(e->count, static_cast<size_t>(end_ - p_) / 2 + 1);
    for (PlyProperty& prop : e->properties) {
      if (prop.is_list) {
        prop.list_offsets.reserve(guess + 1);
        prop.list_offsets.push_back(0);
        prop.values.reserve(guess);
      } else {
        prop.values.reserve(guess);
      }
    }
    for (size_t i = 0; i < e->count; ++i) {
      skip_blank_lines();
      if (p_ >= end_) throw truncated(*e, i);
      const char* eol = static_cast<const char*>(std::memchr(p_, '\n', static_cast<size_t>(end_ - p_)));
      if (!eol) eol = end_;
      const char* q = p_;
      for (PlyProperty& prop : e->properties) {
        if (prop.is_list) {
          double n = 0;
          q = value(q, eol, prop.count_type, &n, *e, i, prop);
          if (n < 0) fail(*e, i, "negative list length for property " + quoted(prop.name));
          const size_t count = static_cast<size_t>(n);
          for (size_t k = 0; k < count; ++k) {
            double v = 0;
            q = value(q, eol, prop.type, &v, *e, i, prop);
            prop.values.push_back(v);
          }
          prop.list_offsets.push_back(static_cast<uint32_t>(prop.values.size()));
        } else {
          double v = 0;
          q = value(q, eol, prop.type, &v, *e, i, prop);
          prop.values.push_back(v);
        }
      }
      while (q < eol && is_space(*q)) ++q;
      if (q < eol)
        fail(*e, i, "more values than the header declares (do the header's counts match the data?)");
      p_ = eol < end_ ? eol + 1 : end_;
      ++line_;
    }
  }

  void skip_blank_lines() {
    while (p_ < end_) {
      const char* q = p_;
      while (q < end_ && is_space(*q)) ++q;
      if (q < end_ && *q != '\n') return;
      p_ = q < end_ ? q + 1 : end_;
      if (q < end_) ++line_;
    }
  }

  IoError truncated(const PlyElement& e, size_t i) const {
    return IoError(path_, "truncated data: element " + quoted(e.name) + " has " + std::to_string(i) + " of " +
                              std::to_string(e.count) + " entries");
  }

  [[noreturn]] void fail(const PlyElement& e, size_t i, const std::string& what) const {
    throw IoError(path_,
                  "element " + quoted(e.name) + " entry " + std::to_string(i + 1) + " of " +
                      std::to_string(e.count) + ": " + what,
                  line_);
  }

  // Parses one number of `type` starting at q; returns the position after it.
  const char* value(const char* q, const char* eol, PlyType type, double* out, const PlyElement& e, size_t i,
                    const PlyProperty& prop) const {
    while (q < eol && is_space(*q)) ++q;
    if (q >= eol) {
      // A short last line without its newline is a file cut off mid-write, not a count mismatch.
      if (eol == end_) throw truncated(e, i);
      fail(e, i,
           "missing value for property " + quoted(prop.name) + " (do the header's counts match the data?)");
    }
    const char* start = q;
    if (*q == '+') ++q;  // from_chars does not take a leading '+'
    const char* stop = q;
    bool ok = false;
    if (type == PlyType::kFloat32) {
      float f = 0;
      auto r = std::from_chars(q, eol, f);
      if (r.ec == std::errc::result_out_of_range) {
        // Underflow to a subnormal or zero is fine for a float column; overflow is not.
        double d = 0;
        r = std::from_chars(q, eol, d);
        if (r.ec == std::errc() && std::fabs(d) <= std::numeric_limits<float>::max())
          f = static_cast<float>(d);
        else
          r.ec = std::errc::result_out_of_range;
      }
      ok = r.ec == std::errc();
      stop = r.ptr;
      *out = f;
    } else if (type == PlyType::kFloat64) {
      double d = 0;
      const auto r = std::from_chars(q, eol, d);
      ok = r.ec == std::errc();
      stop = r.ptr;
      *out = d;
    } else {
      long long n = 0;
      auto r = std::from_chars(q, eol, n);
      ok = r.ec == std::errc();
      stop = r.ptr;
      *out = static_cast<double>(n);
      if (ok && stop < eol && (*stop == '.' || *stop == 'e' || *stop == 'E')) {
        // Some writers print integers as "3.0"; accept them when the value is integral.
        double d = 0;
        const auto rd = std::from_chars(q, eol, d);
        ok = rd.ec == std::errc() && std::floor(d) == d;
        stop = rd.ptr;
        *out = d;
      }
      if (ok && (*out < type_min(type) || *out > type_max(type))) {
        fail(e, i,
             "value " + std::string(start, stop) + " out of range for " + ply_type_name(type) + " property " +
                 quoted(prop.name));
      }
    }
    if (!ok || (stop < eol && !is_space(*stop))) {
      const char* tok_end = start;
      while (tok_end < eol && !is_space(*tok_end)) ++tok_end;
      fail(e, i,
           "bad " + std::string(ply_type_name(type)) + " value " +
               quoted(std::string_view(start, tok_end - start)) + " for property " + quoted(prop.name));
    }
    return stop;
  }

  const std::string& path_;
  const char* p_;
  const char* end_;
  long line_;
};

// ---------------------------------------------------------------------------------------------
// Binary data

constexpr bool kHostLittleEndian = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;

template <typename T>
T load(const unsigned char* p, bool swap) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

double load_value(const unsigned char* p, PlyType t, bool swap) {
  switch (t) {
    case PlyType::kInt8:
      return load<int8_t>(p, false);
    case PlyType::kUInt8:
      return load<uint8_t>(p, false);
    case PlyType::kInt16:
      return load<int16_t>(p, swap);
    case PlyType::kUInt16:
      return load<uint16_t>(p, swap);
    case PlyType::kInt32:
      return load<int32_t>(p, swap);
    case PlyType::kUInt32:
      return load<uint32_t>(p, swap);
    case PlyType::kFloat32:
      return load<float>(p, swap);
    case PlyType::kFloat64:
      return load<double>(p, swap);
  }
  return 0.0;
}

void parse_binary(const std::string& path, std::string_view buf, size_t offset, PlyData* data) {
  const bool swap = (data->format == PlyFormat::kBinaryBigEndian) == kHostLittleEndian;
  const unsigned char* p = reinterpret_cast<const unsigned char*>(buf.data()) + offset;
  const unsigned char* end = reinterpret_cast<const unsigned char*>(buf.data()) + buf.size();
  for (PlyElement& e : data->elements) {
    if (e.properties.empty()) continue;
    size_t min_size = 0;
    for (const PlyProperty& prop : e.properties)
      min_size += type_size(prop.is_list ? prop.count_type : prop.type);
    // Do not trust a corrupt count for the allocation: the bytes left bound what can be read.
    const size_t guess = std::min(e.count, static_cast<size_t>(end - p) / min_size + 1);
    for (PlyProperty& prop : e.properties) {
      prop.values.reserve(guess);
      if (prop.is_list) {
        prop.list_offsets.reserve(guess + 1);
        prop.list_offsets.push_back(0);
      }
    }
    auto truncated = [&](size_t i) {
      return IoError(path, "truncated data: element " + quoted(e.name) + " has " + std::to_string(i) +
                               " of " + std::to_string(e.count) + " entries");
    };
    for (size_t i = 0; i < e.count; ++i) {
      for (PlyProperty& prop : e.properties) {
        if (prop.is_list) {
          const size_t cs = type_size(prop.count_type);
          if (static_cast<size_t>(end - p) < cs) throw truncated(i);
          const double n = load_value(p, prop.count_type, swap);
          p += cs;
          if (n < 0) {
            throw IoError(path, "element " + quoted(e.name) + " entry " + std::to_string(i + 1) +
                                    ": negative list length for property " + quoted(prop.name));
          }
          const size_t count = static_cast<size_t>(n);
          const size_t is = type_size(prop.type);
          if (static_cast<size_t>(end - p) / is < count) throw truncated(i);
          for (size_t k = 0; k < count; ++k, p += is) prop.values.push_back(load_value(p, prop.type, swap));
          prop.list_offsets.push_back(static_cast<uint32_t>(prop.values.size()));
        } else {
          const size_t s = type_size(prop.type);
          if (static_cast<size_t>(end - p) < s) throw truncated(i);
          prop.values.push_back(load_value(p, prop.type, swap));
          p += s;
        }
      }
    }
  }
  if (p < end) {
    throw IoError(path, "data after the last element: " + std::to_string(end - p) +
                            " bytes more than the header declares (do the header's counts match the data?)");
  }
}

// ---------------------------------------------------------------------------------------------
// Writer

void check_writable(const std::string& path, const PlyData& data) {
  auto has_break = [](const std::string& s) { return s.find_first_of("\r\n") != std::string::npos; };
  auto has_space = [](const std::string& s) {
    return s.empty() || std::any_of(s.begin(), s.end(), [](char c) { return is_space(c) || c == '\n'; });
  };
  for (const std::string& c : data.comments) {
    if (has_break(c)) throw IoError(path, "comment contains a line break: " + quoted(c));
  }
  for (const std::string& c : data.obj_info) {
    if (has_break(c)) throw IoError(path, "obj_info contains a line break: " + quoted(c));
  }
  for (const PlyElement& e : data.elements) {
    if (has_space(e.name))
      throw IoError(path, "element name " + quoted(e.name) + " is empty or has white space");
    for (const PlyProperty& p : e.properties) {
      const std::string where = "property " + quoted(p.name) + " of element " + quoted(e.name);
      if (has_space(p.name)) throw IoError(path, where + ": name is empty or has white space");
      if (p.is_list) {
        if (!is_integer(p.count_type))
          throw IoError(path, where + ": list count type must be an integer type");
        if (p.list_offsets.size() != e.count + 1 || p.list_offsets.front() != 0 ||
            p.list_offsets.back() != p.values.size()) {
          throw IoError(path, where + ": list_offsets do not match the element count and values");
        }
        for (size_t i = 0; i < e.count; ++i) {
          if (p.list_offsets[i + 1] < p.list_offsets[i])
            throw IoError(path, where + ": list_offsets decrease");
          if (p.list_offsets[i + 1] - p.list_offsets[i] > type_max(p.count_type)) {
            throw IoError(path, where + ": list of entry " + std::to_string(i + 1) + " too long for " +
                                    ply_type_name(p.count_type) + " counts");
          }
        }
      } else if (p.values.size() != e.count) {
        throw IoError(path, where + ": has " + std::to_string(p.values.size()) + " values for " +
                                std::to_string(e.count) + " entries");
      }
      for (const double v : p.values) {
        if (is_integer(p.type)) {
          if (!(v >= type_min(p.type) && v <= type_max(p.type)) || std::floor(v) != v) {
            throw IoError(path,
                          where + ": value " + std::to_string(v) + " is not a " + ply_type_name(p.type));
          }
        } else if (p.type == PlyType::kFloat32 && std::isfinite(v) &&
                   std::fabs(v) > std::numeric_limits<float>::max()) {
          throw IoError(path, where + ": value " + std::to_string(v) + " out of range for float");
        }
      }
    }
  }
}

void append_ascii(std::string* out, double v, PlyType t) {
  char buf[64];
  std::to_chars_result r{};
  if (t == PlyType::kFloat32) {
    r = std::to_chars(buf, buf + sizeof(buf), static_cast<float>(v));
  } else if (t == PlyType::kFloat64) {
    r = std::to_chars(buf, buf + sizeof(buf), v);
  } else {
    r = std::to_chars(buf, buf + sizeof(buf), static_cast<long long>(v));
  }
  out->append(buf, r.ptr);
}

template <typename T>
void store(std::string* out, T v, bool swap) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  out->append(reinterpret_cast<const char*>(b), sizeof(T));
}

void append_binary(std::string* out, double v, PlyType t, bool swap) {
  switch (t) {
    case PlyType::kInt8:
      return store(out, static_cast<int8_t>(v), false);
    case PlyType::kUInt8:
      return store(out, static_cast<uint8_t>(v), false);
    case PlyType::kInt16:
      return store(out, static_cast<int16_t>(v), swap);
    case PlyType::kUInt16:
      return store(out, static_cast<uint16_t>(v), swap);
    case PlyType::kInt32:
      return store(out, static_cast<int32_t>(v), swap);
    case PlyType::kUInt32:
      return store(out, static_cast<uint32_t>(v), swap);
    case PlyType::kFloat32:
      return store(out, static_cast<float>(v), swap);
    case PlyType::kFloat64:
      return store(out, v, swap);
  }
}

std::string encode(const PlyData& data, PlyFormat format) {
  std::string out = "ply\nformat ";
  out += format == PlyFormat::kAscii                ? "ascii"
         : format == PlyFormat::kBinaryLittleEndian ? "binary_little_endian"
                                                    : "binary_big_endian";
  out += " 1.0\n";
  for (const std::string& c : data.comments) out += c.empty() ? "comment\n" : "comment " + c + "\n";
  for (const std::string& c : data.obj_info) out += c.empty() ? "obj_info\n" : "obj_info " + c + "\n";
  size_t estimate = 0;
  for (const PlyElement& e : data.elements) {
    out += "element " + e.name + " " + std::to_string(e.count) + "\n";
    for (const PlyProperty& p : e.properties) {
      if (p.is_list) {
        out += std::string("property list ") + ply_type_name(p.count_type) + " " + ply_type_name(p.type) +
               " " + p.name + "\n";
        estimate += e.count * 4 + p.values.size() * 12;
      } else {
        out += std::string("property ") + ply_type_name(p.type) + " " + p.name + "\n";
        estimate += e.count * 12;
      }
    }
  }
  out += "end_header\n";
  out.reserve(out.size() + estimate);
  const bool ascii = format == PlyFormat::kAscii;
  const bool swap = (format == PlyFormat::kBinaryBigEndian) == kHostLittleEndian;
  for (const PlyElement& e : data.elements) {
    if (e.properties.empty()) continue;
    for (size_t i = 0; i < e.count; ++i) {
      bool first = true;
      auto put = [&](double v, PlyType t) {
        if (ascii) {
          if (!first) out.push_back(' ');
          append_ascii(&out, v, t);
        } else {
          append_binary(&out, v, t, swap);
        }
        first = false;
      };
      for (const PlyProperty& p : e.properties) {
        if (p.is_list) {
          const uint32_t b = p.list_offsets[i], f = p.list_offsets[i + 1];
          put(static_cast<double>(f - b), p.count_type);
          for (uint32_t k = b; k < f; ++k) put(p.values[k], p.type);
        } else {
          put(p.values[i], p.type);
        }
      }
      if (ascii) out.push_back('\n');
    }
  }
  return out;
}

}  // namespace

const char* ply_type_name(PlyType type) {
  for (const TypeName& t : kTypeNames) {
    if (t.type == type) return t.name;
  }
  return "?";
}

const PlyProperty* PlyElement::find(const std::string& property) const {
  for (const PlyProperty& p : properties) {
    if (p.name == property) return &p;
  }
  return nullptr;
}

PlyProperty* PlyElement::find(const std::string& property) {
  return const_cast<PlyProperty*>(static_cast<const PlyElement*>(this)->find(property));
}

const PlyElement* PlyData::find(const std::string& element) const {
  for (const PlyElement& e : elements) {
    if (e.name == element) return &e;
  }
  return nullptr;
}

PlyElement* PlyData::find(const std::string& element) {
  return const_cast<PlyElement*>(static_cast<const PlyData*>(this)->find(element));
}

PlyData read_ply(const std::string& path) {
  const std::string buf = read_text_file(path);
  Header h = parse_header(path, buf);
  if (h.data.format == PlyFormat::kAscii) {
    AsciiParser(path, buf, h.data_offset, h.lines + 1).parse(&h.data);
  } else {
    parse_binary(path, buf, h.data_offset, &h.data);
  }
  return std::move(h.data);
}

void write_ply(const std::string& path, const PlyData& data, PlyFormat format) {
  check_writable(path, data);
  const std::string bytes = encode(data, format);
  atomic_write(
      path, [&](std::ostream& out) { out.write(bytes.data(), static_cast<std::streamsize>(bytes.size())); });
}

}  // namespace s2m
