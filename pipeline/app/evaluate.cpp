#include "pipeline/app/evaluate.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <filesystem>
#include <memory>

#include "pipeline/core/conf.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/scan_io.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/pose_graph.h"

namespace fs = std::filesystem;

namespace s2m {

namespace {

std::vector<std::string> scan_paths(const Project& project) {
  std::vector<std::string> paths;
  for (const auto& s : project.scans) paths.push_back(s.path);
  return paths;
}

std::vector<std::string> scan_names(const Project& project) {
  std::vector<std::string> names;
  for (const auto& s : project.scans) names.push_back(s.name);
  return names;
}

// Ground-truth pose of each scan, matched by file name (with or without extension) or scan name.
std::vector<std::optional<Eigen::Isometry3d>> ground_truth(const Project& project) {
  return match_conf_poses(read_conf(project.ground_truth_file), scan_paths(project), scan_names(project));
}

ErrorStats stats(std::vector<double> v) {
  ErrorStats s;
  s.count = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.max = v.back();
  s.median = v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  return s;
}

void emit_stats(YAML::Emitter& out, const char* key, const ErrorStats& s) {
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "count" << YAML::Value
      << s.count << YAML::Key << "median" << YAML::Value << s.median << YAML::Key << "max" << YAML::Value << s.max
      << YAML::EndMap;
}

}  // namespace

RegistrationEvaluation evaluate_registration(const Project& project, const Workspace& ws) {
  if (project.ground_truth_file.empty()) throw StageError("evaluate", "the project names no ground_truth .conf");
  RegistrationEvaluation ev;
  for (const char* stage : {"pairwise_icp", "initial_alignment"}) {
    const std::string f = ws.file(stage, "pairs.yaml");
    if (file_exists(f)) {
      ev.pairs_from = f;
      break;
    }
  }
  if (ev.pairs_from.empty()) throw StageError("evaluate", "no pair results in the workspace yet: run the registration stages first");
  const PairsFile pairs = read_pairs(ev.pairs_from);
  ev.resolution = pairs.resolution;

  const std::vector<std::string> names = scan_names(project);
  const auto truth = ground_truth(project);
  for (size_t i = 0; i < names.size(); ++i) {
    if (!truth[i]) throw StageError("evaluate", "ground truth " + project.ground_truth_file + " has no pose for scan " + names[i]);
  }

  // Poses: the global ones once that stage exists, else the spanning tree of the pair results.
  std::vector<std::optional<Eigen::Isometry3d>> estimate;
  const std::string global = ws.file("global_relaxation", "poses.conf");
  if (file_exists(global)) {
    ev.poses_from = global;
    estimate = match_conf_poses(read_conf(global), scan_paths(project), names);
  } else {
    ev.poses_from = ev.pairs_from + " (spanning tree of the accepted pairs)";
    estimate = spanning_tree_poses(static_cast<int>(names.size()), edges_from_pairs(pairs.pairs, names), 0).poses;
  }

  // Per scan, relative to the first scan: E_i = P0^-1 Pi for truth and estimate alike.
  std::vector<double> rot, trans;
  for (size_t i = 0; i < names.size(); ++i) {
    ScanPoseError e;
    e.scan = names[i];
    e.registered = estimate[i].has_value() && estimate[0].has_value();
    if (e.registered) {
      const Eigen::Isometry3d t = truth[0]->inverse() * *truth[i];
      const Eigen::Isometry3d s = estimate[0]->inverse() * *estimate[i];
      const Eigen::Isometry3d d = t.inverse() * s;
      e.rotation_deg = rotation_angle_deg(d.linear());
      e.translation = (s.translation() - t.translation()).norm();
      if (i > 0) {
        rot.push_back(e.rotation_deg);
        trans.push_back(e.translation);
      }
    }
    ev.scans.push_back(e);
  }
  ev.scan_rotation = stats(rot);
  ev.scan_translation = stats(trans);

  // True overlap of each pair from the preprocessed clouds, when they are there.
  std::vector<PointCloud> clouds;
  bool have_clouds = ev.resolution > 0;
  for (const auto& n : names) have_clouds = have_clouds && file_exists(ws.file("preprocess", n + ".ply"));
  if (have_clouds) {
    for (const auto& n : names) clouds.push_back(read_point_cloud(ws.file("preprocess", n + ".ply")));
  }
  std::vector<std::unique_ptr<KdTree>> trees(names.size());

  rot.clear();
  trans.clear();
  for (const PairResult& p : pairs.pairs) {
    const auto si = std::find(names.begin(), names.end(), p.source);
    const auto ti = std::find(names.begin(), names.end(), p.target);
    if (si == names.end() || ti == names.end()) continue;
    PairPoseError e;
    e.source = p.source;
    e.target = p.target;
    e.accepted = p.accepted;
    // True source -> target: P_t^-1 P_s.
    const Eigen::Isometry3d t = truth[ti - names.begin()]->inverse() * *truth[si - names.begin()];
    e.rotation_deg = rotation_angle_deg((t.inverse() * p.transform).linear());
    e.translation = (p.transform.translation() - t.translation()).norm();
    if (have_clouds) {
      const size_t si_index = si - names.begin(), ti_index = ti - names.begin();
      if (!trees[ti_index]) trees[ti_index] = std::make_unique<KdTree>(clouds[ti_index].points);
      e.true_overlap = share_within(clouds[si_index].points, t, *trees[ti_index], 2.0 * ev.resolution, 0);
    }
    if (e.accepted) {
      rot.push_back(e.rotation_deg);
      trans.push_back(e.translation);
    }
    ev.pairs.push_back(e);
  }
  ev.pair_rotation = stats(rot);
  ev.pair_translation = stats(trans);
  return ev;
}

std::string evaluation_to_yaml(const RegistrationEvaluation& ev) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "poses_from" << YAML::Value << ev.poses_from;
  out << YAML::Key << "pairs_from" << YAML::Value << ev.pairs_from;
  out << YAML::Key << "resolution" << YAML::Value << ev.resolution;
  emit_stats(out, "scan_rotation_deg", ev.scan_rotation);
  emit_stats(out, "scan_translation", ev.scan_translation);
  emit_stats(out, "pair_rotation_deg", ev.pair_rotation);
  emit_stats(out, "pair_translation", ev.pair_translation);
  out << YAML::Key << "scans" << YAML::Value << YAML::BeginSeq;
  for (const auto& s : ev.scans) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "scan" << YAML::Value << s.scan << YAML::Key << "registered"
        << YAML::Value << s.registered;
    if (s.registered) {
      out << YAML::Key << "rotation_deg" << YAML::Value << s.rotation_deg << YAML::Key << "translation" << YAML::Value
          << s.translation;
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "pairs" << YAML::Value << YAML::BeginSeq;
  for (const auto& p : ev.pairs) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "source" << YAML::Value << p.source << YAML::Key << "target"
        << YAML::Value << p.target << YAML::Key << "accepted" << YAML::Value << p.accepted << YAML::Key
        << "rotation_deg" << YAML::Value << p.rotation_deg << YAML::Key << "translation" << YAML::Value
        << p.translation << YAML::Key << "true_overlap" << YAML::Value << p.true_overlap << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace s2m
