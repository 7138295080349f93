// scan2mesh-sim: writes a ready-to-run project of simulated range scans (with ground-truth poses)
// of an analytic shape or a mesh file. Exit codes: 0 ok, 1 I/O error, 2 bad arguments.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <stdexcept>

#include "pipeline/core/errors.h"
#include "pipeline/core/mesh_io.h"
#include "tools/simulator/shapes.h"
#include "tools/simulator/simulator.h"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitIo = 1;
constexpr int kExitUsage = 2;

int run(int argc, char** argv) {
  CLI::App app{"scan2mesh-sim: simulated range scans of a shape or mesh, as a scan2mesh project"};
  std::string shape_text, mesh_path, out_dir, name;
  double size = 0;
  double sag = 1e-4;
  s2m::ScannerRig rig;
  auto* shape_opt = app.add_option("--shape", shape_text, "analytic shape: sphere, torus, rounded_box, blob")
                        ->check(CLI::IsMember({"sphere", "torus", "rounded_box", "blob"}));
  auto* mesh_opt = app.add_option("--mesh", mesh_path, "mesh file to scan (.ply, .obj, .off)");
  shape_opt->excludes(mesh_opt);
  app.add_option("--size", size,
                 "object size: half its largest bounding-box extent (shapes: default 1; mesh: rescaled "
                 "about its centre when given)")
      ->check(CLI::PositiveNumber);
  app.add_option("--sag", sag, "tessellation tolerance of shapes, fraction of the size")
      ->capture_default_str();
  app.add_option("--views", rig.ring_views, "views on the turntable ring")->capture_default_str();
  app.add_option("--elevation", rig.elevation_deg, "ring elevation, degrees")->capture_default_str();
  app.add_option("--distance", rig.distance, "scanner distance to the centre (0 = 3x bounding radius)")
      ->capture_default_str();
  app.add_flag("--top", rig.top_view, "add a view from straight above");
  app.add_flag("--bottom", rig.bottom_view, "add a view from straight below");
  app.add_option("--rows", rig.rows, "image rows")->capture_default_str();
  app.add_option("--cols", rig.cols, "image columns")->capture_default_str();
  app.add_option("--fov", rig.fov_deg, "vertical field of view, degrees")->capture_default_str();
  app.add_option("--noise", rig.noise_sigma, "std of range noise along the ray, scan units")
      ->capture_default_str();
  app.add_option("--dropout", rig.dropout, "probability a valid return is dropped")->capture_default_str();
  app.add_option("--max-incidence", rig.max_incidence_deg, "drop returns more oblique than this, degrees")
      ->capture_default_str();
  app.add_option("--yaw-jitter", rig.yaw_jitter_deg, "perturb each view's azimuth within +-this, degrees")
      ->capture_default_str();
  app.add_option("--seed", rig.seed, "random seed")->capture_default_str();
  app.add_option("-o,--output", out_dir, "project folder to write")->required();
  app.add_option("--name", name, "project name (default: the shape or mesh file name)");
  app.add_flag("--no-reference", "do not write reference.ply (the scanned mesh) into the project");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "scan2mesh-sim: " << e.what() << " (see --help)\n";
    return kExitUsage;
  }
  if (shape_opt->count() == 0 && mesh_opt->count() == 0) {
    std::cerr << "scan2mesh-sim: give --shape or --mesh (see --help)\n";
    return kExitUsage;
  }
  const bool write_reference = app.count("--no-reference") == 0;

  try {
    // Everything that only depends on the arguments is checked before any file is touched.
    rig.check();
    s2m::TriangleMesh mesh;
    std::string what;
    if (!shape_text.empty()) {
      const s2m::Shape shape = s2m::parse_shape(shape_text);
      s2m::ShapeParams params = s2m::shape_params_for_size(shape, size > 0 ? size : 1.0);
      params.max_relative_sag = sag;
      s2m::check_shape_params(shape, params);
      mesh = s2m::make_shape(shape, params);
      what = shape_text;
    } else {
      mesh = s2m::read_mesh(mesh_path);
      if (mesh.faces.empty()) throw s2m::IoError(mesh_path, "the file holds no faces (a mesh is needed to scan)");
      if (size > 0) s2m::rescale_mesh(&mesh, size);
      what = std::filesystem::path(mesh_path).stem().string();
    }
    if (name.empty()) name = what;

    const auto start = std::chrono::steady_clock::now();
    const std::vector<s2m::SimulatedScan> scans = s2m::simulate_scans(mesh, rig);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    s2m::write_simulated_project(out_dir, name, scans, write_reference ? &mesh : nullptr);

    for (const auto& s : scans) {
      const Eigen::Vector3d t = s.pose.translation();
      std::printf("%s  %zu points (%.1f%% of %dx%d)  scanner at (%.4g, %.4g, %.4g)\n", s.name.c_str(),
                  s.cloud.size(), 100.0 * s.cloud.size() / (static_cast<double>(rig.rows) * rig.cols),
                  rig.rows, rig.cols, t.x(), t.y(), t.z());
    }
    std::printf("wrote %s/project.yaml: %zu scans of %s (%zu triangles) in %.2f s\n", out_dir.c_str(),
                scans.size(), what.c_str(), mesh.faces.size(), seconds);
    return kExitOk;
  } catch (const s2m::IoError& e) {
    std::cerr << "scan2mesh-sim: " << e.what() << "\n";
    return kExitIo;
  } catch (const std::invalid_argument& e) {
    std::cerr << "scan2mesh-sim: " << e.what() << "\n";
    return kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "scan2mesh-sim: " << e.what() << "\n";
    return kExitIo;
  }
}

}  // namespace

int main(int argc, char** argv) { return run(argc, argv); }
