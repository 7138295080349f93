// scan2mesh-sim: writes a ready-to-run project of simulated range scans (with ground-truth poses):
// turntable scans of an analytic shape or a mesh file, or (subcommands `lidar`, `depth`) LiDAR or
// depth camera sequences through a test scene. Exit codes: 0 ok, 1 I/O error, 2 bad arguments.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <stdexcept>

#include "pipeline/core/errors.h"
#include "pipeline/core/mesh_io.h"
#include "tools/simulator/depth_camera.h"
#include "tools/simulator/lidar.h"
#include "tools/simulator/scenes.h"
#include "tools/simulator/shapes.h"
#include "tools/simulator/simulator.h"
#include "tools/simulator/trajectory.h"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitIo = 1;
constexpr int kExitUsage = 2;

// What the `lidar` and `depth` subcommands share: the scene, the trajectory and the project.
struct SequenceArgs {
  std::string scene;
  int frames = 12;
  double spacing = 0;            // 0: the scene's default
  double height = 0;             // 0: the scene's default
  double length = 0;             // corridor and street; 0: the scene's default
  std::vector<double> odometry;  // empty, or {translation sigma (m), rotation sigma (deg)}
  uint64_t seed = 1;
  std::string out_dir, name;
  bool no_reference = false;
};

void add_sequence_options(CLI::App* cmd, SequenceArgs* a, const std::string& default_scene) {
  a->scene = default_scene;
  cmd->add_option("--scene", a->scene, "scene: corridor, room, street")
      ->check(CLI::IsMember({"corridor", "room", "street"}))
      ->capture_default_str();
  cmd->add_option("--frames", a->frames, "frames in the sequence")->capture_default_str();
  cmd->add_option("--spacing", a->spacing,
                  "distance between frames, metres (0 = the scene's: corridor 1.5, street 2, room 0.05)")
      ->capture_default_str();
  cmd->add_option("--height", a->height,
                  "sensor height above the floor, metres (0 = the scene's: corridor 1, street 1.8, room 1.4)")
      ->capture_default_str();
  cmd->add_option("--length", a->length,
                  "corridor or street length, metres (0 = the scene's: corridor 48, street 120)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--odometry", a->odometry,
                  "also write odometry.conf as initial poses: per-frame noise T,R (metres, degrees)")
      ->delimiter(',')
      ->expected(2);
  cmd->add_option("--seed", a->seed, "random seed (scene layout, noise, odometry)")->capture_default_str();
  cmd->add_option("-o,--output", a->out_dir, "project folder to write")->required();
  cmd->add_option("--name", a->name, "project name (default: the sensor and scene, e.g. lidar_corridor)");
  cmd->add_flag("--no-reference", a->no_reference, "do not write reference.ply (the scene mesh)");
}

// Simulates the sequence with `simulate` (poses -> scans) and writes the project.
template <typename Simulate>
int write_sequence(const char* sensor, const SequenceArgs& a, bool camera, Simulate simulate) {
  const s2m::Scene scene = s2m::parse_scene(a.scene);
  s2m::CorridorParams corridor;
  if (a.length > 0) corridor.length = a.length;
  s2m::RoomParams room;
  room.seed = a.seed;
  s2m::StreetParams street;
  street.seed = a.seed;
  if (a.length > 0) street.length = a.length;
  s2m::OdometryNoise noise;
  if (!a.odometry.empty()) {
    noise.translation_sigma = a.odometry[0];
    noise.rotation_sigma_deg = a.odometry[1];
    noise.seed = a.seed;
    noise.check();
  }
  std::vector<Eigen::Isometry3d> poses =
      s2m::scene_trajectory(scene, corridor, room, street, a.frames, a.spacing, a.height, a.seed);
  if (camera) poses = s2m::camera_poses(poses);
  const s2m::TriangleMesh mesh = scene == s2m::Scene::kCorridor ? s2m::make_corridor(corridor)
                                 : scene == s2m::Scene::kRoom   ? s2m::make_room(room)
                                                                : s2m::make_street(street);
  const auto start = std::chrono::steady_clock::now();
  const std::vector<s2m::SimulatedScan> scans = simulate(mesh, poses);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::vector<Eigen::Isometry3d> odometry;
  if (!a.odometry.empty()) odometry = s2m::odometry_poses(poses, noise);
  const std::string name = a.name.empty() ? std::string(sensor) + "_" + a.scene : a.name;
  s2m::write_simulated_project(a.out_dir, name, scans, a.no_reference ? nullptr : &mesh,
                               a.odometry.empty() ? nullptr : &odometry);
  for (const auto& s : scans) {
    size_t zeros = 0;
    for (const auto& p : s.cloud.points) zeros += p.isZero() ? 1 : 0;
    const Eigen::Vector3d t = s.pose.translation();
    std::printf("%s  %zu points (%zu no-return zeros)  sensor at (%.4g, %.4g, %.4g)\n", s.name.c_str(),
                s.cloud.size(), zeros, t.x(), t.y(), t.z());
  }
  std::printf("wrote %s/project.yaml: %zu %s frames of the %s (%zu triangles) in %.2f s\n", a.out_dir.c_str(),
              scans.size(), sensor, a.scene.c_str(), mesh.faces.size(), seconds);
  return kExitOk;
}

// Runs `body`, turning exceptions into the exit codes and one-line messages.
template <typename Body>
int guarded(Body body) {
  try {
    return body();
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
  app.add_option("--texture", rig.texture_period,
                 "colour the points by sinusoidal RGB bands of this period (scan units; 0 = no colour)")
      ->capture_default_str();
  app.add_option("--gain-spread", rig.gain_spread, "each view's colours times a gain in 1 +- this")
      ->capture_default_str();
  app.add_option("--seed", rig.seed, "random seed")->capture_default_str();
  app.add_option("-o,--output", out_dir, "project folder to write");
  app.add_option("--name", name, "project name (default: the shape or mesh file name)");
  app.add_flag("--no-reference", "do not write reference.ply (the scanned mesh) into the project");
  app.require_subcommand(0, 1);

  // scan2mesh-sim lidar: a spinning multi-beam LiDAR along the scene's trajectory.
  CLI::App* lidar_cmd = app.add_subcommand("lidar", "a spinning multi-beam LiDAR sequence through a scene");
  SequenceArgs lidar_args;
  s2m::LidarModel lidar;
  std::vector<double> vfov{lidar.lowest_elevation_deg, lidar.highest_elevation_deg};
  std::string no_return = "zero";
  add_sequence_options(lidar_cmd, &lidar_args, "corridor");
  lidar_cmd->add_option("--beams", lidar.beams, "beam count")->capture_default_str();
  lidar_cmd->add_option("--vfov", vfov, "lowest,highest beam elevation, degrees")
      ->delimiter(',')
      ->expected(2)
      ->capture_default_str();
  lidar_cmd->add_option("--azimuth", lidar.azimuth_steps, "azimuth steps per revolution")
      ->capture_default_str();
  lidar_cmd->add_option("--min-range", lidar.min_range, "metres")->capture_default_str();
  lidar_cmd->add_option("--max-range", lidar.max_range, "metres")->capture_default_str();
  lidar_cmd->add_option("--noise", lidar.noise_sigma, "range noise std at range 0, metres")
      ->capture_default_str();
  lidar_cmd->add_option("--noise-per-metre", lidar.noise_per_metre, "added std per metre of range")
      ->capture_default_str();
  lidar_cmd->add_option("--dropout", lidar.dropout, "probability a valid return is lost")
      ->capture_default_str();
  lidar_cmd->add_option("--no-return", no_return, "no-returns: zero = (0,0,0) points, omit = left out")
      ->check(CLI::IsMember({"zero", "omit"}))
      ->capture_default_str();
  lidar_cmd->add_flag("--grid", lidar.keep_grid, "also store the beams x azimuth grid");

  // scan2mesh-sim depth: a depth camera (Kinect class) along the scene's trajectory.
  CLI::App* depth_cmd = app.add_subcommand("depth", "a depth camera sequence through a scene");
  SequenceArgs depth_args;
  s2m::DepthCameraModel depth;
  add_sequence_options(depth_cmd, &depth_args, "room");
  depth_cmd->add_option("--rows", depth.rows, "image rows")->capture_default_str();
  depth_cmd->add_option("--cols", depth.cols, "image columns")->capture_default_str();
  depth_cmd->add_option("--hfov", depth.horizontal_fov_deg, "horizontal field of view, degrees")
      ->capture_default_str();
  depth_cmd->add_option("--vfov", depth.vertical_fov_deg, "vertical field of view, degrees")
      ->capture_default_str();
  depth_cmd->add_option("--min-depth", depth.min_depth, "metres")->capture_default_str();
  depth_cmd->add_option("--max-depth", depth.max_depth, "metres")->capture_default_str();
  depth_cmd->add_option("--noise", depth.noise_sigma, "depth noise std at the offset depth, metres")
      ->capture_default_str();
  depth_cmd->add_option("--noise-quadratic", depth.noise_quadratic, "std growth per squared metre of depth")
      ->capture_default_str();
  depth_cmd->add_option("--noise-offset", depth.noise_offset, "depth of the smallest std, metres")
      ->capture_default_str();
  depth_cmd->add_option("--dropout", depth.dropout, "probability a valid pixel is lost")
      ->capture_default_str();
  depth_cmd->add_option("--max-incidence", depth.max_incidence_deg, "drop more oblique pixels, degrees")
      ->capture_default_str();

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
  size_t turntable_options = 0;  // options of the top level, given alongside a subcommand
  for (const CLI::Option* opt : app.get_options()) turntable_options += opt->count();
  if ((lidar_cmd->parsed() || depth_cmd->parsed()) && turntable_options > 0) {
    std::cerr << "scan2mesh-sim: options before `lidar` or `depth` belong to turntable scans; put the "
                 "subcommand first (see --help)\n";
    return kExitUsage;
  }
  if (lidar_cmd->parsed()) {
    return guarded([&] {
      lidar.lowest_elevation_deg = vfov[0];
      lidar.highest_elevation_deg = vfov[1];
      lidar.no_return = no_return == "zero" ? s2m::NoReturn::kZeroPoint : s2m::NoReturn::kOmit;
      lidar.seed = lidar_args.seed;
      lidar.check();
      return write_sequence("lidar", lidar_args, false, [&](const s2m::TriangleMesh& m, const auto& poses) {
        return s2m::simulate_lidar(m, lidar, poses);
      });
    });
  }
  if (depth_cmd->parsed()) {
    return guarded([&] {
      depth.seed = depth_args.seed;
      depth.check();
      return write_sequence("depth", depth_args, true, [&](const s2m::TriangleMesh& m, const auto& poses) {
        return s2m::simulate_depth_camera(m, depth, poses);
      });
    });
  }
  if (out_dir.empty()) {
    std::cerr << "scan2mesh-sim: give -o DIR, the project folder to write (see --help)\n";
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
      if (mesh.faces.empty())
        throw s2m::IoError(mesh_path, "the file holds no faces (a mesh is needed to scan)");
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
