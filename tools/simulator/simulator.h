// The virtual range scanner: ray-casts organised range images of a triangle mesh from a turntable
// rig and returns them as scans with ground-truth poses, the known answers of the pipeline's tests.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/core/point_cloud.h"
#include "tools/simulator/shapes.h"

namespace s2m {

// Where the scanner stands and what it records. Lengths are in the mesh's units.
struct ScannerRig {
  int ring_views = 8;             // views on the turntable ring, evenly spaced in azimuth (>= 0)
  double elevation_deg = 20;      // ring elevation above the object's xy plane, degrees (-89..89)
  double distance = 0;            // scanner-to-centre distance; 0 = 3x the bounding radius
  bool top_view = false;          // one more view from straight above (+z)
  bool bottom_view = false;       // one more view from straight below (-z)
  int rows = 240;                 // image rows (row 0 is the top row)
  int cols = 320;                 // image columns (column 0 is the left column)
  double fov_deg = 40;            // VERTICAL field of view, degrees; horizontal follows from cols/rows
  double noise_sigma = 0;         // std of Gaussian range noise along the ray, mesh units
  double dropout = 0;             // probability that a valid return is dropped, [0, 1)
  double max_incidence_deg = 80;  // returns hitting the surface more obliquely are dropped (0..90]
  double yaw_jitter_deg = 0;      // each view's azimuth is perturbed uniformly within +-this, degrees
  bool store_normals = false;     // also store the hit triangle's unit normal (facing the scanner)
  double texture_period = 0;      // > 0: points carry texture_color() of their true hit (mesh units)
  double gain_spread = 0;         // each view's colours times a gain uniform in 1 +- this, [0, 1)
  uint64_t seed = 1;              // every random draw derives from it (and the view index)

  // Throws std::invalid_argument naming the first field out of range.
  void check() const;
  int view_count() const { return ring_views + (top_view ? 1 : 0) + (bottom_view ? 1 : 0); }
};

// One simulated range image. The cloud is in its own scan frame: scanner at the origin looking
// along -z, x right and y up in the image, so visible points have z < 0 and normals facing the
// scanner have positive z (the Stanford convention: the viewing direction is +z). `pose` maps the
// scan frame into the world (= object) frame: p_world = pose * p_scan.
struct SimulatedScan {
  std::string name;  // "view_00", "view_01", ...: sorts in view order
  PointCloud cloud;  // points in row-major grid order, grid rows x cols, sensor origin/direction set
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

// The object's texture, as 0-255 RGB of a world point before any view's gain: three sinusoidal
// bands of period `period`, one per channel along x, y and z (mean 127.5, amplitude 100), so each
// colour is known everywhere and no two nearby points differ by much.
Eigen::Vector3d texture_color(const Eigen::Vector3d& world, double period);

// View `view_index`'s colour gain: 1 + gain_spread * u, u uniform in [-1, 1) from (seed, view).
double view_gain(const ScannerRig& rig, int view_index);

// The views' poses (scan -> world) in order: ring views by increasing azimuth starting on the +x
// side of the object, then top, then bottom. They look at the centre of the mesh's bounding box.
// Ring view k sits at centre + D (cos e cos a_k, cos e sin a_k, sin e), a_k = 360 k / ring_views
// (+ jitter); its image up is the projection of world +z. Top/bottom views have image up = +y.
std::vector<Eigen::Isometry3d> rig_view_poses(const TriangleMesh& mesh, const ScannerRig& rig);

// Scan names for `count` views: view_00 .. (more digits when count > 100).
std::vector<std::string> view_names(int count);

// Simulates every view of the rig. Deterministic for a given (mesh, rig), and identical for any
// number of OpenMP threads: each view draws from its own generator seeded by (seed, view index),
// one fixed set of draws per grid cell in row-major order. Throws std::invalid_argument for a bad
// rig or an empty mesh.
std::vector<SimulatedScan> simulate_scans(const TriangleMesh& mesh, const ScannerRig& rig);

// Same, from given scan -> world poses (the rig supplies image size, optics, noise and seed;
// its view placement fields are ignored). Scan i is named view_names(poses.size())[i].
std::vector<SimulatedScan> simulate_scans_from_poses(const TriangleMesh& mesh, const ScannerRig& rig,
                                                     const std::vector<Eigen::Isometry3d>& poses);

// Writes a ready-to-run project: DIR/scans/<name>.ply (binary PLY with the range grid when the
// cloud has one, and the sensor origin / view direction as obj_info), DIR/ground_truth.conf
// (Stanford format, file names relative to scans/), and DIR/project.yaml (name, workspace: work,
// scans: {directory: scans, glob: "*.ply"}, ground_truth). When `reference_mesh` is given it is
// also written as DIR/reference.ply and named in the project as `reference_mesh: reference.ply`.
// When `initial_poses` is given (one scan -> world pose per scan, e.g. odometry) it is written as
// DIR/odometry.conf and named as `initial_poses: odometry.conf`. `name` may hold only letters,
// digits, '_', '-' and '.' (std::invalid_argument otherwise, as for a wrong number of initial
// poses); files are written atomically, IoError on failure.
void write_simulated_project(const std::string& dir, const std::string& name,
                             const std::vector<SimulatedScan>& scans,
                             const TriangleMesh* reference_mesh = nullptr,
                             const std::vector<Eigen::Isometry3d>* initial_poses = nullptr);

// Writes a triangle mesh as binary PLY (double vertices, int indices) through pipeline/core/ply.
void write_mesh_ply(const std::string& path, const TriangleMesh& mesh);

}  // namespace s2m
