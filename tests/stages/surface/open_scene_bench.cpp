// Measurement of the surface computation on open room-scale scenes (not a ctest test: it takes
// tens of seconds): a box room, a corridor or a street sampled as oriented points, reconstructed with the
// surface stage's options, and scored against the true surface. Prints time, peak memory, faces
// built and kept, and distances.
// Usage: surface_open_scene_bench room|corridor|street [--spacing S] [--noise N] [--size X,Y,Z] [-j T]
//        [--out MESH.ply] [option=value ...]   (options of stages.surface, e.g. watertight=true)
#include <sys/resource.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <sstream>
#include <string>

#include "config/schema.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/mesh_metrics.h"
#include "stages/surface/surface_stage.h"
#include "tests/stages/surface/open_scenes.h"

using namespace s2m;

namespace {

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string scene_name = "room", out_path;
    double spacing = 0.02, noise = 0.002;
    Eigen::Vector3d size(0, 0, 0);
    int threads = 2;
    YAML::Node section(YAML::NodeType::Map);
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      const size_t eq = a.find('=');
      if (a == "--spacing" && i + 1 < argc) {
        spacing = std::stod(argv[++i]);
      } else if (a == "--noise" && i + 1 < argc) {
        noise = std::stod(argv[++i]);
      } else if (a == "--size" && i + 1 < argc) {
        std::stringstream in(argv[++i]);
        char comma = 0;
        in >> size.x() >> comma >> size.y() >> comma >> size.z();
      } else if (a == "-j" && i + 1 < argc) {
        threads = std::stoi(argv[++i]);
      } else if (a == "--out" && i + 1 < argc) {
        out_path = argv[++i];
      } else if (eq != std::string::npos) {
        section[a.substr(0, eq)] = a.substr(eq + 1);
      } else {
        scene_name = a;
      }
    }
    const surface::SurfaceOptions options =
        surface::surface_schema().decode_or_throw(section, "(command line)");
    test::OpenScene scene;
    if (scene_name == "room") {
      scene = test::box_room(size.x() > 0 ? size : Eigen::Vector3d(8, 5, 3));
    } else if (scene_name == "corridor") {
      if (!(size.x() > 0)) size = Eigen::Vector3d(40, 2, 3);
      scene = test::corridor(size.x(), size.y(), size.z());
    } else if (scene_name == "street") {
      if (!(size.x() > 0)) size = Eigen::Vector3d(40, 8, 6);
      scene = test::corridor(size.x(), size.y(), size.z(), false);
    } else {
      std::fprintf(stderr, "surface_open_scene_bench: scene must be room, corridor or street, got %s\n",
                   scene_name.c_str());
      return 2;
    }
    const surface::MergedCloud merged = test::sample_scene(scene, spacing, noise, 1);
    const double resolution = median_spacing(merged.points, 20000, threads);
    const double rss_before = peak_rss_mb();
    const double t0 = now_seconds();
    const surface::SurfaceResult r = surface::reconstruct_surface(merged, options, resolution, threads);
    const double seconds = now_seconds() - t0;
    const double rss_after = peak_rss_mb();

    const std::vector<Eigen::Vector3d> samples = sample_mesh_surface(r.mesh, 200000, 1);
    std::vector<double> to_truth(samples.size());
#pragma omp parallel for num_threads(threads)
    for (long long i = 0; i < static_cast<long long>(samples.size()); ++i)
      to_truth[i] = test::distance_to_scene(scene, samples[i]);
    const DistanceStats accuracy = distance_stats(to_truth);
    const std::vector<Eigen::Vector3f> reference = test::scene_reference(scene, 2.5 * spacing);
    const std::vector<double> to_mesh = distances_to_mesh(r.mesh, reference, threads);
    if (!out_path.empty()) write_mesh(out_path, r.mesh);

    std::printf("scene %s, %.4g m^2, spacing %.3g m, noise %.3g m: %zu points, resolution %.4g m\n",
                scene_name.c_str(), scene.area(), spacing, noise, merged.size(), resolution);
    std::printf("options: %s", surface::surface_schema().canonical_text(options).c_str());
    std::printf("%s\n", r.brief().c_str());
    std::printf("raw mesh %zu vertices / %zu faces; triangulation %zu vertices; %zu function evaluations\n",
                r.raw_vertices, r.raw_faces, r.triangulation_vertices, r.function_evaluations);
    if (r.trimmed) {
      std::printf("trim: %zu faces before, %zu removed by distance, %zu by components, %zu after\n",
                  r.trim.faces_before, r.trim.faces_removed_distance, r.trim.faces_removed_components,
                  r.trim.faces_after);
    }
    std::printf("distance to the true surface: mean %.3f mm, median %.3f mm, p95 %.3f mm, max %.2f mm\n",
                accuracy.mean * 1e3, accuracy.median * 1e3, accuracy.p95 * 1e3, accuracy.max * 1e3);
    std::printf(
        "completeness: %.3f %% of the true surface within %.3g m of the mesh (%zu reference points)\n",
        100.0 * share_at_most(to_mesh, 0.5 * spacing), 0.5 * spacing, reference.size());
    std::printf(
        "time: surface %.2f s (thin %.2f, solve %.2f, mesh %.2f, trim %.2f, clean %.2f), %d threads\n",
        seconds, r.thin_seconds, r.solve_seconds, r.mesh_seconds, r.trim_seconds, r.clean_seconds, threads);
    std::printf("peak RSS: %.0f MB before the surface step, %.0f MB after\n", rss_before, rss_after);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "surface_open_scene_bench: %s\n", e.what());
    return 1;
  }
}
