#include "pipeline/app/evaluate.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>

#include "pipeline/core/conf.h"
#include "pipeline/core/coordinate_offset.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/math.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/overlap.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/scan_io.h"
#include "pipeline/core/spanning_tree.h"
#include "pipeline/core/units.h"
#include "stages/global_relaxation/global_relaxation_stage.h"
#include "stages/initial_alignment/initial_alignment_stage.h"
#include "stages/pairwise_icp/pairwise_icp_stage.h"
#include "stages/preprocess/preprocess_stage.h"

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

// Ground-truth pose of each scan, matched by file name (with or without extension) or scan name,
// moved into the local frame the workspace works in (the .conf is between file frames).
std::vector<std::optional<Eigen::Isometry3d>> ground_truth(const Project& project) {
  auto truth =
      match_conf_poses(read_conf(project.ground_truth_file), scan_paths(project), scan_names(project));
  if (project.coordinate_offset.given) {
    const Eigen::Vector3d offset = preprocess::read_preprocess_offset(Workspace(project.workspace));
    for (auto& t : truth)
      if (t) t = pose_to_local(*t, offset);
  }
  return truth;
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

// Samples of a mesh's surface as float points (the precision of every point cloud we hold).
std::vector<Eigen::Vector3f> surface_samples(const TriangleMesh& mesh, const MeshEvaluationOptions& options) {
  const std::vector<Eigen::Vector3d> samples = sample_mesh_surface(mesh, options.samples, options.seed);
  std::vector<Eigen::Vector3f> out(samples.size());
  for (size_t i = 0; i < samples.size(); ++i) out[i] = samples[i].cast<float>();
  return out;
}

void emit_distances(YAML::Emitter& out, const char* key, const DistanceStats& s, double within) {
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "count"
      << YAML::Value << s.count << YAML::Key << "mean" << YAML::Value << s.mean << YAML::Key << "median"
      << YAML::Value << s.median << YAML::Key << "p95" << YAML::Value << s.p95 << YAML::Key << "max"
      << YAML::Value << s.max << YAML::Key << "within_tolerance" << YAML::Value << within << YAML::EndMap;
}

void emit_comparison(YAML::Emitter& out, const char* key, const MeshComparison& c) {
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "against" << YAML::Value << c.against;
  out << YAML::Key << "reference_points" << YAML::Value << c.reference_points;
  emit_distances(out, "accuracy", c.metrics.accuracy, c.metrics.accuracy_within);
  emit_distances(out, "completeness", c.metrics.completeness, c.metrics.completeness_within);
  out << YAML::EndMap;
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
  for (const std::string& f : {icp::refined_pairs_path(ws), align::initial_pairs_path(ws)}) {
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
  const std::string global = relax::global_poses_path(ws);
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
  for (const auto& n : names)
    have_clouds = have_clouds && file_exists(preprocess::preprocessed_cloud_path(ws, n));
  if (have_clouds) {
    for (const auto& n : names)
      clouds.push_back(read_point_cloud(preprocess::preprocessed_cloud_path(ws, n)));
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
      const bool both_placed = estimate[si_index] && estimate[ti_index];
      if (e.true_overlap >= kSpreadMinOverlap && both_placed && clouds[si_index].has_normals() &&
          clouds[ti_index].has_normals()) {
        const Eigen::Isometry3d s = estimate[ti_index]->inverse() * *estimate[si_index];
        e.spread_estimate =
            overlap_spread(clouds[si_index], clouds[ti_index], *trees[ti_index], s, 2.0 * ev.resolution, 45, 0).spread;
        e.spread_truth =
            overlap_spread(clouds[si_index], clouds[ti_index], *trees[ti_index], t, 2.0 * ev.resolution, 45, 0).spread;
        ++ev.spread.pairs;
        ev.spread.estimate_sum += e.spread_estimate;
        ev.spread.truth_sum += e.spread_truth;
        if (e.spread_estimate < e.spread_truth) ++ev.spread.estimate_lower;
      }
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
  out << YAML::Key << "overlap_spread" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "pairs"
      << YAML::Value << ev.spread.pairs << YAML::Key << "estimate_sum" << YAML::Value << ev.spread.estimate_sum
      << YAML::Key << "truth_sum" << YAML::Value << ev.spread.truth_sum << YAML::Key << "estimate_lower"
      << YAML::Value << ev.spread.estimate_lower << YAML::EndMap;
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
        << p.translation << YAML::Key << "true_overlap" << YAML::Value << p.true_overlap;
    if (p.spread_estimate >= 0) {
      out << YAML::Key << "spread_estimate" << YAML::Value << p.spread_estimate << YAML::Key << "spread_truth"
          << YAML::Value << p.spread_truth;
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

namespace {

// Every scan file as read (before any preprocessing), in the workspace's local frame.
std::vector<PointCloud> read_raw_scans(const Project& project) {
  const Eigen::Vector3d offset = project.coordinate_offset.given
                                     ? preprocess::read_preprocess_offset(Workspace(project.workspace))
                                     : Eigen::Vector3d::Zero();
  std::vector<PointCloud> clouds;
  for (const ScanEntry& scan : project.scans) clouds.push_back(read_point_cloud(scan.path, offset));
  return clouds;
}

// Every finite point of the scans that have a pose, mapped by it.
std::vector<Eigen::Vector3f> posed_points(const std::vector<PointCloud>& clouds,
                                          const std::vector<std::optional<Eigen::Isometry3d>>& poses) {
  std::vector<Eigen::Vector3f> points;
  for (size_t i = 0; i < clouds.size(); ++i) {
    if (!poses[i]) continue;
    const Eigen::Isometry3f pose = poses[i]->cast<float>();
    for (const Eigen::Vector3f& p : clouds[i].points) {
      if (p.allFinite()) points.push_back(pose * p);
    }
  }
  return points;
}

// The ground-truth poses, every scan having one (StageError otherwise).
std::vector<std::optional<Eigen::Isometry3d>> complete_ground_truth(const Project& project) {
  if (project.ground_truth_file.empty())
    throw StageError("evaluate", "the project names no ground_truth .conf");
  const auto truth = ground_truth(project);
  for (size_t i = 0; i < project.scans.size(); ++i) {
    if (!truth[i]) {
      throw StageError("evaluate", "ground truth " + project.ground_truth_file + " has no pose for scan " +
                                       project.scans[i].name);
    }
  }
  return truth;
}

// The global poses matched to the scans (StageError without them).
std::vector<std::optional<Eigen::Isometry3d>> global_poses(const Project& project, const Workspace& ws) {
  const std::string global = relax::global_poses_path(ws);
  if (!file_exists(global))
    throw StageError("evaluate", "no global poses in the workspace: run global_relaxation first");
  return match_conf_poses(read_conf(global), scan_paths(project), scan_names(project));
}

size_t posed_count(const std::vector<std::optional<Eigen::Isometry3d>>& poses) {
  return static_cast<size_t>(
      std::count_if(poses.begin(), poses.end(), [](const auto& e) { return e.has_value(); }));
}

}  // namespace

std::vector<Eigen::Vector3f> ground_truth_points(const Project& project) {
  const auto truth = complete_ground_truth(project);
  return posed_points(read_raw_scans(project), truth);
}

std::vector<Eigen::Vector3f> registered_points(const Project& project, const Workspace& ws,
                                               size_t* scans_used) {
  const auto estimate = global_poses(project, ws);
  if (scans_used != nullptr) *scans_used = posed_count(estimate);
  return posed_points(read_raw_scans(project), estimate);
}

// The default tolerance is at least this many times the scans' measured noise.
constexpr double kNoiseTolerance = 2.0;

double default_mesh_tolerance(const Project& project, const Workspace& ws, std::string* rule) {
  if (const std::optional<double> metres = metres_per_unit(project.units)) {
    // 1 mm, unless the scans' own noise is coarser (LiDAR: centimetres): a surface cannot be
    // held to less than its data resolve.
    const double mm = 0.001 / *metres;
    double noise = 0;
    if (file_exists(preprocess::preprocess_summary_path(ws))) {
      try {
        noise = YAML::LoadFile(preprocess::preprocess_summary_path(ws))["noise"].as<double>(0.0);
      } catch (const YAML::Exception&) {
        noise = 0;  // an old summary without it: the fixed rule
      }
    }
    if (kNoiseTolerance * noise > mm) {
      if (rule != nullptr) *rule = "2 x the scans' noise (coarser than 1 mm)";
      return kNoiseTolerance * noise;
    }
    if (rule != nullptr) *rule = "1 mm (units: " + project.units + ")";
    return mm;
  }
  if (!file_exists(preprocess::preprocess_summary_path(ws))) {
    throw StageError("evaluate",
                     "units '" + project.units +
                         "' are not a known length unit and the workspace has no preprocess resolution: "
                         "give --tolerance");
  }
  const double resolution = preprocess::read_preprocess_resolution(ws);
  if (rule != nullptr) *rule = "2 x resolution (units '" + project.units + "' are not a known length unit)";
  return 2.0 * resolution;
}

// The mesh moved from the frame of the global poses into the ground truth's frame.
TriangleMesh in_ground_truth_frame(const Project& project, const Workspace& ws, const TriangleMesh& mesh) {
  const std::string global = relax::global_poses_path(ws);
  if (!file_exists(global)) throw StageError("evaluate", "the mesh has no global poses beside it: run global_relaxation first");
  const auto estimate = match_conf_poses(read_conf(global), scan_paths(project), scan_names(project));
  const auto truth = ground_truth(project);
  for (size_t i = 0; i < estimate.size(); ++i) {
    if (!estimate[i] || !truth[i]) continue;
    const Eigen::Isometry3d to_truth = *truth[i] * estimate[i]->inverse();
    TriangleMesh out = mesh;
    for (auto& v : out.vertices) v = to_truth * v;
    for (auto& n : out.normals) n = to_truth.linear() * n;
    return out;
  }
  throw StageError("evaluate", "no scan has both a global pose and a ground-truth pose");
}

MeshEvaluation evaluate_mesh(const Project& project, const Workspace& ws, const TriangleMesh& estimated_mesh,
                             const std::string& mesh_file, const MeshEvaluationOptions& options) {
  MeshEvaluation ev;
  ev.mesh_file = mesh_file;
  ev.vertices = estimated_mesh.vertex_count();
  ev.faces = estimated_mesh.face_count();
  if (options.tolerance) {
    if (!(*options.tolerance > 0) || !std::isfinite(*options.tolerance)) {
      throw StageError("evaluate", "tolerance must be a positive distance");
    }
    ev.tolerance = *options.tolerance;
    ev.tolerance_rule = "given";
  } else {
    ev.tolerance = default_mesh_tolerance(project, ws, &ev.tolerance_rule);
  }
  MeshMetricsOptions metrics_options;
  metrics_options.samples = options.samples;
  metrics_options.seed = options.seed;
  metrics_options.tolerance = ev.tolerance;

  // The mesh is in the estimated world frame (the fixed scan's), the references in the ground
  // truth's: map one onto the other through the first scan that has both poses, as the
  // registration errors are taken relative to the first scan.
  const TriangleMesh mesh = in_ground_truth_frame(project, ws, estimated_mesh);
  // The scan files are read once for both comparisons.
  const auto truth = complete_ground_truth(project);
  const auto estimate = global_poses(project, ws);
  const std::vector<PointCloud> raw = read_raw_scans(project);
  const std::vector<Eigen::Vector3f> reference = posed_points(raw, truth);
  ev.scans.against = std::to_string(project.scans.size()) + " scans under the ground-truth poses (" +
                     project.ground_truth_file + ")";
  ev.scans.reference_points = reference.size();
  ev.scans.metrics = mesh_metrics(mesh, reference, metrics_options, options.threads);
  const size_t registered = posed_count(estimate);
  const std::vector<Eigen::Vector3f> own = posed_points(raw, estimate);
  ev.registered_scans.against =
      std::to_string(registered) + " scans under the global poses (" + relax::global_poses_path(ws) + ")";
  ev.registered_scans.reference_points = own.size();
  ev.registered_scans.metrics = mesh_metrics(estimated_mesh, own, metrics_options, options.threads);

  if (!project.reference_mesh_file.empty()) {
    const TriangleMesh ref = read_mesh(project.reference_mesh_file);
    // Both surfaces sampled by area: vertices would weigh dense regions more, and a reference
    // mesh may hold vertices no face uses.
    const std::vector<Eigen::Vector3f> ours = surface_samples(mesh, options);
    const std::vector<Eigen::Vector3f> theirs = surface_samples(ref, options);
    MeshComparison c;
    c.against = "reference mesh " + project.reference_mesh_file;
    c.reference_points = theirs.size();
    std::vector<double> accuracy = distances_to_mesh(ref, ours, options.threads);
    std::vector<double> completeness = distances_to_mesh(mesh, theirs, options.threads);
    c.metrics.accuracy_within = share_at_most(accuracy, ev.tolerance);
    c.metrics.completeness_within = share_at_most(completeness, ev.tolerance);
    c.metrics.accuracy = distance_stats(std::move(accuracy));
    c.metrics.completeness = distance_stats(std::move(completeness));
    ev.reference_mesh = c;
  }
  return ev;
}

std::string mesh_evaluation_to_yaml(const MeshEvaluation& ev) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "mesh" << YAML::Value << ev.mesh_file;
  out << YAML::Key << "vertices" << YAML::Value << ev.vertices;
  out << YAML::Key << "faces" << YAML::Value << ev.faces;
  out << YAML::Key << "tolerance" << YAML::Value << ev.tolerance;
  out << YAML::Key << "tolerance_rule" << YAML::Value << ev.tolerance_rule;
  emit_comparison(out, "scans", ev.scans);
  emit_comparison(out, "registered_scans", ev.registered_scans);
  if (ev.reference_mesh) emit_comparison(out, "reference_mesh", *ev.reference_mesh);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace s2m
