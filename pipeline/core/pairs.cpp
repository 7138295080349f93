#include "pipeline/core/pairs.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"

namespace s2m {

namespace {

// Shortest text that reads back to the same double.
std::string exact(double v) {
  char buf[40];
  for (int precision = 6; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

void emit_number(YAML::Emitter& out, double v) { out << YAML::Value << exact(v); }

template <class T>
T get(const YAML::Node& n, const char* key, const std::string& path, const std::string& where) {
  const YAML::Node v = n[key];
  if (!v) throw IoError(path, where + ": missing '" + key + "'", v.Mark().is_null() ? 0 : v.Mark().line + 1);
  try {
    return v.as<T>();
  } catch (const YAML::Exception&) {
    throw IoError(path, where + ": bad value for '" + key + "'", v.Mark().line + 1);
  }
}

template <class T>
T get_or(const YAML::Node& n, const char* key, T fallback) {
  const YAML::Node v = n[key];
  return v ? v.as<T>() : fallback;
}

}  // namespace

void emit_matrix4(YAML::Emitter& out, const Eigen::Matrix4d& m) {
  out << YAML::BeginSeq;
  for (int r = 0; r < 4; ++r) {
    out << YAML::Flow << YAML::BeginSeq;
    for (int c = 0; c < 4; ++c) out << exact(m(r, c));
    out << YAML::EndSeq;
  }
  out << YAML::EndSeq;
}

Eigen::Matrix4d read_matrix4(const YAML::Node& node, const std::string& path, const std::string& where) {
  const int line = node.Mark().is_null() ? 0 : node.Mark().line + 1;
  if (!node.IsSequence() || node.size() != 4) throw IoError(path, where + ": expected 4 rows of 4 numbers", line);
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    if (!node[r].IsSequence() || node[r].size() != 4) throw IoError(path, where + ": expected 4 rows of 4 numbers", line);
    for (int c = 0; c < 4; ++c) m(r, c) = node[r][c].as<double>();
  }
  return m;
}

std::string pairs_to_yaml(const PairsFile& file) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "stage" << YAML::Value << file.stage;
  out << YAML::Key << "resolution";
  emit_number(out, file.resolution);
  out << YAML::Key << "pairs" << YAML::Value << YAML::BeginSeq;
  for (const PairResult& p : file.pairs) {
    out << YAML::BeginMap;
    out << YAML::Key << "source" << YAML::Value << p.source;
    out << YAML::Key << "target" << YAML::Value << p.target;
    out << YAML::Key << "accepted" << YAML::Value << p.accepted;
    if (!p.reason.empty()) out << YAML::Key << "reason" << YAML::Value << p.reason;
    out << YAML::Key << "method" << YAML::Value << p.method;
    out << YAML::Key << "transform" << YAML::Value;
    emit_matrix4(out, p.transform.matrix());
    out << YAML::Key << "fitness";
    emit_number(out, p.fitness);
    out << YAML::Key << "inlier_rmse";
    emit_number(out, p.inlier_rmse);
    out << YAML::Key << "inliers" << YAML::Value << p.inliers;
    out << YAML::Key << "overlap";
    emit_number(out, p.overlap);
    if (p.iterations > 0 || !p.termination.empty()) {
      out << YAML::Key << "iterations" << YAML::Value << p.iterations;
      out << YAML::Key << "converged" << YAML::Value << p.converged;
      out << YAML::Key << "termination" << YAML::Value << p.termination;
    }
    if (p.has_information) {
      out << YAML::Key << "information" << YAML::Value << YAML::BeginSeq;
      for (int r = 0; r < 6; ++r) {
        out << YAML::Flow << YAML::BeginSeq;
        for (int c = 0; c < 6; ++c) out << exact(p.information(r, c));
        out << YAML::EndSeq;
      }
      out << YAML::EndSeq;
    }
    if (!p.error_trace.empty()) {
      out << YAML::Key << "error_trace" << YAML::Value << YAML::Flow << YAML::BeginSeq;
      for (double e : p.error_trace) out << exact(e);
      out << YAML::EndSeq;
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

void write_pairs(const std::string& path, const PairsFile& file) { atomic_write_text(path, pairs_to_yaml(file)); }

PairsFile read_pairs(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw IoError(path, file_exists(path) ? "cannot open for reading" : "no such file");
  } catch (const YAML::Exception& e) {
    throw IoError(path, "invalid YAML: " + e.msg, e.mark.is_null() ? 0 : e.mark.line + 1);
  }
  if (!root.IsMap() || !root["pairs"] || !root["pairs"].IsSequence()) throw IoError(path, "no 'pairs:' list");
  PairsFile file;
  file.stage = get_or<std::string>(root, "stage", "");
  file.resolution = get_or<double>(root, "resolution", 0.0);
  size_t i = 0;
  for (const YAML::Node& n : root["pairs"]) {
    const std::string where = "pair " + std::to_string(++i);
    PairResult p;
    try {
      p.source = get<std::string>(n, "source", path, where);
      p.target = get<std::string>(n, "target", path, where);
      p.accepted = get<bool>(n, "accepted", path, where);
      p.reason = get_or<std::string>(n, "reason", "");
      p.method = get_or<std::string>(n, "method", "");
      const Eigen::Matrix4d m = read_matrix4(n["transform"], path, where + " transform");
      p.transform.matrix() = m;
      p.fitness = get_or<double>(n, "fitness", 0.0);
      p.inlier_rmse = get_or<double>(n, "inlier_rmse", 0.0);
      p.inliers = get_or<size_t>(n, "inliers", 0);
      p.overlap = get_or<double>(n, "overlap", 0.0);
      p.iterations = get_or<int>(n, "iterations", 0);
      p.converged = get_or<bool>(n, "converged", false);
      p.termination = get_or<std::string>(n, "termination", "");
      if (const YAML::Node info = n["information"]) {
        if (!info.IsSequence() || info.size() != 6) throw IoError(path, where + ": information must be 6 rows of 6");
        for (int r = 0; r < 6; ++r)
          for (int c = 0; c < 6; ++c) p.information(r, c) = info[r][c].as<double>();
        p.has_information = true;
      }
      if (const YAML::Node trace = n["error_trace"]) p.error_trace = trace.as<std::vector<double>>();
    } catch (const YAML::Exception& e) {
      throw IoError(path, where + ": " + e.msg, e.mark.is_null() ? 0 : e.mark.line + 1);
    }
    file.pairs.push_back(std::move(p));
  }
  return file;
}

}  // namespace s2m
