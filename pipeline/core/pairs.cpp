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

void emit_vector(YAML::Emitter& out, const double* v, int n) {
  out << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < n; ++i) out << exact(v[i]);
  out << YAML::EndSeq;
}

void emit_matrix6(YAML::Emitter& out, const Matrix6d& m) {
  out << YAML::BeginSeq;
  for (int r = 0; r < 6; ++r) {
    out << YAML::Flow << YAML::BeginSeq;
    for (int c = 0; c < 6; ++c) out << exact(m(r, c));
    out << YAML::EndSeq;
  }
  out << YAML::EndSeq;
}

Matrix6d read_matrix6(const YAML::Node& node, const std::string& path, const std::string& where) {
  const int line = node.Mark().is_null() ? 0 : node.Mark().line + 1;
  if (!node.IsSequence() || node.size() != 6) throw IoError(path, where + " must be 6 rows of 6", line);
  Matrix6d m;
  for (int r = 0; r < 6; ++r) {
    if (!node[r].IsSequence() || node[r].size() != 6)
      throw IoError(path, where + " must be 6 rows of 6", line);
    for (int c = 0; c < 6; ++c) m(r, c) = node[r][c].as<double>();
  }
  return m;
}

template <int N>
Eigen::Matrix<double, N, 1> read_vector(const YAML::Node& node, const std::string& path,
                                        const std::string& where) {
  const int line = node.Mark().is_null() ? 0 : node.Mark().line + 1;
  if (!node.IsSequence() || node.size() != N)
    throw IoError(path, where + " must be a list of " + std::to_string(N) + " numbers", line);
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) v[i] = node[i].as<double>();
  return v;
}

}  // namespace

std::string exact_number(double v) { return exact(v); }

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
    if (p.ambiguity > 0) {
      out << YAML::Key << "ambiguity";
      emit_number(out, p.ambiguity);
    }
    if (p.iterations > 0 || !p.termination.empty()) {
      out << YAML::Key << "iterations" << YAML::Value << p.iterations;
      out << YAML::Key << "converged" << YAML::Value << p.converged;
      out << YAML::Key << "termination" << YAML::Value << p.termination;
    }
    if (p.has_information) {
      out << YAML::Key << "information" << YAML::Value;
      emit_matrix6(out, p.information);
    }
    if (p.has_plane_information) {
      out << YAML::Key << "plane_information" << YAML::Value;
      emit_matrix6(out, p.plane_information);
    }
    if (p.constraint.assessed) {
      const PairConstraint& c = p.constraint;
      out << YAML::Key << "degenerate" << YAML::Value << c.degenerate;
      out << YAML::Key << "constraint" << YAML::Value << YAML::BeginMap;
      out << YAML::Key << "translation_ratio";
      emit_number(out, c.translation_ratio);
      out << YAML::Key << "translation_weakest" << YAML::Value;
      emit_vector(out, c.translation_weakest.data(), 3);
      out << YAML::Key << "rotation_ratio";
      emit_number(out, c.rotation_ratio);
      out << YAML::Key << "rotation_weakest" << YAML::Value;
      emit_vector(out, c.rotation_weakest.data(), 3);
      out << YAML::Key << "centre" << YAML::Value;
      emit_vector(out, c.centre.data(), 3);
      out << YAML::EndMap;
      if (!c.weak.empty()) {
        out << YAML::Key << "weak_directions" << YAML::Value << YAML::BeginSeq;
        for (const WeakDirection& w : c.weak) {
          out << YAML::Flow << YAML::BeginMap;
          out << YAML::Key << "kind" << YAML::Value << w.kind;
          out << YAML::Key << "direction" << YAML::Value;
          emit_vector(out, w.direction.data(), 3);
          out << YAML::Key << "ratio";
          emit_number(out, w.ratio);
          out << YAML::Key << "motion" << YAML::Value;
          emit_vector(out, w.motion.data(), 6);
          out << YAML::EndMap;
        }
        out << YAML::EndSeq;
      }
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
  return pairs_from_yaml(root, path);
}

PairsFile pairs_from_yaml(const YAML::Node& root, const std::string& path) {
  if (!root.IsMap() || !root["pairs"] || !root["pairs"].IsSequence()) throw IoError(path, "no 'pairs:' list");
  PairsFile file;
  try {
    file.stage = get_or<std::string>(root, "stage", "");
    file.resolution = get_or<double>(root, "resolution", 0.0);
  } catch (const YAML::Exception& e) {
    // A wrong type here (a list for a number) is malformed content like any pair's.
    throw IoError(path, "bad 'stage' or 'resolution': " + e.msg, e.mark.is_null() ? 0 : e.mark.line + 1);
  }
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
      p.ambiguity = get_or<double>(n, "ambiguity", 0.0);
      p.iterations = get_or<int>(n, "iterations", 0);
      p.converged = get_or<bool>(n, "converged", false);
      p.termination = get_or<std::string>(n, "termination", "");
      if (const YAML::Node info = n["information"]) {
        p.information = read_matrix6(info, path, where + ": information");
        p.has_information = true;
      }
      if (const YAML::Node info = n["plane_information"]) {
        p.plane_information = read_matrix6(info, path, where + ": plane_information");
        p.has_plane_information = true;
      }
      // Files written before the degeneracy test have no constraint: the pair stays unassessed.
      if (const YAML::Node c = n["constraint"]) {
        PairConstraint& k = p.constraint;
        if (!c.IsMap()) throw IoError(path, where + ": constraint must be a map", c.Mark().line + 1);
        k.assessed = true;
        k.degenerate = get_or<bool>(n, "degenerate", false);
        k.translation_ratio = get<double>(c, "translation_ratio", path, where + " constraint");
        k.rotation_ratio = get<double>(c, "rotation_ratio", path, where + " constraint");
        k.translation_weakest =
            read_vector<3>(c["translation_weakest"], path, where + ": translation_weakest");
        k.rotation_weakest = read_vector<3>(c["rotation_weakest"], path, where + ": rotation_weakest");
        k.centre = read_vector<3>(c["centre"], path, where + ": centre");
        if (const YAML::Node list = n["weak_directions"]) {
          if (!list.IsSequence())
            throw IoError(path, where + ": weak_directions must be a list", list.Mark().line + 1);
          for (const YAML::Node& w : list) {
            WeakDirection d;
            d.kind = get<std::string>(w, "kind", path, where + " weak direction");
            if (d.kind != "translation" && d.kind != "rotation")
              throw IoError(
                  path, where + ": weak direction kind must be translation or rotation, got '" + d.kind + "'",
                  w.Mark().line + 1);
            d.direction = read_vector<3>(w["direction"], path, where + ": weak direction");
            d.ratio = get<double>(w, "ratio", path, where + " weak direction");
            d.motion = read_vector<6>(w["motion"], path, where + ": weak direction motion");
            k.weak.push_back(d);
          }
        }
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
