// The surface stage adapter: merges the preprocessed scans under the global poses into one
// oriented point set, reconstructs a surface (Poisson or advancing front), trims unsupported
// surface, and writes workspace/surface/mesh.ply, merged.ply and surface.yaml.
#pragma once

#include <memory>
#include <string>

#include "config/vocabulary.h"
#include "pipeline/core/mesh_check.h"
#include "pipeline/stage/stage.h"
#include "stages/surface/advancing_front.h"
#include "stages/surface/colorize.h"
#include "stages/surface/decimate.h"
#include "stages/surface/holes.h"
#include "stages/surface/merge.h"
#include "stages/surface/mls.h"
#include "stages/surface/poisson.h"
#include "stages/surface/quality.h"
#include "stages/surface/trim.h"

namespace s2m::surface {

inline constexpr const char* kSurfaceStageName = "surface";

std::unique_ptr<Stage> make_surface_stage();

// workspace/surface/mesh.ply: binary PLY, vertex normals.
std::string surface_mesh_path(const Workspace& ws);
// workspace/surface/merged.ply: the merged aligned cloud (x y z nx ny nz float, scan ushort =
// index of the scan in project order).
std::string surface_cloud_path(const Workspace& ws);
// The stage report: mesh figures and trimming (no timings, so it is reproducible).
std::string surface_report_path(const Workspace& ws);

enum class SurfaceMethod { kAuto, kPoisson, kMls, kAdvancingFront };
enum class SurfaceSource { kPreprocessed, kFullResolution };
const char* method_name(SurfaceMethod method);  // as the project file spells it

// What the user writes under `stages.surface:`. `auto` lengths are multiples of the project's
// scan resolution (preprocess summary).
struct SurfaceOptions {
  SurfaceMethod method = SurfaceMethod::kAuto;          // reconstruction algorithm (auto: see auto_method)
  SurfaceSource source = SurfaceSource::kPreprocessed;  // which points are merged
  Length thin = Length::Auto(2.0);                      // thinning grid for the reconstruction input; 0 = off
  // Poisson
  PoissonMesher mesher =
      PoissonMesher::kMarchingTetrahedra;   // how the implicit function's zero set is meshed
  Length grid_spacing = Length::Auto(2.0);  // marching tetrahedra cube edge
  int depth = 0;  // octree-depth equivalent: grid_spacing = largest extent / 2^depth; 0 = use grid_spacing
  double angle = 20;                    // Delaunay mesher: minimum facet angle, degrees
  Length radius = Length::Auto(3.0);    // Delaunay mesher: largest surface Delaunay ball radius
  Length distance = Length::Auto(0.3);  // Delaunay mesher: largest ball centre to surface distance
  bool smoother_hole_filling = false;   // CGAL's two-pass refinement (smoother over holes, slower)
  int seed = 1;                         // Delaunay mesher's random initial points
  // MLS (meshed like Poisson's marching tetrahedra: grid_spacing, depth)
  Length kernel_radius = Length::Auto(3.0);  // h of the Gaussian weights
  int neighbors = 16;                        // nearest points each value averages
  // Advancing front
  double radius_ratio_bound = 5.0;  // CGAL's radius_ratio_bound
  double beta = 0.52;               // CGAL's beta, radians
  // Trimming (Poisson closes every hole; this removes what the data does not support)
  bool watertight = false;                   // keep the closed surface: no trimming at all
  Length trim_distance = Length::Auto(3.0);  // drop faces with a probe point farther from the data; 0 = off
  double min_density = 0;  // drop faces with fewer points per resolution^2 around them; 0 = off
  Length density_radius = Length::Auto(4.0);  // radius the density is counted in
  double min_component_share = 0.01;          // drop pieces with less than this share of the area; 0 = off
  // Hole filling (holes.h), after trimming: holes whose border is at most this long are closed;
  // 0 = off.
  Length fill_holes = Length::Auto(30.0);
  // Per-vertex quality fields (quality.h) in mesh.ply: distance to the data, point density and
  // scan count within density_radius.
  bool vertex_quality = true;
  // Divide out each scan's colour gain, estimated where the scans overlap, before blending.
  bool balance_colors = true;
  // Vertex colours (colorize.h), last: from the merged points within this of each vertex (the
  // scans' colours, else their intensity as grey); 0 = none.
  Length color_radius = Length::Auto(2.0);
  // Decimation (decimate.h), after hole filling: collapses that keep each vertex within this of
  // its faces' planes; 0 = off. decimate_faces stops earlier at a face count (0 = no count).
  Length decimate_error = Length::Auto(0.25);
  int decimate_faces = 0;
};

// The declaration of section "surface": YAML decoding, validation, docs and digest.
const Schema<SurfaceOptions>& surface_schema();

// What `auto` becomes: mls when more than half of the posed scans have a scanner position inside
// the merged points' bounding box (scanners inside a scene: LiDAR, a depth camera in a room), so
// the mesh follows the data and closes nothing; poisson otherwise (an object seen from outside).
// A watertight surface or trim_distance 0 always needs poisson; other methods stay as given.
SurfaceMethod auto_method(const SurfaceOptions& options, const MergedCloud& merged);

// Cross-field checks; throws StageError("surface", "FIELD: why").
void check_options(const SurfaceOptions& options);

// Every length resolved, as used.
struct ResolvedLengths {
  double resolution = 0;
  double thin = 0;
  double grid_spacing = 0;
  double radius = 0;
  double distance = 0;
  double kernel_radius = 0;
  double trim_distance = 0;
  double density_radius = 0;
  double min_density = 0;  // points per unit area
  double fill_holes = 0;
  double decimate_error = 0;
  double color_radius = 0;
};

struct SurfaceResult {
  TriangleMesh mesh;  // cleaned, with vertex normals
  SurfaceMethod method = SurfaceMethod::kPoisson;  // the method used (auto resolved)
  ResolvedLengths lengths;
  size_t merged_points = 0;
  size_t reconstruction_points = 0;   // after thinning
  size_t triangulation_vertices = 0;  // Poisson: CGAL's refined Delaunay triangulation
  size_t function_evaluations = 0;    // Poisson, marching tetrahedra
  // Poisson, marching tetrahedra, trimmed by distance: meshed only in the band of cubes where that
  // trimming could keep surface, and the faces there with a probe beyond trim_distance dropped at
  // once, so every raw face already passes the distance rule (which trimming then skips).
  bool banded = false;
  size_t faces_built = 0;         // faces the reconstruction made (band-edge faces included)
  size_t band_faces_dropped = 0;  // of those, dropped at the band's edge
  size_t raw_vertices = 0;        // as reconstructed, before trimming and cleaning
  size_t raw_faces = 0;
  size_t vertices_split = 0;  // bow-tie vertices given one copy per extra fan (after trimming)
  bool trimmed = false;
  surface::TrimReport trim;
  bool holes_filled = false;  // the hole step ran (it may have found nothing to fill)
  surface::HoleReport holes;
  surface::ColorReport colors;
  bool decimated = false;
  surface::DecimateReport decimation;
  MeshReport report;  // of the mesh as written
  double thin_seconds = 0;
  double solve_seconds = 0;  // Poisson implicit function
  double mesh_seconds = 0;   // meshing (Poisson), the whole MLS or the whole advancing front
  double trim_seconds = 0;
  double clean_seconds = 0;
  double holes_seconds = 0;
  double decimate_seconds = 0;

  std::string brief() const;  // one line for `status`
};

// The whole surface computation in memory: thin -> reconstruct -> trim (unless watertight) ->
// clean -> vertex normals. With watertight (or trim_distance 0) Poisson meshes every level-set
// piece through the data in full; otherwise only within the trim band (see `banded`). `resolution` (> 0)
// resolves the `auto` lengths. Throws StageError or Cancelled. Identical output for any thread count.
SurfaceResult reconstruct_surface(const MergedCloud& merged, const SurfaceOptions& options, double resolution,
                                  int threads = 1, const CancelToken* cancel = nullptr);

}  // namespace s2m::surface
