#include "stages/global_relaxation/global_relaxation_stage.h"

#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <filesystem>
#include <optional>

#include "config/schema.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/coordinate_offset.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/pairs.h"
#include "stages/global_relaxation/model_fit.h"
#include "stages/global_relaxation/pose_graph.h"
#include "stages/pairwise_icp/pairwise_icp_stage.h"
#include "stages/preprocess/preprocess_stage.h"

namespace fs = std::filesystem;

namespace s2m::relax {

namespace {


class GlobalRelaxationStage : public Stage {
 public:
  const std::string& name() const override { return name_; }
  const SectionSchema& schema() const override { return relax::relax_schema(); }
  bool uses_prior_poses() const override { return true; }

  void check(const Project& project, IssueList* issues) const override {
    const YAML::Node section = project.stage_section(name_);
    const relax::RelaxOptions options = relax::relax_schema().decode_or_throw(section, project.file);
    add_check_issue(section, "stages." + name_, [&] { relax::check_options(options); }, issues);
    if (!options.fixed_scan.empty() && project.scan_index(options.fixed_scan) < 0) {
      std::vector<std::string> names;
      for (const auto& s : project.scans) names.push_back(s.name);
      issues->add(section["fixed_scan"], "stages." + name_ + ".fixed_scan: no scan is named '" + options.fixed_scan +
                                             "'" + did_you_mean(options.fixed_scan, names));
    }
  }

  std::vector<std::string> inputs(const Project& project, const Workspace& ws) const override {
    // The clouds are read only by multiview ICP, but inputs may not depend on the options.
    std::vector<std::string> in = preprocess::preprocess_outputs(project, ws);
    in.push_back(icp::refined_pairs_path(ws));
    if (!project.model_file.empty()) in.push_back(project.model_file);
    return in;
  }

  std::vector<std::string> outputs(const Project& project, const Workspace& ws) const override {
    if (!project.model_file.empty())
      return {global_poses_report_path(ws), global_poses_path(ws), model_fit_path(ws)};
    return {global_poses_report_path(ws), global_poses_path(ws)};
  }

  void run(StageContext& ctx) const override {
    const Workspace& ws = *ctx.workspace;
    const Project project = preprocess::without_skipped_scans(*ctx.project, ws);
    const relax::RelaxOptions options =
        relax::relax_schema().decode_or_throw(project.stage_section(name_), project.file);
    relax::check_options(options);
    const double resolution = preprocess::read_preprocess_resolution(ws);
    const PairsFile pairs = icp::read_refined_pairs(ws);
    std::vector<std::string> names;
    for (const auto& s : project.scans) names.push_back(s.name);
    const relax::PoseGraph graph = relax::graph_from_pairs(pairs.pairs, names, options, resolution);

    // Start from the project's poses when it gives one for every scan, else the spanning tree.
    std::vector<Eigen::Isometry3d> initial;
    bool all_given = true;
    for (const auto& s : project.scans) all_given = all_given && s.initial_pose.has_value();
    if (all_given) {
      // The project's poses are between file frames; the scans were read in the local one.
      const Eigen::Vector3d offset = preprocess::read_preprocess_offset(*ctx.workspace);
      for (const auto& s : project.scans) initial.push_back(pose_to_local(*s.initial_pose, offset));
    }
    ctx.cancel->check();
    relax::RelaxResult r = relax::relax(graph, options, initial, ctx.threads);

    std::optional<relax::MultiviewResult> multiview;
    const double spacing = preprocess::read_preprocess_spacing(ws);
    // The clouds are read once, for multiview ICP and the model fit, and only when one of them runs.
    const bool run_multiview = relax::multiview_runs(options.multiview_icp, resolution, spacing);
    std::vector<PointCloud> clouds;
    if (run_multiview || !project.model_file.empty())
      clouds = preprocess::read_preprocessed_clouds(project, ws);
    if (run_multiview) {
      const relax::ResolvedMultiviewOptions settings = relax::resolve_multiview(options, resolution);
      std::vector<const PointCloud*> refs;
      for (const PointCloud& c : clouds) refs.push_back(&c);
      multiview = relax::multiview_icp(refs, r.poses, r.fixed, settings, ctx.threads, ctx.cancel);
    }
    std::vector<std::optional<Eigen::Isometry3d>> poses = multiview ? multiview->poses : r.poses;

    write_poses_yaml(global_poses_report_path(ws), project, graph, r, multiview ? &*multiview : nullptr,
                     all_given);
    if (!project.model_file.empty()) {
      // The model is in the scan files' frame; the scans were read in the local one.
      TriangleMesh model = read_mesh(project.model_file);
      const Eigen::Vector3d offset = preprocess::read_preprocess_offset(ws);
      for (auto& v : model.vertices) v -= offset;
      // Given poses place the fixed scan's frame in theirs, which a model given with them shares.
      std::optional<Eigen::Isometry3d> given;
      if (all_given) given = initial[r.fixed];
      const relax::ModelFit fit =
          relax::fit_to_model(clouds, names, poses, model, given, resolution, project.seed, ctx.threads,
                              options.model_fit == relax::ModelFitMode::kPerScan, ctx.cancel);
      poses = fit.poses;
      write_model_yaml(model_fit_path(ws), project, fit);
      ctx.summary.push_back(fit.brief());
      ctx.metrics["model_icp_iterations"] = fit.icp_iterations;
    }
    ConfFile conf;
    for (size_t i = 0; i < names.size(); ++i) {
      if (poses[i])
        conf.entries.push_back(ConfEntry{fs::path(project.scans[i].path).filename().string(), *poses[i]});
    }
    write_conf(global_poses_path(ws), conf);

    ctx.metrics["linear_solver"] = r.linear_solver;
    ctx.metrics["sparse_library"] = r.sparse_library;
    ctx.metrics["initial_cost"] = r.initial_cost;
    ctx.metrics["final_cost"] = r.final_cost;
    ctx.metrics["iterations"] = r.iterations;
    ctx.metrics["solves"] = r.solves.size();
    ctx.metrics["solver_seconds"] = r.seconds;
    ctx.metrics["edges"] = graph.edges.size();
    ctx.metrics["pruned"] = r.pruned.size();
    ctx.metrics["converged"] = r.converged;
    ctx.summary.push_back(r.brief());
    if (multiview) {
      const relax::MultiviewResult& m = *multiview;
      YAML::Node mv;
      mv["rounds"] = m.rounds.size();
      mv["pairs"] = m.pairs;
      mv["rms_before"] = m.rms_before;
      mv["rms_after"] = m.rms_after;
      mv["correspondences_before"] = m.correspondences_before;
      mv["correspondences_after"] = m.correspondences_after;
      mv["converged"] = m.converged;
      mv["seconds"] = m.seconds;  // times go to the metrics only: poses.yaml is the same on every run
      mv["unrefined"] = m.unrefined.size();
      ctx.metrics["multiview_icp"] = mv;
      std::string line = m.brief();
      if (options.multiview_icp == relax::MultiviewMode::kAuto) {
        char why[120];
        std::snprintf(why, sizeof why, " (auto: noise-limited scans, resolution %.3g > spacing %.3g)",
                      resolution, spacing);
        line += why;
      }
      ctx.summary.push_back(line);
    }
    // Scans the data do not determine, with the direction and the std.
    size_t undetermined = 0;
    for (size_t i = 0; i < r.uncertainty.size(); ++i) {
      const relax::PoseUncertainty& u = r.uncertainty[i];
      if (u.determined) continue;
      ++undetermined;
      ctx.summary.push_back("scan " + names[i] + ": undetermined " + u.why);
    }
    if (!r.covariance_message.empty()) ctx.summary.push_back(r.covariance_message);
    ctx.metrics["undetermined"] = undetermined;
    ctx.metrics["priors"] = r.priors;
    if (!r.disconnected.empty()) {
      std::string list;
      for (int d : r.disconnected) list += (list.empty() ? "" : ", ") + names[d];
      ctx.summary.push_back("not connected (no pose): " + list);
    }
  }

 private:
  static void write_poses_yaml(const std::string& path, const Project& project, const relax::PoseGraph& graph,
                               const relax::RelaxResult& r, const relax::MultiviewResult* multiview,
                               bool started_from_given) {
    const std::vector<std::optional<Eigen::Isometry3d>>& poses = multiview ? multiview->poses : r.poses;
    YAML::Emitter out;
    out << YAML::BeginMap;
    out << YAML::Key << "fixed_scan" << YAML::Value << graph.scans[r.fixed];
    out << YAML::Key << "start" << YAML::Value << (started_from_given ? "given poses" : "spanning tree");
    out << YAML::Key << "solver" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "linear_solver" << YAML::Value << r.linear_solver;
    out << YAML::Key << "sparse_library" << YAML::Value << r.sparse_library;
    out << YAML::Key << "initial_cost" << YAML::Value << r.initial_cost;
    out << YAML::Key << "final_cost" << YAML::Value << r.final_cost;
    out << YAML::Key << "iterations" << YAML::Value << r.iterations;
    out << YAML::Key << "converged" << YAML::Value << r.converged;
    out << YAML::Key << "message" << YAML::Value << r.message;
    out << YAML::EndMap;
    out << YAML::Key << "multiview_icp" << YAML::Value;
    if (multiview) {
      const relax::MultiviewResult& m = *multiview;
      out << YAML::BeginMap;
      out << YAML::Key << "rms_before" << YAML::Value << m.rms_before;
      out << YAML::Key << "rms_after" << YAML::Value << m.rms_after;
      out << YAML::Key << "correspondences_before" << YAML::Value << m.correspondences_before;
      out << YAML::Key << "correspondences_after" << YAML::Value << m.correspondences_after;
      out << YAML::Key << "pairs" << YAML::Value << m.pairs;
      out << YAML::Key << "converged" << YAML::Value << m.converged;
      out << YAML::Key << "linear_solver" << YAML::Value << m.linear_solver;
      out << YAML::Key << "sparse_library" << YAML::Value << m.sparse_library;
      out << YAML::Key << "unrefined" << YAML::Value << YAML::Flow << YAML::BeginSeq;
      for (int u : m.unrefined) out << graph.scans[u];
      out << YAML::EndSeq;
      out << YAML::Key << "rounds" << YAML::Value << YAML::BeginSeq;
      for (const relax::MultiviewRound& k : m.rounds) {
        out << YAML::Flow << YAML::BeginMap;
        out << YAML::Key << "max_distance" << YAML::Value << k.max_distance;
        out << YAML::Key << "pairs" << YAML::Value << k.pairs;
        out << YAML::Key << "correspondences" << YAML::Value << k.correspondences;
        out << YAML::Key << "rms_before" << YAML::Value << k.rms_before;
        out << YAML::Key << "rms_after" << YAML::Value << k.rms_after;
        out << YAML::Key << "iterations" << YAML::Value << k.iterations;
        out << YAML::Key << "max_rotation_deg" << YAML::Value << k.max_rotation_deg;
        out << YAML::Key << "max_translation" << YAML::Value << k.max_translation;
        out << YAML::EndMap;
      }
      out << YAML::EndSeq << YAML::EndMap;
    } else {
      out << YAML::Null;
    }
    out << YAML::Key << "poses" << YAML::Value << YAML::BeginSeq;
    for (size_t i = 0; i < graph.scans.size(); ++i) {
      out << YAML::BeginMap << YAML::Key << "scan" << YAML::Value << graph.scans[i];
      out << YAML::Key << "file" << YAML::Value << fs::path(project.scans[i].path).filename().string();
      out << YAML::Key << "registered" << YAML::Value << poses[i].has_value();
      if (poses[i]) {
        out << YAML::Key << "pose" << YAML::Value;
        emit_matrix4(out, poses[i]->matrix());
      }
      const relax::PoseUncertainty& u = r.uncertainty[i];
      if (poses[i] && static_cast<int>(i) != r.fixed) {
        // The graph solve's covariance (relative to the fixed scan; pose_graph.h, PoseUncertainty).
        out << YAML::Key << "determined" << YAML::Value << u.determined;
        if (!u.why.empty()) out << YAML::Key << "undetermined" << YAML::Value << u.why;
        if (u.computed) {
          out << YAML::Key << "translation_std" << YAML::Value << u.translation_std;
          out << YAML::Key << "translation_std_direction" << YAML::Value << YAML::Flow << YAML::BeginSeq
              << u.translation_direction.x() << u.translation_direction.y() << u.translation_direction.z()
              << YAML::EndSeq;
          out << YAML::Key << "rotation_std_deg" << YAML::Value << u.rotation_std_deg;
          out << YAML::Key << "rotation_std_axis" << YAML::Value << YAML::Flow << YAML::BeginSeq
              << u.rotation_axis.x() << u.rotation_axis.y() << u.rotation_axis.z() << YAML::EndSeq;
          out << YAML::Key << "covariance" << YAML::Value << YAML::BeginSeq;
          for (int row = 0; row < 6; ++row) {
            out << YAML::Flow << YAML::BeginSeq;
            for (int col = 0; col < 6; ++col) out << u.covariance(row, col);
            out << YAML::EndSeq;
          }
          out << YAML::EndSeq;
        }
      }
      if (poses[i] && r.initial_poses[i]) {
        // Where the solve started (spanning tree or given pose): the report's pose change.
        out << YAML::Key << "start_pose" << YAML::Value;
        emit_matrix4(out, r.initial_poses[i]->matrix());
      }
      if (multiview && r.poses[i]) {
        // The graph solve's pose, before the point-level refinement.
        out << YAML::Key << "graph_pose" << YAML::Value;
        emit_matrix4(out, r.poses[i]->matrix());
      }
      out << YAML::EndMap;
    }
    out << YAML::EndSeq;
    out << YAML::Key << "edges" << YAML::Value << YAML::BeginSeq;
    for (size_t e = 0; e < graph.edges.size(); ++e) {
      const relax::RelaxEdge& edge = graph.edges[e];
      out << YAML::Flow << YAML::BeginMap;
      out << YAML::Key << "source" << YAML::Value << graph.scans[edge.source];
      out << YAML::Key << "target" << YAML::Value << graph.scans[edge.target];
      const auto& a = r.initial_poses[edge.source];
      const auto& b = r.initial_poses[edge.target];
      if (a && b)
        out << YAML::Key << "residual_before" << YAML::Value << relax::whitened_residual(edge, *a, *b);
      out << YAML::Key << "residual_after" << YAML::Value << r.edge_residuals[e];
      // The same edge against the multiview-refined poses: how far the point level disagrees
      // with the pair's measurement.
      if (multiview && poses[edge.source] && poses[edge.target])
        out << YAML::Key << "residual_refined" << YAML::Value
            << relax::whitened_residual(edge, *poses[edge.source], *poses[edge.target]);
      bool pruned = false;
      for (const auto& p : r.pruned) pruned = pruned || p.edge == static_cast<int>(e);
      out << YAML::Key << "pruned" << YAML::Value << pruned;
      out << YAML::EndMap;
    }
    out << YAML::EndSeq;
    out << YAML::Key << "pruned" << YAML::Value << YAML::BeginSeq;
    for (const auto& p : r.pruned) {
      out << YAML::Flow << YAML::BeginMap << YAML::Key << "source" << YAML::Value
          << graph.scans[graph.edges[p.edge].source] << YAML::Key << "target" << YAML::Value
          << graph.scans[graph.edges[p.edge].target] << YAML::Key << "residual" << YAML::Value << p.residual
          << YAML::Key << "rotation_deg" << YAML::Value << p.rotation_deg << YAML::Key << "translation"
          << YAML::Value << p.translation << YAML::Key << "by" << YAML::Value
          << (p.by_cycles ? "cycles" : "residual") << YAML::EndMap;
    }
    out << YAML::EndSeq << YAML::EndMap;
    atomic_write_text(path, std::string(out.c_str()) + "\n");
  }

  static void write_model_yaml(const std::string& path, const Project& project, const relax::ModelFit& fit) {
    YAML::Emitter out;
    out << YAML::BeginMap;
    out << YAML::Key << "model" << YAML::Value << project.model_file;
    out << YAML::Key << "start" << YAML::Value << fit.start;
    if (fit.start == "features") out << YAML::Key << "coarse_overlap" << YAML::Value << fit.coarse_overlap;
    out << YAML::Key << "transform" << YAML::Value;
    emit_matrix4(out, fit.transform.matrix());
    out << YAML::Key << "icp_iterations" << YAML::Value << fit.icp_iterations;
    out << YAML::Key << "fitness" << YAML::Value << fit.fitness;
    out << YAML::Key << "rmse" << YAML::Value << fit.rmse;
    out << YAML::Key << "scans" << YAML::Value << YAML::BeginSeq;
    for (const relax::ScanDeviation& d : fit.scans) {
      out << YAML::Flow << YAML::BeginMap << YAML::Key << "scan" << YAML::Value << d.scan << YAML::Key
          << "points" << YAML::Value << d.points << YAML::Key << "mean_signed" << YAML::Value << d.mean_signed
          << YAML::Key << "median" << YAML::Value << d.median << YAML::Key << "rms" << YAML::Value << d.rms
          << YAML::Key << "p95" << YAML::Value << d.p95 << YAML::Key << "max" << YAML::Value << d.max
          << YAML::Key << "placed" << YAML::Value << d.placed << YAML::Key << "fitness" << YAML::Value
          << d.fitness << YAML::EndMap;
    }
    out << YAML::EndSeq;
    if (!fit.unplaced.empty()) {
      out << YAML::Key << "unplaced" << YAML::Value << YAML::BeginSeq;
      for (const auto& [scan, why] : fit.unplaced)
        out << YAML::Flow << YAML::BeginMap << YAML::Key << "scan" << YAML::Value << scan << YAML::Key
            << "reason" << YAML::Value << why << YAML::EndMap;
      out << YAML::EndSeq;
    }
    out << YAML::EndMap;
    atomic_write_text(path, std::string(out.c_str()) + "\n");
  }

  std::string name_ = relax::kStageName;
};

}  // namespace

std::unique_ptr<Stage> make_global_relaxation_stage() { return std::make_unique<GlobalRelaxationStage>(); }

std::string global_poses_path(const Workspace& ws) { return ws.file(relax::kStageName, "poses.conf"); }
std::string global_poses_report_path(const Workspace& ws) { return ws.file(relax::kStageName, "poses.yaml"); }
std::string model_fit_path(const Workspace& ws) { return ws.file(relax::kStageName, "model.yaml"); }
ConfFile read_global_poses(const Workspace& ws) { return read_conf(global_poses_path(ws)); }

}  // namespace s2m::relax
