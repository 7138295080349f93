// PLY reader and writer. The reader takes the file in blocks: the header is parsed line by line,
// ascii data with std::from_chars, binary data with memcpy plus a byte swap for big-endian files,
// handed on in chunks of rows. The writer encodes into one buffer, written atomically.
#include "pipeline/core/ply.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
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

std::string in_quotes(std::string_view s) { return "'" + std::string(s) + "'"; }

// ---------------------------------------------------------------------------------------------
// Header



// Text after a keyword ("comment", "obj_info") and the one separator character that follows it.
std::string text_after_keyword(std::string_view line, size_t keyword_length) {
  if (line.size() <= keyword_length) return "";
  return std::string(line.substr(keyword_length + 1));
}

// A header longer than this is not a PLY header (a binary file that happens to start "ply").
constexpr size_t kMaxHeaderBytes = size_t{64} << 20;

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
        throw IoError(path, "unsupported format " + in_quotes(w[1]), line_no);
      }
      if (w[2] != "1.0" && w[2] != "1")
        throw IoError(path, "unsupported PLY version " + in_quotes(w[2]), line_no);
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
      if (h.data.find(e.name))
        throw IoError(path, "element " + in_quotes(e.name) + " declared twice", line_no);
      unsigned long long count = 0;
      const auto r = std::from_chars(w[2].data(), w[2].data() + w[2].size(), count);
      if (r.ec != std::errc() || r.ptr != w[2].data() + w[2].size()) {
        throw IoError(path, "bad element count " + in_quotes(w[2]), line_no);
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
          throw IoError(path, "unknown property type " + in_quotes(w[2]), line_no);
        if (!is_integer(p.count_type))
          throw IoError(path, "list count type " + in_quotes(w[2]) + " is not an integer type", line_no);
        if (!parse_type(w[3], &p.type))
          throw IoError(path, "unknown property type " + in_quotes(w[3]), line_no);
        p.is_list = true;
        p.name = std::string(w[4]);
      } else {
        if (w.size() != 3)
          throw IoError(path, "bad property line (expected \"property TYPE NAME\")", line_no);
        if (!parse_type(w[1], &p.type))
          throw IoError(path, "unknown property type " + in_quotes(w[1]), line_no);
        p.name = std::string(w[2]);
      }
      if (current->find(p.name)) {
        throw IoError(
            path, "property " + in_quotes(p.name) + " declared twice in element " + in_quotes(current->name),
            line_no);
      }
      current->properties.push_back(std::move(p));
    } else if (key == "end_header") {
      if (w.size() != 1) throw IoError(path, "bad end_header line", line_no);
      if (!have_format) throw IoError(path, "header has no format line", line_no);
      done = true;
    } else {
      throw IoError(path, "unknown header keyword " + in_quotes(key), line_no);
    }
  }
  h.data_offset = pos;
  h.lines = line_no;
  return h;
}

// ---------------------------------------------------------------------------------------------
// Input: the file read in blocks, so only a block (and one chunk of decoded rows) is in memory.

class ByteSource {
 public:
  explicit ByteSource(const std::string& path) : path_(path), in_(path, std::ios::binary) {
    if (!in_) throw IoError(path, file_exists(path) ? "cannot open for reading" : "no such file");
    std::error_code ec;
    const auto size = std::filesystem::file_size(path, ec);
    file_size_ = ec ? std::numeric_limits<size_t>::max() : static_cast<size_t>(size);
  }

  // Makes at least n bytes available at data() unless the file ends first; returns how many are.
  size_t fill(size_t n) {
    if (end_ - pos_ >= n) return end_ - pos_;
    if (pos_ > 0) {
      std::memmove(buf_.data(), buf_.data() + pos_, end_ - pos_);
      end_ -= pos_;
      pos_ = 0;
    }
    if (buf_.size() < std::max(n, kBlock)) buf_.resize(std::max(n, kBlock));
    while (end_ < n && !eof_) {
      in_.read(buf_.data() + end_, static_cast<std::streamsize>(buf_.size() - end_));
      const size_t got = static_cast<size_t>(in_.gcount());
      end_ += got;
      read_ += got;
      if (got == 0 || !in_) eof_ = true;
    }
    return end_ - pos_;
  }
  const char* data() const { return buf_.data() + pos_; }
  size_t available() const { return end_ - pos_; }
  void consume(size_t n) { pos_ += n; }
  // True when every byte of the file has been consumed.
  bool exhausted() { return fill(1) == 0; }
  // Bytes not yet consumed, counting those still in the file (by its size: nothing is read).
  size_t remaining() const {
    const size_t consumed = read_ - available();
    return file_size_ >= consumed ? file_size_ - consumed : 0;
  }
  const std::string& path() const { return path_; }

 private:
  static constexpr size_t kBlock = size_t{1} << 20;
  const std::string& path_;
  std::ifstream in_;
  std::vector<char> buf_;
  size_t pos_ = 0, end_ = 0;
  size_t read_ = 0;  // bytes read from the file so far
  size_t file_size_ = 0;
  bool eof_ = false;
};

// Rows decoded per chunk handed to the sink: a few MB of doubles for common elements.
constexpr size_t kChunkRows = kPlyChunkRows;

using ChunkSink = std::function<void(size_t element, size_t first_row, const PlyElement& chunk)>;

// An element's header with its columns emptied, ready to take a chunk's values.
PlyElement empty_chunk(const PlyElement& e) {
  PlyElement c;
  c.name = e.name;
  c.count = 0;
  c.properties = e.properties;
  for (PlyProperty& p : c.properties) {
    p.values.clear();
    p.list_offsets.clear();
    if (p.is_list) p.list_offsets.push_back(0);
  }
  return c;
}

void reset_chunk(PlyElement* c) {
  c->count = 0;
  for (PlyProperty& p : c->properties) {
    p.values.clear();
    p.list_offsets.clear();
    if (p.is_list) p.list_offsets.push_back(0);
  }
}

// ---------------------------------------------------------------------------------------------
// ASCII data

class AsciiParser {
 public:
  AsciiParser(ByteSource* src, long first_line) : src_(*src), path_(src->path()), line_(first_line) {}

  void parse(const PlyData& data, const ChunkSink& sink) {
    for (size_t k = 0; k < data.elements.size(); ++k) parse_element(data.elements[k], k, sink);
    skip_blank_lines();
    if (!src_.exhausted()) {
      const std::string last =
          data.elements.empty() ? std::string("header") : "element " + in_quotes(data.elements.back().name);
      throw IoError(path_,
                    "data after the last element (" + last +
                        " ends before this line; do the header's counts match the data?)",
                    line_);
    }
  }

 private:
  // The next line (without its '\n') from the current position; `last` says the file ended
  // without a newline after it. Does not consume.
  std::string_view peek_line(bool* last) {
    size_t searched = 0;
    for (;;) {
      const size_t n = src_.available();
      const char* d = src_.data();
      const void* nl = std::memchr(d + searched, '\n', n - searched);
      if (nl) {
        *last = false;
        return std::string_view(d, static_cast<const char*>(nl) - d);
      }
      searched = n;
      if (src_.fill(n + 1) == n) {
        *last = true;
        return std::string_view(src_.data(), n);
      }
    }
  }

  void parse_element(const PlyElement& e, size_t index, const ChunkSink& sink) {
    if (e.properties.empty()) return;  // such an element has nothing on its lines
    PlyElement chunk = empty_chunk(e);
    size_t first = 0;
    for (size_t i = 0; i < e.count; ++i) {
      skip_blank_lines();
      if (src_.exhausted()) throw truncated(e, i);
      bool last = false;
      const std::string_view line = peek_line(&last);
      const char* q = line.data();
      const char* eol = line.data() + line.size();
      for (PlyProperty& prop : chunk.properties) {
        if (prop.is_list) {
          double n = 0;
          q = value(q, eol, last, prop.count_type, &n, e, i, prop);
          if (n < 0) fail(e, i, "negative list length for property " + in_quotes(prop.name));
          const size_t count = static_cast<size_t>(n);
          for (size_t k = 0; k < count; ++k) {
            double v = 0;
            q = value(q, eol, last, prop.type, &v, e, i, prop);
            prop.values.push_back(v);
          }
          prop.list_offsets.push_back(static_cast<uint32_t>(prop.values.size()));
        } else {
          double v = 0;
          q = value(q, eol, last, prop.type, &v, e, i, prop);
          prop.values.push_back(v);
        }
      }
      while (q < eol && is_space(*q)) ++q;
      if (q < eol)
        fail(e, i, "more values than the header declares (do the header's counts match the data?)");
      src_.consume(line.size() + (last ? 0 : 1));
      ++line_;
      if (++chunk.count == kChunkRows) {
        sink(index, first, chunk);
        first = i + 1;
        reset_chunk(&chunk);
      }
    }
    if (chunk.count > 0 || e.count == 0) sink(index, first, chunk);
  }

  void skip_blank_lines() {
    while (!src_.exhausted()) {
      bool last = false;
      const std::string_view line = peek_line(&last);
      for (char c : line)
        if (!is_space(c)) return;
      if (last) {
        src_.consume(line.size());  // trailing white space at the end of the file
        return;
      }
      src_.consume(line.size() + 1);
      ++line_;
    }
  }

  IoError truncated(const PlyElement& e, size_t i) const {
    return IoError(path_, "truncated data: element " + in_quotes(e.name) + " has " + std::to_string(i) +
                              " of " + std::to_string(e.count) + " entries");
  }

  [[noreturn]] void fail(const PlyElement& e, size_t i, const std::string& what) const {
    throw IoError(path_,
                  "element " + in_quotes(e.name) + " entry " + std::to_string(i + 1) + " of " +
                      std::to_string(e.count) + ": " + what,
                  line_);
  }

  // Parses one number of `type` starting at q; returns the position after it. `last`: this line
  // is the file's last and has no newline.
  const char* value(const char* q, const char* eol, bool last, PlyType type, double* out, const PlyElement& e,
                    size_t i, const PlyProperty& prop) const {
    while (q < eol && is_space(*q)) ++q;
    if (q >= eol) {
      // A short last line without its newline is a file cut off mid-write, not a count mismatch.
      if (last) throw truncated(e, i);
      fail(
          e, i,
          "missing value for property " + in_quotes(prop.name) + " (do the header's counts match the data?)");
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
                 in_quotes(prop.name));
      }
    }
    if (!ok || (stop < eol && !is_space(*stop))) {
      const char* tok_end = start;
      while (tok_end < eol && !is_space(*tok_end)) ++tok_end;
      fail(e, i,
           "bad " + std::string(ply_type_name(type)) + " value " +
               in_quotes(std::string_view(start, tok_end - start)) + " for property " + in_quotes(prop.name));
    }
    return stop;
  }

  ByteSource& src_;
  const std::string& path_;
  long line_;
};

// ---------------------------------------------------------------------------------------------
// Binary data

constexpr bool kHostLittleEndian = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;

template <typename T>
T load(const char* p, bool swap) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

double load_value(const char* p, PlyType t, bool swap) {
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

void parse_binary(ByteSource* source, const PlyData& data, const ChunkSink& sink) {
  ByteSource& src = *source;
  const std::string& path = src.path();
  const bool swap = (data.format == PlyFormat::kBinaryBigEndian) == kHostLittleEndian;
  for (size_t index = 0; index < data.elements.size(); ++index) {
    const PlyElement& e = data.elements[index];
    if (e.properties.empty()) continue;
    // Rows of scalars only have one size: one fill per row.
    size_t row_size = 0;
    bool fixed = true;
    for (const PlyProperty& prop : e.properties) {
      row_size += type_size(prop.is_list ? prop.count_type : prop.type);
      fixed = fixed && !prop.is_list;
    }
    auto truncated = [&](size_t i) {
      return IoError(path, "truncated data: element " + in_quotes(e.name) + " has " + std::to_string(i) +
                               " of " + std::to_string(e.count) + " entries");
    };
    PlyElement chunk = empty_chunk(e);
    size_t first = 0;
    for (size_t i = 0; i < e.count; ++i) {
      if (fixed) {
        if (src.fill(row_size) < row_size) throw truncated(i);
        const char* p = src.data();
        for (PlyProperty& prop : chunk.properties) {
          prop.values.push_back(load_value(p, prop.type, swap));
          p += type_size(prop.type);
        }
        src.consume(row_size);
      } else {
        for (PlyProperty& prop : chunk.properties) {
          if (prop.is_list) {
            const size_t cs = type_size(prop.count_type);
            if (src.fill(cs) < cs) throw truncated(i);
            const double n = load_value(src.data(), prop.count_type, swap);
            src.consume(cs);
            if (n < 0) {
              throw IoError(path, "element " + in_quotes(e.name) + " entry " + std::to_string(i + 1) +
                                      ": negative list length for property " + in_quotes(prop.name));
            }
            const size_t count = static_cast<size_t>(n);
            const size_t is = type_size(prop.type);
            // A corrupt count must not size the buffer: the file's length bounds what can follow.
            if (count * is > src.remaining() || src.fill(count * is) < count * is) throw truncated(i);
            const char* p = src.data();
            for (size_t k = 0; k < count; ++k, p += is) prop.values.push_back(load_value(p, prop.type, swap));
            src.consume(count * is);
            prop.list_offsets.push_back(static_cast<uint32_t>(prop.values.size()));
          } else {
            const size_t s = type_size(prop.type);
            if (src.fill(s) < s) throw truncated(i);
            prop.values.push_back(load_value(src.data(), prop.type, swap));
            src.consume(s);
          }
        }
      }
      if (++chunk.count == kChunkRows) {
        sink(index, first, chunk);
        first = i + 1;
        reset_chunk(&chunk);
      }
    }
    if (chunk.count > 0 || e.count == 0) sink(index, first, chunk);
  }
  if (!src.exhausted()) {
    throw IoError(path, "data after the last element: " + std::to_string(src.remaining()) +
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
    if (has_break(c)) throw IoError(path, "comment contains a line break: " + in_quotes(c));
  }
  for (const std::string& c : data.obj_info) {
    if (has_break(c)) throw IoError(path, "obj_info contains a line break: " + in_quotes(c));
  }
  for (const PlyElement& e : data.elements) {
    if (has_space(e.name))
      throw IoError(path, "element name " + in_quotes(e.name) + " is empty or has white space");
    for (const PlyProperty& p : e.properties) {
      const std::string where = "property " + in_quotes(p.name) + " of element " + in_quotes(e.name);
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

PlyData read_ply_stream(const std::string& path,
                        const std::function<void(const PlyData& header, size_t element, size_t first_row,
                                                 const PlyElement& chunk)>& sink) {
  ByteSource src(path);
  // The header: read until a line starting "end_header" has its newline (or the file ends). A
  // file without the "ply" magic stops at its first block, where parse_header says so.
  size_t have = src.fill(4096);
  size_t length = have;
  if (have >= 3 && std::string_view(src.data(), 3) == "ply") {
    for (;;) {
      const std::string_view head(src.data(), have);
      const size_t at = head.find("\nend_header");
      const size_t eol = at == std::string_view::npos ? at : head.find('\n', at + 1);
      if (eol != std::string_view::npos) {
        length = eol + 1;
        break;
      }
      const size_t more = have > kMaxHeaderBytes ? have : src.fill(2 * have);
      if (more == have) {  // the file ended, or the header is absurdly long
        length = have;
        break;
      }
      have = more;
    }
  }
  const std::string_view head(src.data(), length);
  Header h = parse_header(path, head);
  src.consume(h.data_offset);
  const auto forward = [&](size_t element, size_t first_row, const PlyElement& chunk) {
    sink(h.data, element, first_row, chunk);
  };
  if (h.data.format == PlyFormat::kAscii) {
    AsciiParser(&src, h.lines + 1).parse(h.data, forward);
  } else {
    parse_binary(&src, h.data, forward);
  }
  return std::move(h.data);
}

void append_rows(PlyElement* to, const PlyElement& chunk) {
  for (size_t k = 0; k < to->properties.size(); ++k) {
    PlyProperty& dst = to->properties[k];
    const PlyProperty& src = chunk.properties[k];
    const uint32_t base = static_cast<uint32_t>(dst.values.size());
    dst.values.insert(dst.values.end(), src.values.begin(), src.values.end());
    if (dst.is_list)
      for (size_t r = 1; r < src.list_offsets.size(); ++r)
        dst.list_offsets.push_back(base + src.list_offsets[r]);
  }
}

PlyData read_ply(const std::string& path) {
  PlyData out;
  bool started = false;
  const PlyData header =
      read_ply_stream(path, [&](const PlyData& h, size_t element, size_t, const PlyElement& chunk) {
        if (!started) {
          out = h;
          for (PlyElement& e : out.elements) {
            for (PlyProperty& p : e.properties) {
              p.values.clear();
              p.list_offsets.clear();
              if (p.is_list) p.list_offsets.push_back(0);
              if (!p.is_list) p.values.reserve(e.count);
            }
          }
          started = true;
        }
        append_rows(&out.elements[element], chunk);
      });
  if (!started) {  // no element had data to hand over
    out = header;
    for (PlyElement& e : out.elements)
      for (PlyProperty& p : e.properties)
        if (p.is_list && p.list_offsets.empty()) p.list_offsets.push_back(0);
  }
  return out;
}

void write_ply(const std::string& path, const PlyData& data, PlyFormat format) {
  check_writable(path, data);
  const std::string bytes = encode(data, format);
  atomic_write(
      path, [&](std::ostream& out) { out.write(bytes.data(), static_cast<std::streamsize>(bytes.size())); });
}

}  // namespace s2m
