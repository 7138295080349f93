// Preprocessing of one scan: drop invalid points, statistical outlier removal, range-grid normals,
// voxel downsampling and PCA normals with a consistent orientation. Plain functions over PointCloud:
// no files and no YAML (the stage adapter in preprocess_stage.h does that).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "config/vocabulary.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/point_cloud.h"
#include "pipeline/core/progress.h"

namespace s2m::preprocess {

// How the sign of each normal is decided (docs/stages/preprocess.md, "Orientation").
enum class NormalOrientation {
  kAuto,  // grid if the scan has one, else a mesh scan's winding, else the sensor origin (the scan origin when the file names none)
  kGrid,           // range-grid winding (needs a grid); points without a grid normal fall back as in kAuto
  kSensor,         // toward the sensor origin stored in the scan (needs one)
  kViewDirection,  // toward the view direction (the scan's own, else the option)
};

struct PreprocessOptions {
  // Range limits: points nearer to or farther from the sensor (its origin when the file gives
  // one, else the scan origin) are dropped before anything else; 0 = no limit. Absolute lengths
  // (the resolution is measured after them): the vehicle or operator near a LiDAR, the sparse far
  // returns.
  Length min_range = Length::Absolute(0.0);
  Length max_range = Length::Absolute(0.0);
  // Crop box: only points inside this axis-aligned box of the scan's own (file) frame are kept,
  // with the range limits; absolute coordinates in scan units. Default: none (no crop).
  AxisBox crop_box;
  // Statistical outlier removal (as PCL's StatisticalOutlierRemoval): a point whose mean distance
  // to its outlier_neighbors nearest neighbours exceeds mean + outlier_std_ratio * std of that
  // distance over the scan is dropped.
  bool remove_outliers = true;
  int outlier_neighbors = 16;      // k of the mean neighbour distance (the point itself not counted)
  double outlier_std_ratio = 3.0;  // threshold, in standard deviations above the scan's mean
  // ...and only when that distance also exceeds outlier_min_ratio times the scan's median of it:
  // the sparser points along a clean scan's borders (up to ~2x the median) are kept. 0 = PCL's rule.
  double outlier_min_ratio = 3.0;
  // Edge of the cubic downsampling voxels (points in a voxel -> their centroid); 0 keeps every point.
  Length voxel_size = Length::Auto(1.5);
  // PCA normals: the normal_neighbors nearest points (the point included), limited to normal_radius.
  int normal_neighbors = 20;
  Length normal_radius = Length::Auto(8.0);  // neighbours farther than this are not fitted; 0 = no limit
  // A point with fewer neighbours than this inside normal_radius keeps its grid normal, or is dropped.
  int min_neighbors_for_normal = 6;
  NormalOrientation orientation = NormalOrientation::kAuto;  // how normal signs are decided
  // Unit direction from the surface toward the scanner in the scan frame, for scans whose file
  // gives neither a sensor origin nor a view direction.
  Eigen::Vector3d view_direction = Eigen::Vector3d(0, 0, 1);
  // Grid triangles with an edge longer than this span a depth discontinuity and are not used.
  Length max_edge = Length::Auto(8.0);
  // The project's resolution, which every `auto` length is a multiple of: `auto*K` is K times the
  // measured one (the median spacing of the scans, or 3 x their noise when coarser); a length
  // fixes it, so each scan's preprocessing depends on that scan alone (adding a scan leaves the
  // others as they are).
  Length resolution = Length::Auto(1.0);
  // A scan with fewer valid points in range cannot be registered (too few for keypoints, normals
  // and a fit): preprocess fails naming it rather than let it skew the project's resolution, or
  // (small_scans: skip) leaves it out of the project's statistics and of every later stage.
  int min_points = 100;
  bool skip_small_scans = false;
};

// The declaration of section "preprocess": YAML decoding, validation, docs and digest.
const Schema<PreprocessOptions>& preprocess_schema();

// Cross-field checks the schema cannot express (e.g. min_neighbors_for_normal <= normal_neighbors).
// Throws StageError("preprocess", "FIELD: why").
void check_options(const PreprocessOptions& options);

// ---- the steps, each usable on its own ----------------------------------------------------------

// Removes the points flagged false in `keep` (size = cloud.size()) from every per-point array,
// remapping the grid: cells of removed points become -1, the others point to the new indices.
// Returns how many points were removed.
size_t remove_points(PointCloud& cloud, const std::vector<bool>& keep);

// Finite and not exactly (0, 0, 0): LiDAR and terrestrial scanners write their no-returns there,
// and no surface a scanner sees lies exactly at its own origin.
bool is_valid_point(const Eigen::Vector3f& p);

struct DropInvalidResult {
  size_t dropped = 0;  // points with a NaN or Inf coordinate, or exactly (0, 0, 0) (a no-return)
  size_t kept = 0;
};
DropInvalidResult drop_invalid(PointCloud& cloud);

// Drops the points nearer than min_range or farther than max_range (each <= 0: no limit) from the
// sensor origin (the scan origin when the cloud has none). Returns how many were dropped.
size_t drop_out_of_range(PointCloud& cloud, double min_range, double max_range);

// Drops the points outside `box` (bounds inclusive; a disabled box keeps every point). Returns how
// many were dropped.
size_t drop_outside_box(PointCloud& cloud, const AxisBox& box);

struct OutlierResult {
  size_t removed = 0;
  size_t kept = 0;
  double mean_distance = 0;  // over the scan, of each point's mean distance to its k neighbours
  double std_distance = 0;
  double median_distance = 0;
  double threshold = 0;  // max(mean + std_ratio * std, min_ratio * median)
};
// Statistical outlier removal: drops the points whose mean distance to their `neighbors` nearest
// exceeds max(mean + std_ratio * std, min_ratio * median) of that distance over the scan.
// Scans with at most `neighbors` points are left alone.
OutlierResult remove_statistical_outliers(PointCloud& cloud, int neighbors, double std_ratio,
                                          double min_ratio, int threads);

struct GridNormalResult {
  size_t with_normal = 0;     // points touching at least one usable grid triangle
  size_t without_normal = 0;  // isolated in the grid, or only long-edged triangles around them
  size_t triangles = 0;       // usable triangles
  size_t long_triangles = 0;  // triangles skipped for an edge > max_edge
  bool flipped = false;       // the winding's set faced away from the scanner and was reversed
  size_t facing_scanner = 0;  // of with_normal, after the flip
};
// Per-point normals from the triangles of adjacent grid cells (two per 2x2 quad, split along the
// shorter diagonal; one when a corner is empty), area-weighted. The grid winding orients every
// normal alike; the whole set is then flipped when most of it faces away from the scanner (toward
// the sensor origin when known, else along view_direction). Writes cloud.normals: a unit normal,
// or zero for points without one. Needs a grid (returns all without_normal otherwise).
GridNormalResult compute_grid_normals(PointCloud& cloud, double max_edge,
                                      const Eigen::Vector3d& view_direction, int threads);

struct VoxelResult {
  size_t points_in = 0;
  size_t voxels = 0;  // = points out
};
// Replaces the points of each occupied voxel by their centroid; normals (zero = none), colours
// and intensities are averaged alike (an averaged normal is renormalised, or zero when none or
// they cancel). The voxels are cubes of edge voxel_size in the cloud's intrinsic frame
// (pipeline/core/intrinsic_frame.h), and the output lists them in the order of their first input
// point, without a grid: a scan moved rigidly before the run gives the same points, moved, in
// the same order (a grid fixed in the scan's frame picked other points and flipped marginal pair
// decisions downstream). voxel_size <= 0 leaves the cloud as it is. The points must be finite (the
// chain drops invalid points first): one NaN would move every point's cell through the frame.
VoxelResult voxel_downsample(PointCloud& cloud, double voxel_size, int threads);

struct NormalResult {
  size_t estimated = 0;       // PCA normals
  size_t kept_reference = 0;  // too few neighbours: the reference normal was kept
  size_t dropped = 0;         // too few neighbours and no reference normal: point removed
  size_t oriented_by_reference = 0;
  size_t oriented_by_sensor = 0;
  size_t oriented_by_view = 0;
  // Normals the reference turned away from the scanner (where orienting toward the sensor or view
  // direction would have decided the other way): grazing points, mostly.
  size_t flipped_by_reference = 0;
};
struct NormalOptions {
  int neighbors = 20;         // k nearest, the point included
  double radius = 0;          // neighbours farther are ignored; <= 0: no limit
  int min_neighbors = 3;      // fewer inside radius: no PCA normal
  bool use_reference = true;  // orient by cloud.normals (non-zero entries) where present
  bool use_sensor = true;     // else toward cloud.sensor.origin, when known
  Eigen::Vector3d view_direction = Eigen::Vector3d(0, 0, 1);  // else along this
};
// PCA normals (eigenvector of the smallest eigenvalue of the neighbourhood covariance). On input,
// non-zero cloud.normals are reference normals that decide the sign (dot product > 0); on output
// cloud.normals holds a unit normal per point. Points with neither a PCA nor a reference normal
// are removed.
NormalResult estimate_normals(PointCloud& cloud, const NormalOptions& options, int threads);

// ---- the whole chain ----------------------------------------------------------------------------

struct PreprocessSummary {
  size_t points_in = 0;
  size_t invalid = 0;    // NaN/Inf and (0,0,0) points dropped
  size_t out_of_range = 0;  // outside min_range / max_range
  size_t cropped = 0;       // outside crop_box
  size_t outliers = 0;   // statistical outliers dropped
  size_t voxels = 0;     // points after downsampling
  size_t no_normal = 0;  // dropped for lack of neighbours to fit a normal
  size_t points_out = 0;
  double resolution = 0;       // this scan's own median spacing (valid points)
  double resolution_used = 0;  // what `auto` lengths were resolved against
  double voxel_size = 0;       // resolved lengths used
  double normal_radius = 0;
  double max_edge = 0;
  std::string orientation;  // rule applied: grid, sensor or view_direction
  // The grid's projection as fitted ("rational, 0.0021 px"), or why none ("none: ..."); empty
  // without a grid.
  std::string projection;
  GridNormalResult grid;    // zero when the grid was not used
  NormalResult normals;
  double seconds = 0;  // wall time (varies between runs: metrics only)

  std::string brief() const;  // one line: "40256 -> 25030 points (0 invalid, 3 outliers), ..."
};

struct PreprocessResult {
  PointCloud cloud;  // downsampled points with oriented unit normals; no grid (kept when voxel_size is 0)
  PreprocessSummary summary;
};

// Runs the chain: drop invalid -> outliers -> grid normals -> voxel downsample -> PCA normals,
// oriented per options.orientation. `resolution` resolves `auto` lengths; <= 0 uses the scan's own.
// Throws StageError when the scan has no valid point, or when the orientation asks for a grid or
// sensor origin the scan lacks; Cancelled between steps when `cancel` says so. Output identical
// for any thread count. `own_resolution` > 0 is the scan's own resolution as the caller measured
// it (scan_resolution of the input after the range limits and the crop box), saving the
// measurement; 0 measures it here.
PreprocessResult preprocess_scan(PointCloud input, const PreprocessOptions& options, double resolution,
                                 int threads, const CancelToken* cancel = nullptr, double own_resolution = 0);

// The unit of a scan's `auto` lengths: its median nearest-neighbour spacing, or, where the scan
// samples along lines far apart (scan lines, LiDAR rings), kAcrossShare of the spacing between the
// lines when that is larger, so that neighbourhoods of a few resolutions reach the next line (a
// normal fitted to one ring is undefined). Isotropic samplings (across <= 1.6 x along) keep the
// nearest-neighbour spacing. Valid points only (the cloud is not changed).
constexpr double kAcrossShare = 0.5;

// The project's working resolution: the median spacing of the scans, or kNoiseScale times their
// median own plane noise (self_plane_noise of the preprocessed clouds) when that is larger. A
// length below a few noise sigmas carries no geometry: overlap, correspondence and acceptance
// distances must exceed the noise however finely the scanner samples (a LiDAR with 2 cm noise
// samples a nearby wall every 6 mm). On the bunny and the LiDAR pair the spacing wins (noise x 3
// = 0.22 and 27 mm against 0.53 and 53 mm): their resolution is the sampling's.
constexpr double kNoiseScale = 3.0;
double working_resolution(double spacing, double noise);
double resolution_of(const SurfaceSpacing& spacing);
double scan_resolution(const PointCloud& cloud, int threads);

}  // namespace s2m::preprocess
