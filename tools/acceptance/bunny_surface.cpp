// Surface acceptance measurement on the real bunny: the ten scans under bun.conf, preprocessed
// with defaults, merged and reconstructed by the surface stage's algorithm, then scored with
// mesh_metrics against the ground-truth-aligned raw scan points. Prints accuracy, completeness,
// time and peak memory. Usage: bunny_surface [BUNNY_DIR] [option=value ...] [--out MESH.ply]
// (options are those of stages.surface, e.g. thin=auto*2 grid_spacing=auto*1.5 watertight=true).
#include <sys/resource.h>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>

#include "config/schema.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/mesh_metrics.h"
#include "pipeline/core/scan_io.h"
#include "stages/preprocess/preprocess.h"
#include "stages/surface/surface_stage.h"

namespace fs = std::filesystem;
using namespace s2m;

namespace {

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

double cpu_seconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string dir = "/work/shared/datasets/stanford-bunny";
    std::string out_path;
    YAML::Node section(YAML::NodeType::Map);
    int threads = 2;
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      const size_t eq = a.find('=');
      if (a == "--out" && i + 1 < argc) {
        out_path = argv[++i];
      } else if (a == "-j" && i + 1 < argc) {
        threads = std::stoi(argv[++i]);
      } else if (eq != std::string::npos) {
        section[a.substr(0, eq)] = a.substr(eq + 1);
      } else {
        dir = a;
      }
    }
    const surface::SurfaceOptions options =
        surface::surface_schema().decode_or_throw(section, "(command line)");

    const ConfFile conf = read_conf(dir + "/bun.conf");
    std::vector<std::string> paths, names;
    for (const auto& e : conf.entries) {
      paths.push_back(dir + "/" + e.file);
      names.push_back(fs::path(e.file).stem().string());
    }
    const auto poses = match_conf_poses(conf, paths, names);

    const double t0 = now_seconds();
    std::vector<PointCloud> raw;
    std::vector<double> resolutions;
    for (const auto& p : paths) {
      raw.push_back(read_point_cloud(p));
      resolutions.push_back(preprocess::scan_resolution(raw.back(), threads));
    }
    std::sort(resolutions.begin(), resolutions.end());
    const double resolution =
        0.5 * (resolutions[(resolutions.size() - 1) / 2] + resolutions[resolutions.size() / 2]);
    std::vector<PointCloud> clouds;
    for (const auto& c : raw)
      clouds.push_back(
          preprocess::preprocess_scan(c, preprocess::PreprocessOptions(), resolution, threads).cloud);
    const double t1 = now_seconds();

    const surface::MergedCloud merged = surface::merge_clouds(clouds, poses);
    clouds.clear();
    const double rss_before = peak_rss_mb();
    const double cpu_before = cpu_seconds();
    const surface::SurfaceResult r = surface::reconstruct_surface(merged, options, resolution, threads);
    const double t2 = now_seconds();
    const double rss_after = peak_rss_mb();
    const double cpu_surface = cpu_seconds() - cpu_before;

    std::vector<Eigen::Vector3f> reference;
    for (size_t i = 0; i < raw.size(); ++i) {
      for (const auto& p : raw[i].points) {
        if (p.allFinite()) reference.push_back((*poses[i] * p.cast<double>()).cast<float>());
      }
    }
    MeshMetricsOptions mo;
    mo.tolerance = 0.001;  // 1 mm (the bunny is in metres)
    const MeshMetrics m = mesh_metrics(r.mesh, reference, mo, threads);
    if (!out_path.empty()) write_mesh(out_path, r.mesh);

    std::printf("options: %s", surface::surface_schema().canonical_text(options).c_str());
    std::printf("resolution %.4g mm; merged %zu points, reconstruction input %zu\n", resolution * 1e3,
                r.merged_points, r.reconstruction_points);
    std::printf("%s\n", r.brief().c_str());
    std::printf("raw mesh %zu vertices / %zu faces; triangulation %zu vertices; %zu function evaluations\n",
                r.raw_vertices, r.raw_faces, r.triangulation_vertices, r.function_evaluations);
    std::printf("accuracy   mean %.4f mm  median %.4f mm  p95 %.4f mm  max %.3f mm\n", m.accuracy.mean * 1e3,
                m.accuracy.median * 1e3, m.accuracy.p95 * 1e3, m.accuracy.max * 1e3);
    std::printf("completeness mean %.4f mm  median %.4f mm  p95 %.4f mm; within 1 mm %.3f %%\n",
                m.completeness.mean * 1e3, m.completeness.median * 1e3, m.completeness.p95 * 1e3,
                100.0 * m.completeness_within);
    std::printf(
        "time: preprocess %.2f s; surface %.2f s (thin %.2f, solve %.2f, mesh %.2f, trim %.2f, clean %.2f)\n",
        t1 - t0, t2 - t1, r.thin_seconds, r.solve_seconds, r.mesh_seconds, r.trim_seconds, r.clean_seconds);
    std::printf("surface CPU time (all threads) %.2f s, %d threads\n", cpu_surface, threads);
    std::printf("peak RSS: %.0f MB before the surface step, %.0f MB after\n", rss_before, rss_after);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bunny_surface: %s\n", e.what());
    return 1;
  }
}
