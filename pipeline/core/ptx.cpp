// PTX and PTS readers: line by line over the whole file in memory, every number checked, every
// line count bounded by the bytes left before anything is reserved.
#include "pipeline/core/ptx.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>
#include <vector>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/text.h"

namespace s2m {

namespace {

// The shortest point line either format can have ("0 0 0\n"), to bound counts by the file size.
constexpr size_t kMinPointLineBytes = 6;

// Colour channels as read; whether they are 0..255 integers or 0..1 fractions is decided for the
// whole file once every value has been seen (a lone "1 1 1" cannot tell).
class ColourCollector {
 public:
  // Checks one channel value; returns "" or what is wrong with it.
  std::string add(double v) {
    if (!(v >= 0 && v <= 255)) return "colour value outside 0..255";
    if (std::floor(v) != v) {
      if (v > 1) return "colour value with a fraction above 1 (expected 0..255 integers or 0..1 fractions)";
      fractional_ = true;
    }
    if (v > 1) above_one_ = true;
    values_.push_back(v);
    return "";
  }
  // The colours, one triple per point; a file with fractions and nothing above 1 is 0..1.
  std::vector<Eigen::Matrix<uint8_t, 3, 1>> colours(const std::string& path) const {
    if (fractional_ && above_one_)
      throw IoError(path, "colour values mix 0..1 fractions with 0..255 integers above 1");
    const double scale = fractional_ ? 255.0 : 1.0;
    std::vector<Eigen::Matrix<uint8_t, 3, 1>> out(values_.size() / 3);
    for (size_t i = 0; i < out.size(); ++i) {
      for (int k = 0; k < 3; ++k) out[i][k] = static_cast<uint8_t>(std::lround(values_[3 * i + k] * scale));
    }
    return out;
  }
  void reserve(size_t n) { values_.reserve(3 * n); }

 private:
  std::vector<double> values_;
  bool fractional_ = false;
  bool above_one_ = false;
};

// The next non-blank line's words; false at the end of the file.
bool next_words(LineReader* lines, std::vector<std::string_view>* words) {
  std::string_view line;
  while (lines->next(&line)) {
    *words = split_words(line);
    if (!words->empty()) return true;
  }
  return false;
}

void parse_numbers(const std::vector<std::string_view>& w, double* out, const std::string& path, long line) {
  for (size_t i = 0; i < w.size(); ++i) {
    if (!parse_number(w[i], &out[i])) throw IoError(path, "bad number '" + std::string(w[i]) + "'", line);
  }
}

struct PtxHeader {
  size_t cols = 0, rows = 0;
  double m[4][4] = {};  // the transform as written: rows are row vectors
};

// Reads one scan header; false when the file ends before it starts.
bool read_ptx_header(LineReader* lines, const std::string& path, PtxHeader* h) {
  std::vector<std::string_view> w;
  size_t dims[2] = {0, 0};
  for (int i = 0; i < 2; ++i) {
    if (!next_words(lines, &w)) {
      if (i == 0) return false;
      throw IoError(path, "truncated PTX header: expected the number of rows", lines->line_no());
    }
    unsigned long long v = 0;
    if (w.size() != 1 || !parse_number(w[0], &v)) {
      throw IoError(path,
                    std::string("expected the number of ") + (i == 0 ? "columns" : "rows") +
                        " (one non-negative integer)",
                    lines->line_no());
    }
    dims[i] = static_cast<size_t>(std::min<unsigned long long>(v, std::numeric_limits<size_t>::max()));
  }
  h->cols = dims[0];
  h->rows = dims[1];
  if (h->cols > static_cast<size_t>(std::numeric_limits<int32_t>::max()) ||
      h->rows > static_cast<size_t>(std::numeric_limits<int32_t>::max())) {
    throw IoError(path,
                  "PTX scan of " + std::to_string(h->cols) + " columns x " + std::to_string(h->rows) +
                      " rows is too large",
                  lines->line_no());
  }
  // The grid is int32-indexed.
  if (h->rows != 0 && h->cols > static_cast<size_t>(std::numeric_limits<int32_t>::max()) / h->rows) {
    throw IoError(path,
                  "PTX scan of " + std::to_string(h->cols) + " columns x " + std::to_string(h->rows) +
                      " rows is too large",
                  lines->line_no());
  }
  static const char* const kWhat[4] = {"the scanner position", "the scanner X axis", "the scanner Y axis",
                                       "the scanner Z axis"};
  for (int i = 0; i < 4; ++i) {
    if (!next_words(lines, &w))
      throw IoError(path, std::string("truncated PTX header: expected ") + kWhat[i], lines->line_no());
    if (w.size() != 3)
      throw IoError(path,
                    std::string("expected 3 numbers for ") + kWhat[i] + ", found " + std::to_string(w.size()),
                    lines->line_no());
    double v[3];
    parse_numbers(w, v, path, lines->line_no());
  }
  for (int i = 0; i < 4; ++i) {
    if (!next_words(lines, &w))
      throw IoError(path, "truncated PTX header: expected transform row " + std::to_string(i + 1),
                    lines->line_no());
    if (w.size() != 4) {
      throw IoError(path,
                    "expected 4 numbers for transform row " + std::to_string(i + 1) + ", found " +
                        std::to_string(w.size()),
                    lines->line_no());
    }
    parse_numbers(w, h->m[i], path, lines->line_no());
    // Row vectors: the last column is 0 0 0 1. Anything else is a transposed (column-vector) matrix.
    if (h->m[i][3] != (i == 3 ? 1.0 : 0.0)) {
      throw IoError(path,
                    "transform row " + std::to_string(i + 1) + " must end in " + (i == 3 ? "1" : "0") +
                        " (PTX matrices are row vectors with the translation in the last row)",
                    lines->line_no());
    }
  }
  return true;
}

}  // namespace

PointCloud read_ptx(const std::string& path, const Eigen::Vector3d& offset) {
  const std::string buf = read_text_file(path);
  if (buf.empty()) throw IoError(path, "empty file");
  LineReader lines(buf);
  PtxHeader h;
  if (!read_ptx_header(&lines, path, &h)) throw IoError(path, "no PTX header (only blank lines)");
  const size_t n = h.cols * h.rows;
  PointCloud cloud;
  // Reserve no more than the bytes left can hold: a corrupt header must not allocate gigabytes.
  const size_t fits = (buf.size() - std::min(buf.size(), lines.position())) / kMinPointLineBytes;
  cloud.points.reserve(std::min(n, fits));
  cloud.intensity.reserve(std::min(n, fits));
  ColourCollector colours;
  std::vector<std::string_view> w;
  size_t columns = 0;
  long first_line = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!next_words(&lines, &w)) {
      throw IoError(path, "truncated PTX data: " + std::to_string(i) + " of " + std::to_string(n) +
                              " point lines (" + std::to_string(h.cols) + " columns x " +
                              std::to_string(h.rows) + " rows)");
    }
    const long ln = lines.line_no();
    if (columns == 0) {
      if (w.size() != 4 && w.size() != 7) {
        throw IoError(path,
                      "expected 4 (x y z intensity) or 7 (x y z intensity r g b) numbers, found " +
                          std::to_string(w.size()),
                      ln);
      }
      columns = w.size();
      first_line = ln;
      if (columns == 7) colours.reserve(std::min(n, fits));
    } else if (w.size() != columns) {
      throw IoError(path,
                    "found " + std::to_string(w.size()) + " numbers, but line " + std::to_string(first_line) +
                        " has " + std::to_string(columns),
                    ln);
    }
    double v[7];
    parse_numbers(w, v, path, ln);
    Eigen::Vector3f q = Eigen::Vector3f::Zero();  // a no-return stays where preprocess recognises it
    if (v[0] != 0 || v[1] != 0 || v[2] != 0) {
      for (int k = 0; k < 3; ++k)
        q[k] = static_cast<float>(v[0] * h.m[0][k] + v[1] * h.m[1][k] + v[2] * h.m[2][k] + h.m[3][k] -
                                  offset[k]);
    }
    cloud.points.push_back(q);
    cloud.intensity.push_back(static_cast<float>(v[3]));
    if (columns == 7) {
      for (int k = 4; k < 7; ++k) {
        if (const std::string bad = colours.add(v[k]); !bad.empty()) throw IoError(path, bad, ln);
      }
    }
  }
  if (columns == 7) cloud.colors = colours.colours(path);
  // What follows must be the end of the file or another scan's header (its column count alone).
  LineReader probe = lines;
  if (next_words(&probe, &w) && w.size() != 1) {
    throw IoError(path,
                  "more point lines than the header's " + std::to_string(h.cols) + " columns x " +
                      std::to_string(h.rows) + " rows (expected the end of the file or another scan)",
                  probe.line_no());
  }
  // A further scan would need its own origin (and grid): refuse rather than merge them wrongly.
  size_t scans = 1;
  PtxHeader next;
  while (read_ptx_header(&lines, path, &next)) {
    ++scans;
    for (size_t i = 0, m = next.cols * next.rows; i < m; ++i) {
      if (!next_words(&lines, &w))
        throw IoError(path, "holds " + std::to_string(scans) +
                                " scans (the last one truncated); split it into one file per scan");
    }
  }
  if (scans > 1) {
    throw IoError(path,
                  "holds " + std::to_string(scans) +
                      " scans; split it into one file per scan (each scan needs its own scanner position)");
  }
  RangeGrid grid;
  grid.rows = static_cast<int>(h.rows);
  grid.cols = static_cast<int>(h.cols);
  grid.index.resize(n);
  // The file runs down each column: point i is column i / rows, row i % rows.
  for (size_t i = 0; i < n; ++i) grid.index[(i % h.rows) * h.cols + i / h.rows] = static_cast<int32_t>(i);
  cloud.grid = std::move(grid);
  cloud.sensor.origin = Eigen::Vector3d(h.m[3][0], h.m[3][1], h.m[3][2]) - offset;
  return cloud;
}

PointCloud read_pts(const std::string& path, const Eigen::Vector3d& offset) {
  const std::string buf = read_text_file(path);
  LineReader lines(buf);
  PointCloud cloud;
  ColourCollector colours;
  std::vector<std::string_view> w;
  size_t columns = 0;
  long first_line = 0;
  // Points still owed by the last count line, and where it was; no count line = unbounded.
  bool counted = false;
  size_t owed = 0, announced = 0;
  long count_line = 0;
  while (next_words(&lines, &w)) {
    const long ln = lines.line_no();
    if (w.size() == 1) {
      unsigned long long c = 0;
      if (!parse_number(w[0], &c))
        throw IoError(path, "expected a point count (one non-negative integer) or a point line", ln);
      if (counted && owed > 0) {
        throw IoError(path,
                      "count line, but line " + std::to_string(count_line) + " announced " +
                          std::to_string(announced) + " points and only " + std::to_string(announced - owed) +
                          " came",
                      ln);
      }
      if (!counted && !cloud.empty()) throw IoError(path, "count line after points that had none", ln);
      counted = true;
      owed = announced =
          static_cast<size_t>(std::min<unsigned long long>(c, std::numeric_limits<size_t>::max()));
      count_line = ln;
      // Reserve no more than the bytes left can hold: a corrupt count must not allocate gigabytes.
      const size_t left = buf.size() - std::min(buf.size(), lines.position());
      cloud.points.reserve(cloud.points.size() + std::min(owed, left / kMinPointLineBytes));
      continue;
    }
    if (counted && owed == 0) {
      throw IoError(path,
                    "point line beyond the count on line " + std::to_string(count_line) +
                        " (expected a new count line or the end of the file)",
                    ln);
    }
    if (columns == 0) {
      if (w.size() != 3 && w.size() != 4 && w.size() != 6 && w.size() != 7) {
        throw IoError(
            path,
            "expected 3 (x y z), 4 (+ intensity), 6 (+ r g b) or 7 (+ intensity r g b) numbers, found " +
                std::to_string(w.size()),
            ln);
      }
      columns = w.size();
      first_line = ln;
    } else if (w.size() != columns) {
      throw IoError(path,
                    "found " + std::to_string(w.size()) + " numbers, but line " + std::to_string(first_line) +
                        " has " + std::to_string(columns),
                    ln);
    }
    double v[7];
    parse_numbers(w, v, path, ln);
    cloud.points.push_back(local_point(v[0], v[1], v[2], offset));
    if (columns == 4 || columns == 7) cloud.intensity.push_back(static_cast<float>(v[3]));
    if (columns >= 6) {
      for (size_t k = columns - 3; k < columns; ++k) {
        if (const std::string bad = colours.add(v[k]); !bad.empty()) throw IoError(path, bad, ln);
      }
    }
    if (counted) --owed;
  }
  if (counted && owed > 0) {
    throw IoError(path, "truncated PTS data: line " + std::to_string(count_line) + " announced " +
                            std::to_string(announced) + " points, the file holds " +
                            std::to_string(announced - owed));
  }
  if (columns >= 6) cloud.colors = colours.colours(path);
  return cloud;
}

}  // namespace s2m
