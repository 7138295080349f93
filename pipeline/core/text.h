// Small text helpers shared by the file readers: whitespace splitting, whole-token numbers, line
// iteration and file extensions.
#pragma once

#include <charconv>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace s2m {

// Space, tab, CR, vertical tab or form feed (not newline: readers split lines first).
inline bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// The words of one line, split at runs of is_space characters. Views into `line`.
std::vector<std::string_view> split_words(std::string_view line);

// A whole token as a number; false when it is not one (or has trailing characters). A leading
// '+' is accepted (std::from_chars does not take it).
template <typename T>
bool parse_number(std::string_view s, T* out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

// Iterates over lines (LF or CRLF), counting them from 1.
class LineReader {
 public:
  explicit LineReader(std::string_view buf, size_t offset = 0) : buf_(buf), pos_(offset) {}
  bool next(std::string_view* line) {
    if (pos_ >= buf_.size()) return false;
    size_t eol = buf_.find('\n', pos_);
    const size_t next = eol == std::string_view::npos ? buf_.size() : eol + 1;
    if (eol == std::string_view::npos) eol = buf_.size();
    *line = buf_.substr(pos_, eol - pos_);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    pos_ = next;
    ++line_no_;
    return true;
  }
  long line_no() const { return line_no_; }
  size_t position() const { return pos_; }

 private:
  std::string_view buf_;
  size_t pos_;
  long line_no_ = 0;
};

// The extension of a path, lower case, with its dot (".ply"), or "".
std::string lower_extension(const std::string& path);

}  // namespace s2m
