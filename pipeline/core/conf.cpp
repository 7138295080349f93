// Stanford .conf reader and writer. Numbers are written as the shortest text that reads back to
// the same double (std::to_chars), which is exact like %.17g and independent of the C locale.
#include "pipeline/core/conf.h"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <string_view>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"

namespace s2m {

namespace {

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; };
  while (i < line.size()) {
    while (i < line.size() && space(line[i])) ++i;
    const size_t start = i;
    while (i < line.size() && !space(line[i])) ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

double number(std::string_view s, const std::string& path, long line) {
  std::string_view t = s;
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  double v = 0;
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  if (r.ec != std::errc() || r.ptr != t.data() + t.size() || !std::isfinite(v)) {
    throw IoError(path, "bad number '" + std::string(s) + "'", line);
  }
  return v;
}

// Reads "tx ty tz qx qy qz qw" from words[first..first+7).
Eigen::Isometry3d pose_words(const std::vector<std::string_view>& w, size_t first, const std::string& path,
                             long line) {
  double v[7];
  for (int i = 0; i < 7; ++i) v[i] = number(w[first + i], path, line);
  const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);  // Eigen's constructor takes (w, x, y, z)
  if (q.norm() < 1e-12) throw IoError(path, "quaternion has zero length", line);
  return pose_from_conf(Eigen::Vector3d(v[0], v[1], v[2]), q);
}

void append(std::string* out, double v) {
  char buf[32];
  out->push_back(' ');
  // Adding +0.0 turns -0 into 0, which reads the same and looks less alarming.
  out->append(buf, std::to_chars(buf, buf + sizeof(buf), v + 0.0).ptr);
}

void append_pose(std::string* out, const Eigen::Isometry3d& pose) {
  Eigen::Vector3d t;
  Eigen::Quaterniond q;
  pose_to_conf(pose, &t, &q);
  for (int i = 0; i < 3; ++i) append(out, t[i]);
  append(out, q.x());
  append(out, q.y());
  append(out, q.z());
  append(out, q.w());
  out->push_back('\n');
}

}  // namespace

Eigen::Isometry3d pose_from_conf(const Eigen::Vector3d& t, const Eigen::Quaterniond& q) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = q.normalized().toRotationMatrix().transpose();
  pose.translation() = t;
  return pose;
}

void pose_to_conf(const Eigen::Isometry3d& pose, Eigen::Vector3d* t, Eigen::Quaterniond* q) {
  *t = pose.translation();
  *q = Eigen::Quaterniond(Eigen::Matrix3d(pose.linear().transpose())).normalized();
  // q and -q are the same rotation; a non-negative w makes the written text unique.
  if (q->w() < 0) q->coeffs() = -q->coeffs();
}

ConfFile read_conf(const std::string& path) {
  const std::string buf = read_text_file(path);
  ConfFile conf;
  size_t pos = 0;
  long line_no = 0;
  while (pos < buf.size()) {
    size_t eol = buf.find('\n', pos);
    if (eol == std::string::npos) eol = buf.size();
    std::string_view line(buf.data() + pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    const std::vector<std::string_view> w = split_words(line);
    if (w.empty() || w[0].front() == '#') continue;
    if (w[0] == "bmesh") {
      if (w.size() != 9) {
        throw IoError(
            path,
            "expected \"bmesh FILE tx ty tz qx qy qz qw\", found " + std::to_string(w.size()) + " words",
            line_no);
      }
      conf.entries.push_back({std::string(w[1]), pose_words(w, 2, path, line_no)});
    } else if (w[0] == "camera") {
      if (w.size() != 8) {
        throw IoError(
            path, "expected \"camera tx ty tz qx qy qz qw\", found " + std::to_string(w.size()) + " words",
            line_no);
      }
      if (conf.camera) throw IoError(path, "second camera line", line_no);
      conf.camera = pose_words(w, 1, path, line_no);
    } else {
      throw IoError(path, "unknown keyword '" + std::string(w[0]) + "' (expected bmesh or camera)", line_no);
    }
  }
  return conf;
}

void write_conf(const std::string& path, const ConfFile& conf) {
  std::string out;
  if (conf.camera) {
    out += "camera";
    append_pose(&out, *conf.camera);
  }
  for (const ConfEntry& e : conf.entries) {
    if (e.file.empty() || e.file.find_first_of(" \t\r\n") != std::string::npos) {
      throw IoError(path,
                    "scan file name '" + e.file + "' is empty or has white space, which .conf cannot hold");
    }
    out += "bmesh " + e.file;
    append_pose(&out, e.pose);
  }
  atomic_write_text(path, out);
}

std::vector<std::optional<Eigen::Isometry3d>> match_conf_poses(const ConfFile& conf,
                                                               const std::vector<std::string>& scan_paths,
                                                               const std::vector<std::string>& scan_names) {
  namespace fs = std::filesystem;
  std::vector<std::optional<Eigen::Isometry3d>> poses(scan_paths.size());
  for (size_t i = 0; i < scan_paths.size(); ++i) {
    const fs::path file = fs::path(scan_paths[i]).filename();
    for (const ConfEntry& e : conf.entries) {
      const fs::path entry = fs::path(e.file).filename();
      if (entry == file || entry.stem() == file.stem() || entry.stem().string() == scan_names[i]) {
        poses[i] = e.pose;
        break;
      }
    }
  }
  return poses;
}

}  // namespace s2m
