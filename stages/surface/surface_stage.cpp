// The surface stage: merged aligned points -> Poisson or advancing front -> trimming -> cleaning,
// written as workspace/surface/mesh.ply, merged.ply and surface.yaml (see surface_stage.h).
#include "stages/surface/surface_stage.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "config/schema.h"
#include "config/yaml_util.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/ply.h"
#include "pipeline/core/scan_io.h"
#include "stages/global_relaxation/global_relaxation_stage.h"
#include "stages/preprocess/preprocess.h"
#include "stages/preprocess/preprocess_stage.h"
#include "stages/surface/decimate.h"
#include "stages/surface/mesh_finish.h"

namespace fs = std::filesystem;

namespace s2m::surface {

namespace {

constexpr const char* kStage = "surface";

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

[[noreturn]] void bad(const std::string& what) { throw StageError(kStage, what); }

}  // namespace

SurfaceMethod auto_method(const SurfaceOptions& options, const MergedCloud& merged) {
  if (options.method != SurfaceMethod::kAuto) return options.method;
  if (options.watertight || !(options.trim_distance.value > 0) || merged.size() == 0) return SurfaceMethod::kPoisson;
  Eigen::Vector3d lo = merged.points[0].cast<double>(), hi = lo;
  for (const auto& p : merged.points) {
    lo = lo.cwiseMin(p.cast<double>());
    hi = hi.cwiseMax(p.cast<double>());
  }
  size_t inside = 0;
  for (const auto& s : merged.sensors) {
    if (s && (s->array() >= lo.array()).all() && (s->array() <= hi.array()).all()) ++inside;
  }
  return 2 * inside > merged.sensors.size() ? SurfaceMethod::kMls : SurfaceMethod::kPoisson;
}

std::string SurfaceResult::brief() const {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "%s: %zu points (%zu after thinning) -> %zu faces built -> %zu vertices, %zu faces%s%s",
                method_name(method), merged_points, reconstruction_points, faces_built, report.vertices, report.faces,
                report.closed ? ", closed" : "", report.manifold() ? ", manifold" : ", NOT manifold");
  std::string out = buf;
  if (trimmed) {
    std::snprintf(buf, sizeof buf, "; trimmed %zu of %zu faces (%.3g of %.3g area)",
                  trim.faces_before - trim.faces_after, trim.faces_before, trim.area_removed,
                  trim.area_before);
    out += buf;
  }
  if (colors.colored) out += colors.from_intensity ? "; vertex grey from intensity" : "; vertex colours";
  if (holes_filled) {
    std::snprintf(buf, sizeof buf, "; %zu of %zu holes filled (border <= %.3g)", holes.filled, holes.holes,
                  lengths.fill_holes);
    out += buf;
  } else if (!holes.why.empty()) {
    out += "; holes not filled: " + holes.why;
  }
  if (decimated) {
    std::snprintf(buf, sizeof buf, "; decimated %zu -> %zu faces within %.3g", decimation.faces_before,
                  decimation.faces_after, lengths.decimate_error);
    out += buf;
  } else if (!decimation.why.empty()) {
    out += "; not decimated: " + decimation.why;
  }
  return out;
}

SurfaceResult reconstruct_surface(const MergedCloud& merged, const SurfaceOptions& options, double resolution,
                                  int threads, const CancelToken* cancel) {
  check_options(options);
  if (!(resolution > 0) || !std::isfinite(resolution)) bad("the scan resolution is unknown (<= 0)");
  if (merged.size() == 0) bad("no points to reconstruct from (no scan has a pose and points)");
  threads = std::max(1, threads);
  const auto checkpoint = [&] {
    if (cancel) cancel->check();
  };
  SurfaceResult r;
  ResolvedLengths& L = r.lengths;
  L.resolution = resolution;
  L.thin = options.thin.resolve(resolution);
  L.grid_spacing = options.grid_spacing.resolve(resolution);
  L.radius = options.radius.resolve(resolution);
  L.distance = options.distance.resolve(resolution);
  L.kernel_radius = options.kernel_radius.resolve(resolution);
  L.trim_distance = options.trim_distance.resolve(resolution);
  L.density_radius = options.density_radius.resolve(resolution);
  L.min_density = options.min_density / (resolution * resolution);
  L.fill_holes = options.fill_holes.resolve(resolution);
  L.decimate_error = options.decimate_error.resolve(resolution);
  L.color_radius = options.color_radius.resolve(resolution);
  if (options.depth > 0) {
    Eigen::Vector3f lo = merged.points[0], hi = merged.points[0];
    for (const auto& p : merged.points) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    L.grid_spacing = static_cast<double>((hi - lo).maxCoeff()) / std::ldexp(1.0, options.depth);
    if (!(L.grid_spacing > 0)) bad("depth: the points have no extent to divide");
  }
  r.merged_points = merged.size();
  r.method = auto_method(options, merged);

  auto start = std::chrono::steady_clock::now();
  const MergedCloud thinned = thin_cloud(merged, L.thin);
  r.reconstruction_points = thinned.size();
  r.thin_seconds = seconds_since(start);
  checkpoint();

  TriangleMesh mesh;
  if (r.method == SurfaceMethod::kPoisson) {
    PoissonOptions po;
    po.mesher = options.mesher;
    po.grid_spacing = L.grid_spacing;
    po.angle = options.angle;
    po.radius = L.radius;
    po.distance = L.distance;
    po.smoother_hole_filling = options.smoother_hole_filling;
    po.seed = static_cast<uint64_t>(options.seed);
    // Surface that distance trimming would remove is never built (the watertight surface is
    // wanted whole).
    r.banded =
        options.mesher == PoissonMesher::kMarchingTetrahedra && !options.watertight && L.trim_distance > 0;
    if (r.banded) {
      po.band_distance = L.trim_distance;
      po.band_points = &merged.points;
    }
    PoissonResult p = poisson_reconstruct(thinned.points, thinned.normals, po, threads, cancel);
    mesh = std::move(p.mesh);
    r.triangulation_vertices = p.triangulation_vertices;
    r.function_evaluations = p.function_evaluations;
    r.faces_built = p.faces_built;
    r.band_faces_dropped = p.band_faces_dropped;
    r.solve_seconds = p.solve_seconds;
    r.mesh_seconds = p.mesh_seconds;
  } else if (r.method == SurfaceMethod::kMls) {
    MlsOptions mo;
    mo.grid_spacing = L.grid_spacing;
    mo.kernel_radius = L.kernel_radius;
    mo.neighbors = options.neighbors;
    mo.band_distance = L.trim_distance;
    mo.band_points = &merged.points;
    r.banded = true;
    MlsResult m = mls_reconstruct(thinned.points, thinned.normals, mo, threads, cancel);
    mesh = std::move(m.mesh);
    r.function_evaluations = m.function_evaluations;
    r.faces_built = m.faces_built;
    r.band_faces_dropped = m.band_faces_dropped;
    r.mesh_seconds = m.mesh_seconds;
  } else {
    AdvancingFrontOptions ao;
    ao.radius_ratio_bound = options.radius_ratio_bound;
    ao.beta = options.beta;
    AdvancingFrontResult a = advancing_front_reconstruct(thinned.points, thinned.normals, ao);
    mesh = std::move(a.mesh);
    r.mesh_seconds = a.seconds;
    r.faces_built = mesh.face_count();
  }
  r.raw_vertices = mesh.vertex_count();
  r.raw_faces = mesh.face_count();
  checkpoint();

  start = std::chrono::steady_clock::now();
  if (!options.watertight) {
    TrimOptions to;
    to.max_distance = r.banded ? 0.0 : L.trim_distance;  // the band already applied it
    to.min_density = L.min_density;
    to.density_radius = L.density_radius;
    to.min_component_share = options.min_component_share;
    r.trim = trim_mesh(mesh, merged.points, to, threads);
    r.trimmed = true;
  }
  r.trim_seconds = seconds_since(start);
  checkpoint();

  start = std::chrono::steady_clock::now();
  // Trimming can leave two fans touching at one vertex; one vertex per fan keeps the mesh manifold.
  r.vertices_split = split_nonmanifold_vertices(mesh);
  r.report = check_and_clean_mesh(mesh);
  r.clean_seconds = seconds_since(start);
  checkpoint();
  // Cleaning removals are counted once, whatever pass of the checker made them.
  const auto recheck = [&] {
    const MeshReport before = r.report;
    r.report = check_and_clean_mesh(mesh);
    r.report.degenerate_faces_removed += before.degenerate_faces_removed;
    r.report.duplicate_faces_removed += before.duplicate_faces_removed;
    r.report.unreferenced_vertices_removed += before.unreferenced_vertices_removed;
    r.report.faces_flipped += before.faces_flipped;
  };
  if (L.fill_holes > 0 && !options.watertight && r.report.boundary_edges > 0) {
    start = std::chrono::steady_clock::now();
    r.holes = fill_small_holes(mesh, L.fill_holes);
    r.holes_filled = r.holes.ran;
    if (r.holes.filled > 0) recheck();
    r.holes_seconds = seconds_since(start);
    checkpoint();
  }
  if (L.decimate_error > 0) {
    start = std::chrono::steady_clock::now();
    DecimateOptions d;
    d.max_error = L.decimate_error;
    d.target_faces = static_cast<size_t>(options.decimate_faces);
    r.decimation = decimate_mesh(mesh, d);
    r.decimated = r.decimation.ran;
    if (r.decimated) recheck();
    r.decimate_seconds = seconds_since(start);
  }
  compute_vertex_normals(mesh);
  const bool colors = L.color_radius > 0 &&
                      (merged.colors.size() == merged.size() || merged.intensity.size() == merged.size());
  const bool quality = options.vertex_quality && mesh.vertex_count() > 0;
  if (colors || quality) {
    const KdTree tree(merged.points);  // one tree over the merged points for both steps
    if (colors)
      r.colors = color_vertices(mesh, merged, L.color_radius, threads, &tree, options.balance_colors);
    if (quality) add_vertex_quality(mesh, merged, L.density_radius, threads, &tree);
  }
  if (mesh.face_count() == 0) bad("the reconstruction left no faces (all trimmed?)");
  r.mesh = std::move(mesh);
  return r;
}

namespace {

constexpr const char* kName = kSurfaceStageName;

void write_merged_cloud(const std::string& path, const surface::MergedCloud& cloud) {
  PlyData ply;
  ply.comments.push_back("scan2mesh merged aligned cloud; scan = index of the scan in project order");
  PlyElement vertex;
  vertex.name = "vertex";
  vertex.count = cloud.size();
  const char* names[6] = {"x", "y", "z", "nx", "ny", "nz"};
  for (int a = 0; a < 6; ++a) {
    PlyProperty p;
    p.name = names[a];
    p.type = PlyType::kFloat32;
    p.values.resize(cloud.size());
    for (size_t i = 0; i < cloud.size(); ++i)
      p.values[i] = a < 3 ? cloud.points[i][a] : cloud.normals[i][a - 3];
    vertex.properties.push_back(std::move(p));
  }
  if (cloud.colors.size() == cloud.size()) {
    const char* rgb[3] = {"red", "green", "blue"};
    for (int k = 0; k < 3; ++k) {
      PlyProperty p;
      p.name = rgb[k];
      p.type = PlyType::kUInt8;
      p.values.resize(cloud.size());
      for (size_t i = 0; i < cloud.size(); ++i) p.values[i] = cloud.colors[i][k];
      vertex.properties.push_back(std::move(p));
    }
  }
  if (cloud.intensity.size() == cloud.size() && cloud.size() > 0) {
    PlyProperty p;
    p.name = "intensity";
    p.type = PlyType::kFloat32;
    p.values.assign(cloud.intensity.begin(), cloud.intensity.end());
    vertex.properties.push_back(std::move(p));
  }
  PlyProperty scan;
  scan.name = "scan";
  scan.type = PlyType::kUInt16;
  scan.values.assign(cloud.scan.begin(), cloud.scan.end());
  vertex.properties.push_back(std::move(scan));
  ply.elements.push_back(std::move(vertex));
  write_ply(path, ply, PlyFormat::kBinaryLittleEndian);
}

void emit_mesh_report(YAML::Emitter& out, const MeshReport& m) {
  out << YAML::BeginMap;
  out << YAML::Key << "vertices" << YAML::Value << m.vertices;
  out << YAML::Key << "faces" << YAML::Value << m.faces;
  out << YAML::Key << "degenerate_faces_removed" << YAML::Value << m.degenerate_faces_removed;
  out << YAML::Key << "duplicate_faces_removed" << YAML::Value << m.duplicate_faces_removed;
  out << YAML::Key << "unreferenced_vertices_removed" << YAML::Value << m.unreferenced_vertices_removed;
  out << YAML::Key << "faces_flipped" << YAML::Value << m.faces_flipped;
  out << YAML::Key << "boundary_edges" << YAML::Value << m.boundary_edges;
  out << YAML::Key << "non_manifold_edges" << YAML::Value << m.non_manifold_edges;
  out << YAML::Key << "non_manifold_vertices" << YAML::Value << m.non_manifold_vertices;
  out << YAML::Key << "components" << YAML::Value << m.components;
  out << YAML::Key << "closed" << YAML::Value << m.closed;
  out << YAML::Key << "manifold" << YAML::Value << m.manifold();
  out << YAML::EndMap;
}

class SurfaceStage : public Stage {
 public:
  const std::string& name() const override { return name_; }
  const SectionSchema& schema() const override { return surface::surface_schema(); }

  void check(const Project& project, IssueList* issues) const override {
    const YAML::Node section = project.stage_section(name_);
    const surface::SurfaceOptions options = surface::surface_schema().decode_or_throw(section, project.file);
    add_check_issue(section, "stages." + name_, [&] { surface::check_options(options); }, issues);
  }

  std::vector<std::string> inputs(const Project& project, const Workspace& ws) const override {
    std::vector<std::string> in = preprocess::preprocess_outputs(project, ws);
    in.push_back(relax::global_poses_path(ws));
    // Full resolution reads the scan files themselves. An invalid section is reported by run().
    IssueList ignored(project.file);
    const surface::SurfaceOptions o =
        surface::surface_schema().decode(project.stage_section(name_), "stages.surface", &ignored);
    if (o.source == surface::SurfaceSource::kFullResolution) {
      for (const auto& s : project.scans) in.push_back(s.path);
    }
    return in;
  }

  std::vector<std::string> outputs(const Project&, const Workspace& ws) const override {
    return {surface_mesh_path(ws), surface_cloud_path(ws), surface_report_path(ws)};
  }

  void run(StageContext& ctx) const override;

 private:
  std::string name_ = kName;
};

// The posed scans' points merged in the world frame, and the names of the scans without a pose.
struct MergedInput {
  surface::MergedCloud merged;
  std::vector<std::string> missing;
};

MergedInput merge_posed_scans(const Project& project, const Workspace& ws,
                              const surface::SurfaceOptions& options, double resolution, int threads,
                              const CancelToken* cancel) {
  std::vector<std::string> paths, names;
  for (const auto& s : project.scans) {
    paths.push_back(s.path);
    names.push_back(s.name);
  }
  const ConfFile conf = relax::read_global_poses(ws);
  const std::vector<std::optional<Eigen::Isometry3d>> poses = match_conf_poses(conf, paths, names);
  MergedInput in;
  for (size_t i = 0; i < poses.size(); ++i) {
    if (!poses[i]) in.missing.push_back(names[i]);
  }
  if (in.missing.size() == names.size())
    throw StageError(kName, "no scan has a pose in " + relax::global_poses_path(ws));

  std::vector<PointCloud> clouds;
  if (options.source == surface::SurfaceSource::kPreprocessed) {
    clouds = preprocess::read_preprocessed_clouds(project, ws);
  } else {
    preprocess::PreprocessOptions full;
    full.voxel_size = Length::Absolute(0);
    const Eigen::Vector3d offset =
        preprocess::read_preprocess_offset(ws);  // the frame preprocess read them in
    clouds.resize(project.scans.size());
    for (size_t i = 0; i < project.scans.size(); ++i) {
      if (cancel) cancel->check();
      if (!poses[i]) continue;
      clouds[i] = preprocess::preprocess_scan(read_point_cloud(project.scans[i].path, offset), full,
                                              resolution, threads, cancel)
                      .cloud;
    }
  }
  in.merged = surface::merge_clouds(clouds, poses);
  return in;
}

// surface.yaml: the options as decoded, the lengths the method used, the counts of every step and
// the mesh report. No times: a declared output holds the same bytes on every run.
std::string surface_report_text(const surface::SurfaceOptions& options, const surface::SurfaceResult& r,
                                const std::vector<std::string>& missing,
                                const std::vector<std::string>& scan_names) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "method" << YAML::Value << surface::method_name(r.method);
  out << YAML::Key << "options" << YAML::Value << YAML::BeginMap;
  for (const auto& [name, value] : surface::surface_schema().values(options))
    out << YAML::Key << name << YAML::Value << value;
  out << YAML::EndMap;
  const surface::ResolvedLengths& L = r.lengths;
  out << YAML::Key << "resolved" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "resolution" << YAML::Value << format_number(L.resolution);
  out << YAML::Key << "thin" << YAML::Value << format_number(L.thin);
  if (r.method == surface::SurfaceMethod::kPoisson) {
    if (options.mesher == surface::PoissonMesher::kMarchingTetrahedra) {
      out << YAML::Key << "grid_spacing" << YAML::Value << format_number(L.grid_spacing);
    } else {
      out << YAML::Key << "radius" << YAML::Value << format_number(L.radius);
      out << YAML::Key << "distance" << YAML::Value << format_number(L.distance);
    }
  } else if (r.method == surface::SurfaceMethod::kMls) {
    out << YAML::Key << "grid_spacing" << YAML::Value << format_number(L.grid_spacing);
    out << YAML::Key << "kernel_radius" << YAML::Value << format_number(L.kernel_radius);
  }
  if (r.trimmed) {
    out << YAML::Key << "trim_distance" << YAML::Value << format_number(L.trim_distance);
    out << YAML::Key << "min_density" << YAML::Value << format_number(L.min_density);
    out << YAML::Key << "density_radius" << YAML::Value << format_number(L.density_radius);
  }
  out << YAML::EndMap;
  out << YAML::Key << "points" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "merged" << YAML::Value << r.merged_points;
  out << YAML::Key << "reconstruction_input" << YAML::Value << r.reconstruction_points;
  out << YAML::Key << "scans_without_pose" << YAML::Value << YAML::Flow << missing;
  out << YAML::EndMap;
  out << YAML::Key << "reconstruction" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "faces_built" << YAML::Value << r.faces_built;
  if (r.banded) out << YAML::Key << "band_faces_dropped" << YAML::Value << r.band_faces_dropped;
  out << YAML::Key << "vertices" << YAML::Value << r.raw_vertices;
  out << YAML::Key << "faces" << YAML::Value << r.raw_faces;
  if (r.method == surface::SurfaceMethod::kPoisson) {
    out << YAML::Key << "triangulation_vertices" << YAML::Value << r.triangulation_vertices;
    out << YAML::Key << "function_evaluations" << YAML::Value << r.function_evaluations;
  } else if (r.method == surface::SurfaceMethod::kMls) {
    out << YAML::Key << "function_evaluations" << YAML::Value << r.function_evaluations;
  }
  out << YAML::Key << "vertices_split" << YAML::Value << r.vertices_split;
  out << YAML::EndMap;
  out << YAML::Key << "trim" << YAML::Value;
  if (r.trimmed) {
    out << YAML::BeginMap;
    out << YAML::Key << "faces_before" << YAML::Value << r.trim.faces_before;
    out << YAML::Key << "faces_removed_distance" << YAML::Value << r.trim.faces_removed_distance;
    out << YAML::Key << "faces_removed_density" << YAML::Value << r.trim.faces_removed_density;
    out << YAML::Key << "faces_removed_components" << YAML::Value << r.trim.faces_removed_components;
    out << YAML::Key << "components_removed" << YAML::Value << r.trim.components_removed;
    out << YAML::Key << "area_before" << YAML::Value << format_number(r.trim.area_before);
    out << YAML::Key << "area_removed" << YAML::Value << format_number(r.trim.area_removed);
    out << YAML::Key << "faces_after" << YAML::Value << r.trim.faces_after;
    out << YAML::EndMap;
  } else {
    out << "off (watertight)";
  }
  out << YAML::Key << "holes" << YAML::Value;
  if (r.holes_filled) {
    out << YAML::BeginMap;
    out << YAML::Key << "max_border" << YAML::Value << format_number(L.fill_holes);
    out << YAML::Key << "found" << YAML::Value << r.holes.holes;
    out << YAML::Key << "filled" << YAML::Value << r.holes.filled;
    out << YAML::Key << "not_faired" << YAML::Value << r.holes.not_faired;
    out << YAML::Key << "longest_filled_border" << YAML::Value << format_number(r.holes.longest_filled);
    out << YAML::Key << "shortest_open_border" << YAML::Value << format_number(r.holes.shortest_open);
    out << YAML::Key << "faces_added" << YAML::Value << r.holes.faces_added;
    out << YAML::Key << "vertices_added" << YAML::Value << r.holes.vertices_added;
    out << YAML::EndMap;
  } else {
    out << (r.holes.why.empty() ? std::string("off") : "not run: " + r.holes.why);
  }
  out << YAML::Key << "colors" << YAML::Value;
  if (r.colors.colored) {
    out << YAML::BeginMap;
    out << YAML::Key << "from" << YAML::Value << (r.colors.from_intensity ? "intensity" : "rgb");
    out << YAML::Key << "radius" << YAML::Value << format_number(L.color_radius);
    if (r.colors.from_intensity) {
      out << YAML::Key << "intensity_range" << YAML::Value << YAML::Flow << YAML::BeginSeq
          << format_number(r.colors.intensity_low) << format_number(r.colors.intensity_high) << YAML::EndSeq;
    }
    out << YAML::Key << "vertices_without_support" << YAML::Value << r.colors.unsupported;
    if (!r.colors.gains.empty()) {
      out << YAML::Key << "balanced_pairs" << YAML::Value << r.colors.balanced_pairs;
      out << YAML::Key << "gains" << YAML::Value << YAML::BeginMap;  // per scan: R, G, B divided out
      for (size_t i = 0; i < r.colors.gains.size() && i < scan_names.size(); ++i) {
        const Eigen::Vector3f& g = r.colors.gains[i];
        out << YAML::Key << scan_names[i] << YAML::Value << YAML::Flow << YAML::BeginSeq
            << format_number(g[0]) << format_number(g[1]) << format_number(g[2]) << YAML::EndSeq;
      }
      out << YAML::EndMap;
    }
    out << YAML::EndMap;
  } else {
    out << "none";
  }
  out << YAML::Key << "decimation" << YAML::Value;
  if (r.decimated) {
    out << YAML::BeginMap;
    out << YAML::Key << "max_error" << YAML::Value << format_number(L.decimate_error);
    out << YAML::Key << "vertices_before" << YAML::Value << r.decimation.vertices_before;
    out << YAML::Key << "faces_before" << YAML::Value << r.decimation.faces_before;
    out << YAML::Key << "vertices_after" << YAML::Value << r.decimation.vertices_after;
    out << YAML::Key << "faces_after" << YAML::Value << r.decimation.faces_after;
    out << YAML::Key << "boundary_vertices_kept" << YAML::Value << r.decimation.boundary_vertices;
    out << YAML::EndMap;
  } else {
    out << (r.decimation.why.empty() ? std::string("off") : "not run: " + r.decimation.why);
  }
  out << YAML::Key << "mesh" << YAML::Value;
  emit_mesh_report(out, r.report);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

// What the manifest records of a run: counts and step times.
void record_metrics(const surface::SurfaceResult& r, double merge_seconds, StageContext& ctx) {
  ctx.metrics["method"] = surface::method_name(r.method);
  ctx.metrics["merged_points"] = r.merged_points;
  ctx.metrics["reconstruction_points"] = r.reconstruction_points;
  ctx.metrics["vertices"] = r.report.vertices;
  ctx.metrics["faces"] = r.report.faces;
  ctx.metrics["faces_built"] = r.faces_built;
  ctx.metrics["closed"] = r.report.closed;
  ctx.metrics["manifold"] = r.report.manifold();
  ctx.metrics["components"] = r.report.components;
  if (r.trimmed) {
    ctx.metrics["faces_trimmed"] = r.trim.faces_before - r.trim.faces_after;
    ctx.metrics["area_trimmed"] = r.trim.area_removed;
  }
  ctx.metrics["merge_seconds"] = merge_seconds;
  ctx.metrics["thin_seconds"] = r.thin_seconds;
  ctx.metrics["solve_seconds"] = r.solve_seconds;
  ctx.metrics["mesh_seconds"] = r.mesh_seconds;
  ctx.metrics["trim_seconds"] = r.trim_seconds;
  ctx.metrics["clean_seconds"] = r.clean_seconds;
  if (r.holes_filled) ctx.metrics["holes_filled"] = r.holes.filled;
  ctx.metrics["holes_seconds"] = r.holes_seconds;
  if (r.decimated) ctx.metrics["faces_decimated"] = r.decimation.faces_before - r.decimation.faces_after;
  ctx.metrics["decimate_seconds"] = r.decimate_seconds;
}

void SurfaceStage::run(StageContext& ctx) const {
  const Project& project = *ctx.project;
  const Workspace& ws = *ctx.workspace;
  const int threads = std::max(1, ctx.threads);
  const auto checkpoint = [&] {
    if (ctx.cancel) ctx.cancel->check();
  };
  const surface::SurfaceOptions options =
      surface::surface_schema().decode_or_throw(project.stage_section(name_), project.file);
  surface::check_options(options);
  const double resolution = preprocess::read_preprocess_resolution(ws);

  ProgressCounter progress(ctx.progress, kName, "surface", 3);
  const auto start = std::chrono::steady_clock::now();
  MergedInput in = merge_posed_scans(project, ws, options, resolution, threads, ctx.cancel);
  const double merge_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  progress.add();
  checkpoint();

  const surface::SurfaceResult r =
      surface::reconstruct_surface(in.merged, options, resolution, threads, ctx.cancel);
  progress.add();
  checkpoint();

  write_mesh(surface_mesh_path(ws), r.mesh, MeshWriteOptions{true, true});
  write_merged_cloud(surface_cloud_path(ws), in.merged);
  std::vector<std::string> names;
  for (const ScanEntry& scan : project.scans) names.push_back(scan.name);
  atomic_write_text(surface_report_path(ws), surface_report_text(options, r, in.missing, names));
  progress.add();

  record_metrics(r, merge_seconds, ctx);
  ctx.summary.push_back(r.brief());
  if (!in.missing.empty()) {
    std::string list;
    for (const auto& m : in.missing) list += (list.empty() ? "" : ", ") + m;
    ctx.summary.push_back("left out (no pose): " + list);
  }
}

}  // namespace

std::unique_ptr<Stage> make_surface_stage() { return std::make_unique<SurfaceStage>(); }

std::string surface_mesh_path(const Workspace& ws) { return ws.file(kName, "mesh.ply"); }
std::string surface_report_path(const Workspace& ws) { return ws.file(kName, "surface.yaml"); }
std::string surface_cloud_path(const Workspace& ws) { return ws.file(kName, "merged.ply"); }

}  // namespace s2m::surface
