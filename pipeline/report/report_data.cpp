// Gathers the report's numbers from the workspace files, and measures the two things no stage
// writes down: how far each shown point lies from the other scans, and each pair's plane fit under
// the final poses.
#include "pipeline/report/report_data.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>

#include "pipeline/app/manifest.h"
#include "pipeline/app/runner.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/math.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/overlap.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/readable.h"
#include "pipeline/core/robust_stats.h"
#include "pipeline/core/scan_io.h"
#include "scan2mesh/version.h"
#include "stages/global_relaxation/global_relaxation_stage.h"
#include "stages/initial_alignment/initial_alignment_stage.h"
#include "stages/pairwise_icp/pairwise_icp_stage.h"
#include "stages/preprocess/preprocess_stage.h"
#include "stages/surface/decimate.h"
#include "stages/surface/merge.h"
#include "stages/surface/surface_stage.h"

namespace s2m::report {

namespace {

namespace fs = std::filesystem;

// Heat map and plane fit: a point of another scan counts within this many resolutions, with
// normals within 45 degrees (two sides of a thin wall do not overlap).
constexpr double kOverlapResolutions = 2.0;
constexpr float kMinNormalCos = 0.7071f;
// Neighbours searched for one of another scan: enough where a few scans overlap densely.
constexpr int kHeatNeighbors = 16;
// Source points per pair for its plane fit.
constexpr size_t kPlanePoints = 4000;

YAML::Node load_yaml(const std::string& path) {
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw IoError(path, std::string("not readable as YAML: ") + e.what(), e.mark.line + 1);
  }
}

double rotation_angle_deg(const Eigen::Matrix3d& r) {
  const double c = std::clamp((r.trace() - 1) / 2, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

std::string pair_key(const std::string& a, const std::string& b) { return a + "\n" + b; }

std::string utc_now() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M UTC", &tm);
  return buf;
}

void collect_stages(const Project& project, const Workspace& ws, const std::vector<const Stage*>& stages,
                    ReportData* data) {
  const Manifest manifest = read_manifest(ws.manifest());
  for (const StageStatus& s : stage_statuses(project, stages, manifest)) {
    StageRow row;
    row.name = s.stage->name();
    row.state = state_name(s.state);
    row.reason = s.state == StageState::kFailed && s.record ? s.record->message : s.reason;
    if (s.record != nullptr && s.record->status != RecordStatus::kRunning) {
      row.recorded = true;
      row.wall_seconds = s.record->wall_seconds;
      row.cpu_seconds = s.record->cpu_seconds;
      row.peak_rss_mb = s.record->peak_rss_mb;
      row.summary = s.record->summary;
    }
    data->stages.push_back(row);
  }
}

void collect_scans(const Project& project, const Workspace& ws, ReportData* data) {
  for (const ScanEntry& scan : project.scans) {
    ScanRow row;
    row.name = scan.name;
    row.file = fs::path(scan.path).filename().string();
    data->scans.push_back(row);
  }
  const std::string summary = preprocess::preprocess_summary_path(ws);
  if (!file_exists(summary)) {
    data->notes.push_back("no preprocess summary yet: point counts unknown");
    return;
  }
  const YAML::Node root = load_yaml(summary);
  data->resolution = root["resolution"].as<double>(0.0);
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < data->scans.size(); ++i) index[data->scans[i].name] = i;
  for (const YAML::Node& s : root["scans"]) {
    const auto it = index.find(s["name"].as<std::string>(""));
    if (it == index.end()) continue;
    data->scans[it->second].raw_points = s["points_in"].as<size_t>(0) - s["invalid"].as<size_t>(0);
    data->scans[it->second].points = s["points_out"].as<size_t>(0);
  }
}

Eigen::Isometry3d matrix_pose(const YAML::Node& node, const std::string& path, const std::string& where) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.matrix() = read_matrix4(node, path, where);
  return pose;
}

struct GraphEdge {
  double residual_before = -1, residual_after = -1;
  bool pruned = false;
  std::string pruned_by;
};

// poses.yaml: per-scan verdicts and pose change, and the edges' residuals by pair.
std::map<std::string, GraphEdge> collect_relaxation(const Workspace& ws, ReportData* data) {
  std::map<std::string, GraphEdge> edges;
  const std::string path = relax::global_poses_report_path(ws);
  if (!file_exists(path)) {
    data->notes.push_back("no global poses yet: the pose graph, the heat map and the pose changes need them");
    return edges;
  }
  const YAML::Node root = load_yaml(path);
  data->relaxation_start = root["start"].as<std::string>("");
  const std::string fixed = root["fixed_scan"].as<std::string>("");
  std::map<std::string, ScanRow*> by_name;
  for (ScanRow& s : data->scans) by_name[s.name] = &s;
  for (const YAML::Node& p : root["poses"]) {
    const auto it = by_name.find(p["scan"].as<std::string>(""));
    if (it == by_name.end()) continue;
    ScanRow& row = *it->second;
    row.registered = p["registered"].as<bool>(false);
    row.fixed = row.name == fixed;
    row.determined = p["determined"].as<bool>(true);
    row.undetermined = p["undetermined"].as<std::string>("");
    row.translation_std = p["translation_std"].as<double>(-1.0);
    row.rotation_std_deg = p["rotation_std_deg"].as<double>(-1.0);
    if (row.registered && p["pose"] && p["start_pose"]) {
      const Eigen::Isometry3d pose = matrix_pose(p["pose"], path, row.name + " pose");
      const Eigen::Isometry3d start = matrix_pose(p["start_pose"], path, row.name + " start_pose");
      const Eigen::Isometry3d change = start.inverse() * pose;
      row.change_rotation_deg = rotation_angle_deg(change.linear());
      // How far the scan's points near its origin moved: the translation of the pose change seen
      // in the world, start to end.
      row.change_translation = (pose.translation() - start.translation()).norm();
    }
  }
  for (const YAML::Node& e : root["edges"]) {
    GraphEdge edge;
    edge.residual_before = e["residual_before"].as<double>(-1.0);
    edge.residual_after = e["residual_after"].as<double>(-1.0);
    edge.pruned = e["pruned"].as<bool>(false);
    const std::string source = e["source"].as<std::string>(""), target = e["target"].as<std::string>("");
    edges[pair_key(source, target)] = edge;
    for (const std::string& name : {source, target}) {
      const auto it = by_name.find(name);
      if (it == by_name.end()) continue;
      if (!edge.pruned) {
        it->second->residual_before = std::max(it->second->residual_before, edge.residual_before);
        it->second->residual_after = std::max(it->second->residual_after, edge.residual_after);
      }
    }
  }
  for (const YAML::Node& p : root["pruned"]) {
    const auto it = edges.find(pair_key(p["source"].as<std::string>(""), p["target"].as<std::string>("")));
    if (it != edges.end()) it->second.pruned_by = p["by"].as<std::string>("");
  }
  data->pose_graph_edges = edges.size();
  return edges;
}

std::string weak_text(const PairConstraint& c) {
  std::string out;
  for (const WeakDirection& w : c.weak) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s%s along [%.2f %.2f %.2f] (%.1f %%)", out.empty() ? "" : "; ",
                  w.kind.c_str(), w.direction.x(), w.direction.y(), w.direction.z(), 100 * w.ratio);
    out += buf;
  }
  return out;
}

void collect_pairs(const Workspace& ws, const std::map<std::string, GraphEdge>& edges, ReportData* data) {
  std::vector<PairResult> initial, refined;
  if (file_exists(align::initial_pairs_path(ws))) initial = align::read_initial_pairs(ws).pairs;
  if (file_exists(icp::refined_pairs_path(ws))) refined = icp::read_refined_pairs(ws).pairs;
  if (initial.empty() && refined.empty()) {
    data->notes.push_back("no pair results yet");
    return;
  }
  std::map<std::string, const PairResult*> by_key;
  for (const PairResult& r : refined) by_key[pair_key(r.source, r.target)] = &r;
  std::vector<std::string> seen;
  const auto add = [&](const PairResult* coarse, const PairResult* fine) {
    const PairResult& any = fine != nullptr ? *fine : *coarse;
    PairRow row;
    row.source = any.source;
    row.target = any.target;
    if (coarse != nullptr) {
      row.alignment_method = coarse->method;
      row.overlap = coarse->overlap;
    }
    if (fine != nullptr) {
      row.overlap = fine->overlap;
      row.fitness = fine->fitness;
      row.rmse = fine->inlier_rmse;
      row.iterations = fine->iterations;
      row.error_trace = fine->error_trace;
    }
    const auto edge = edges.find(pair_key(row.source, row.target));
    if (edge != edges.end()) {
      row.residual_before = edge->second.residual_before;
      row.residual_after = edge->second.residual_after;
    }
    if (coarse != nullptr && !coarse->accepted && fine == nullptr) {
      row.status = "rejected";
      row.reason = "coarse alignment: " + coarse->reason;
    } else if (fine != nullptr && !fine->accepted) {
      row.status = "rejected";
      row.reason = "ICP: " + fine->reason;
    } else if (edge != edges.end() && edge->second.pruned) {
      row.status = "pruned";
      row.reason = "pose graph (" + (edge->second.pruned_by.empty() ? "residual" : edge->second.pruned_by) +
                   "): disagrees with the other pairs";
    } else if (fine != nullptr && fine->constraint.degenerate) {
      row.status = "degenerate";
      row.weak = weak_text(fine->constraint);
    } else if (fine != nullptr) {
      row.status = "accepted";
    } else {
      row.status = "aligned";  // coarse alignment only: ICP has not run yet
    }
    data->pairs.push_back(row);
  };
  for (const PairResult& c : initial) {
    const auto it = by_key.find(pair_key(c.source, c.target));
    add(&c, it == by_key.end() ? nullptr : it->second);
    if (it != by_key.end()) by_key.erase(it);
  }
  // Pairs ICP refined that the coarse list does not name (implied by the accepted ones).
  for (const PairResult& r : refined) {
    if (by_key.count(pair_key(r.source, r.target)) != 0) add(nullptr, &r);
  }
}

// Every `stride`-th point of the cloud, with normals.
PointCloud every_nth(const PointCloud& cloud, size_t stride) {
  PointCloud out;
  for (size_t i = 0; i < cloud.size(); i += stride) {
    out.points.push_back(cloud.points[i]);
    out.normals.push_back(cloud.normals[i]);
  }
  return out;
}

// The heat map over the merged cloud, and each refined pair's plane fit under the global poses.
void measure_fit(const Project& project, const Workspace& ws, const ReportOptions& options,
                 ReportData* data) {
  if (!file_exists(relax::global_poses_path(ws)) || data->resolution <= 0) return;
  std::vector<std::string> paths, names;
  for (const ScanEntry& s : project.scans) paths.push_back(s.path), names.push_back(s.name);
  const auto poses = match_conf_poses(relax::read_global_poses(ws), paths, names);
  std::vector<PointCloud> clouds(project.scans.size());
  for (size_t i = 0; i < project.scans.size(); ++i) {
    const std::string file = preprocess::preprocessed_cloud_path(ws, project.scans[i].name);
    if (poses[i] && file_exists(file)) clouds[i] = read_point_cloud(file);
  }
  std::vector<std::optional<Eigen::Isometry3d>> usable = poses;
  for (size_t i = 0; i < clouds.size(); ++i)
    if (!clouds[i].has_normals()) usable[i].reset();
  const surface::MergedCloud merged = surface::merge_clouds(clouds, usable);
  if (merged.size() == 0) return;

  // Graph positions: the scanners' positions when every registered scan knows its own, else a
  // stand-in, its points' centroid moved out along their mean normal (the normals face the
  // scanner) by the scene's size: a turntable's views land on a ring around the object.
  std::vector<Eigen::Vector3d> centroid(project.scans.size(), Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d> facing(project.scans.size(), Eigen::Vector3d::Zero());
  std::vector<size_t> count(project.scans.size(), 0);
  Eigen::AlignedBox3d extent;
  for (size_t i = 0; i < merged.size(); ++i) {
    centroid[merged.scan[i]] += merged.points[i].cast<double>();
    facing[merged.scan[i]] += merged.normals[i].cast<double>();
    ++count[merged.scan[i]];
    extent.extend(merged.points[i].cast<double>());
  }
  bool sensors = true;
  for (size_t i = 0; i < project.scans.size(); ++i)
    if (usable[i] && count[i] > 0)
      sensors = sensors && i < merged.sensors.size() && merged.sensors[i].has_value();
  const double size = extent.sizes().norm();
  for (size_t i = 0; i < project.scans.size(); ++i) {
    if (!usable[i] || count[i] == 0) continue;
    const Eigen::Vector3d c = centroid[i] / static_cast<double>(count[i]);
    const Eigen::Vector3d f = facing[i] / static_cast<double>(count[i]);
    data->scans[i].position = sensors ? *merged.sensors[i] : (f.norm() > 0.2 ? c + size * f.normalized() : c);
    data->scans[i].has_position = true;
  }
  // The 3D view frames the 5th to 95th percentile of the points along each axis: an outdoor scan's
  // few far returns would otherwise make the scene a speck in the middle of the view.
  Eigen::AlignedBox3d framed;
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<float> values;
    for (size_t i = 0; i < merged.size(); i += std::max<size_t>(1, merged.size() / 100000))
      values.push_back(merged.points[i][axis]);
    const auto at = [&](double share) {
      const size_t k =
          std::min(values.size() - 1, static_cast<size_t>(share * static_cast<double>(values.size())));
      std::nth_element(values.begin(), values.begin() + static_cast<long>(k), values.end());
      return static_cast<double>(values[k]);
    };
    framed.min()[axis] = at(0.05);
    framed.max()[axis] = at(0.95);
  }
  data->scene_centre = framed.center();
  data->scene_radius = std::max(0.5 * framed.sizes().norm(), 1e-9 * size);

  // Heat map: the shown points, evenly spaced through the merged cloud (scan by scan).
  const double max_distance = kOverlapResolutions * data->resolution;
  const size_t stride =
      std::max<size_t>(1, (merged.size() + options.max_cloud_points - 1) / options.max_cloud_points);
  HeatMap heat;
  std::vector<Eigen::Vector3f> queries;
  for (size_t i = 0; i < merged.size(); i += stride) queries.push_back(merged.points[i]);
  const KdTree tree(merged.points);
  std::vector<int> indices;
  std::vector<float> squared;
  tree.knn_within(queries.data(), queries.size(), kHeatNeighbors, static_cast<float>(max_distance), &indices,
                  &squared, options.threads);
  std::vector<double> magnitudes;
  for (size_t q = 0; q < queries.size(); ++q) {
    const size_t self = q * stride;
    float distance = std::numeric_limits<float>::quiet_NaN();
    for (int k = 0; k < kHeatNeighbors; ++k) {
      const int j = indices[q * kHeatNeighbors + k];
      if (j < 0 || std::sqrt(squared[q * kHeatNeighbors + k]) > max_distance) break;
      if (merged.scan[j] == merged.scan[self]) continue;
      if (merged.normals[j].dot(merged.normals[self]) < kMinNormalCos) continue;
      distance = merged.normals[j].dot(merged.points[self] - merged.points[j]);
      break;
    }
    heat.points.push_back(merged.points[self]);
    heat.scan.push_back(merged.scan[self]);
    heat.distance.push_back(distance);
    if (std::isfinite(distance)) magnitudes.push_back(std::fabs(distance));
  }
  heat.overlapping = magnitudes.size();
  if (!magnitudes.empty()) {
    heat.median = median(magnitudes);
    // The top of the colour scale: the 95th percentile, so a few outliers do not wash it out.
    std::vector<double> sorted = magnitudes;
    const size_t at =
        std::min(sorted.size() - 1, static_cast<size_t>(0.95 * static_cast<double>(sorted.size())));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(at), sorted.end());
    heat.range = sorted[at];
  }
  data->heat = std::move(heat);

  // Plane fit per refined pair, under the global poses.
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < names.size(); ++i) index[names[i]] = i;
  std::map<size_t, std::unique_ptr<KdTree>> trees;
  for (PairRow& row : data->pairs) {
    if (row.fitness < 0) continue;
    const auto s = index.find(row.source), t = index.find(row.target);
    if (s == index.end() || t == index.end() || !usable[s->second] || !usable[t->second]) continue;
    const PointCloud& target = clouds[t->second];
    auto& target_tree = trees[t->second];
    if (!target_tree) target_tree = std::make_unique<KdTree>(target.points);
    const PointCloud source =
        every_nth(clouds[s->second], std::max<size_t>(1, clouds[s->second].size() / kPlanePoints));
    const Eigen::Isometry3d relative = usable[t->second]->inverse() * *usable[s->second];
    const std::vector<double> d = overlap_plane_distances(source, target, *target_tree, relative,
                                                          max_distance, kMinNormalCos, {}, options.threads);
    if (d.empty()) continue;
    double sum = 0;
    std::vector<double> abs;
    for (double v : d) sum += v * v, abs.push_back(std::fabs(v));
    row.plane_rmse = std::sqrt(sum / static_cast<double>(d.size()));
    row.plane_spread = 1.4826 * median(abs);
  }
}

void collect_mesh(const Workspace& ws, const ReportOptions& options, double resolution, ReportData* data) {
  const std::string file = surface::surface_mesh_path(ws);
  if (!file_exists(file)) {
    data->notes.push_back("no surface mesh yet");
    return;
  }
  TriangleMesh mesh = read_mesh(file);
  MeshView view;
  view.file = file;
  view.faces_full = mesh.face_count();
  view.vertices_full = mesh.vertex_count();
  if (mesh.face_count() > options.max_mesh_faces && resolution > 0) {
    surface::DecimateOptions d;
    // A view needs the shape, not the surface's accuracy: the face budget decides, and this bound
    // only keeps a collapse from tearing the outline.
    d.max_error = 10 * resolution;
    d.target_faces = options.max_mesh_faces;
    const surface::DecimateReport r = surface::decimate_mesh(mesh, d);
    if (!r.ran)
      data->notes.push_back("the mesh shown is the full mesh: it could not be decimated (" + r.why + ")");
  }
  for (const auto& v : mesh.vertices) view.vertices.push_back(v.cast<float>());
  view.faces = mesh.faces;
  for (const auto& s : mesh.scalars)
    if (s.name == surface::kDistanceToData) view.quality = s.values;
  data->mesh = std::move(view);
}

void collect_model(const Workspace& ws, ReportData* data) {
  const std::string path = relax::model_fit_path(ws);
  if (!file_exists(path)) return;
  const YAML::Node root = load_yaml(path);
  ModelReport m;
  m.model = root["model"].as<std::string>("");
  m.start = root["start"].as<std::string>("");
  m.fitness = root["fitness"].as<double>(0.0);
  m.rmse = root["rmse"].as<double>(0.0);
  m.icp_iterations = root["icp_iterations"].as<int>(0);
  for (const YAML::Node& s : root["scans"]) {
    m.scans.push_back({s["scan"].as<std::string>(""), s["median"].as<double>(0.0), s["rms"].as<double>(0.0),
                       s["p95"].as<double>(0.0), s["mean_signed"].as<double>(0.0),
                       s["placed"].as<std::string>("set")});
  }
  for (const YAML::Node& s : root["unplaced"]) m.unplaced.push_back(s["scan"].as<std::string>(""));
  data->model = std::move(m);
}

// What a user should look at first, each with the project change that addresses it.
void add_findings(ReportData* data) {
  for (const StageRow& s : data->stages) {
    if (s.state == "failed") {
      data->findings.push_back(
          {"warning", "stage " + s.name + " failed: " + s.reason,
           "fix what the message names and run `scan2mesh run` again: it resumes there"});
    }
  }
  for (const ScanRow& s : data->scans) {
    if (!s.registered && !data->pairs.empty() && !data->relaxation_start.empty()) {
      data->findings.push_back(
          {"warning", "scan " + s.name + " is not registered: no accepted pair joins it to the others",
           "check that it overlaps another scan; name a partner in initial_alignment.pairs, give it a "
           "starting "
           "pose (pose: in its scan entry, or initial_poses), or lower initial_alignment.min_overlap"});
    } else if (s.registered && !s.determined) {
      data->findings.push_back({"warning",
                                "scan " + s.name + " is not determined by its pairs: " + s.undetermined,
                                "its overlaps leave a motion free (a plane, a cylinder, a corridor): add a "
                                "scan that sees structure "
                                "across that direction, or give its pose (pose: in its scan entry)"});
    }
  }
  std::vector<double> spreads;
  for (const PairRow& p : data->pairs)
    if ((p.status == "accepted" || p.status == "degenerate") && p.plane_spread > 0)
      spreads.push_back(p.plane_spread);
  const double typical = spreads.empty() ? 0 : median(spreads);
  std::vector<const PairRow*> worst;
  for (const PairRow& p : data->pairs) {
    if (p.status == "pruned") {
      data->findings.push_back(
          {"note",
           "pair " + p.source + " \u2192 " + p.target + " was pruned from the pose graph (" + p.reason + ")",
           "usually a false match on a symmetric or repeating surface, and then nothing to do; if the two "
           "scans "
           "do overlap there, check the pair in the table (its ICP fit) and, if it is wrong, list it in "
           "initial_alignment.exclude_pairs"});
    }
    if ((p.status == "accepted" || p.status == "degenerate") && typical > 0 && p.plane_spread > 2 * typical)
      worst.push_back(&p);
  }
  std::sort(worst.begin(), worst.end(),
            [](const PairRow* a, const PairRow* b) { return a->plane_spread > b->plane_spread; });
  for (size_t i = 0; i < worst.size() && i < 3; ++i) {
    char ratio[32];
    std::snprintf(ratio, sizeof ratio, "%.1f", worst[i]->plane_spread / typical);
    data->findings.push_back(
        {"warning",
         "pair " + worst[i]->source + " \u2192 " + worst[i]->target + " fits " + ratio +
             " x worse than the typical pair (plane spread " +
             readable_length(worst[i]->plane_spread, data->units) + ", typical " +
             readable_length(typical, data->units) + ")",
         "look at the heat map where the two overlap: a slid pair on a repeating surface, or an object that "
         "moved "
         "between the scans; if the pair is wrong, list it in initial_alignment.exclude_pairs"});
  }
  size_t degenerate = 0;
  for (const PairRow& p : data->pairs) degenerate += p.status == "degenerate";
  if (degenerate > 0) {
    data->findings.push_back(
        {"note", std::to_string(degenerate) + " accepted pair(s) leave a motion unconstrained (degenerate)",
         "the pose graph holds them along the free motion by the other pairs; if a scan ends "
         "undetermined, add overlap across that direction"});
  }
  if (data->model && !data->model->scans.empty()) {
    // A scan whose median deviation is over 3 x the scans' typical one: the object differs from
    // the model there, or the scan is misplaced.
    std::vector<double> medians;
    for (const ModelDeviation& m : data->model->scans) medians.push_back(m.median);
    const double typical = median(medians);
    for (const ModelDeviation& m : data->model->scans) {
      if (!(typical > 0) || m.median <= 3 * typical) continue;
      char ratio[32];
      std::snprintf(ratio, sizeof ratio, "%.1f", m.median / typical);
      data->findings.push_back({"warning",
                                "scan " + m.scan + " deviates from the model " + ratio +
                                    " x more than the typical scan (median " +
                                    readable_length(m.median, data->units) + ", typical " +
                                    readable_length(typical, data->units) + ")",
                                "the object differs from the model where this scan sees it, or the scan is "
                                "misplaced: compare its pairs "
                                "in the table and the heat map"});
    }
  }
  if (data->findings.empty() && !data->pairs.empty()) {
    data->findings.push_back({"note",
                              "nothing stands out: every scan is registered and determined, no pair fits "
                              "more than twice worse than the typical one",
                              ""});
  }
}

}  // namespace

ReportData collect_report(const Project& project, const Workspace& ws,
                          const std::vector<const Stage*>& stages, const ReportOptions& options) {
  ReportData data;
  data.project_name = project.name;
  data.project_file = project.file;
  data.workspace = ws.root();
  data.units = project.units;
  data.version = kVersion;
  data.generated = utc_now();
  collect_stages(project, ws, stages, &data);
  // A field of the wrong shape (a list where a map belongs) throws from yaml-cpp: name the file.
  const auto guarded = [](const std::string& path, const auto& read) {
    try {
      return read();
    } catch (const YAML::Exception& e) {
      throw IoError(path, std::string("unexpected content: ") + e.what(), e.mark.line + 1);
    }
  };
  guarded(preprocess::preprocess_summary_path(ws), [&] {
    collect_scans(project, ws, &data);
    return 0;
  });
  const auto edges =
      guarded(relax::global_poses_report_path(ws), [&] { return collect_relaxation(ws, &data); });
  collect_pairs(ws, edges, &data);
  measure_fit(project, ws, options, &data);
  collect_mesh(ws, options, data.resolution, &data);
  guarded(relax::model_fit_path(ws), [&] {
    collect_model(ws, &data);
    return 0;
  });
  if (options.evaluate && !project.ground_truth_file.empty() && !data.pairs.empty()) {
    data.registration_evaluation = evaluate_registration(project, ws);
    if (data.mesh && file_exists(relax::global_poses_path(ws))) {
      MeshEvaluationOptions m;
      m.seed = project.seed;
      m.threads = options.threads;
      data.mesh_evaluation = evaluate_mesh(project, ws, read_mesh(data.mesh->file), data.mesh->file, m);
    }
  }
  add_findings(&data);
  return data;
}

}  // namespace s2m::report
