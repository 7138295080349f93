// The surface section: its schema (decoding, ranges, docs, digest) and the cross-field checks.
#include <string>

#include "config/schema.h"
#include "pipeline/core/errors.h"
#include "stages/surface/surface_stage.h"

namespace s2m::surface {

namespace {

[[noreturn]] void bad(const std::string& what) { throw StageError(kSurfaceStageName, what); }

}  // namespace

const Schema<SurfaceOptions>& surface_schema() {
  static const Schema<SurfaceOptions> schema = [] {
    Schema<SurfaceOptions> s(
        kSurfaceStageName,
        "Merge the aligned scans into one oriented point set and reconstruct a mesh (CGAL "
        "Poisson or advancing front), trimming surface the data does not support.");
    using O = SurfaceOptions;
    s.choice("method", &O::method,
             {{"auto", SurfaceMethod::kAuto},
              {"poisson", SurfaceMethod::kPoisson},
              {"mls", SurfaceMethod::kMls},
              {"advancing_front", SurfaceMethod::kAdvancingFront}},
             "auto: mls when most scanners stand inside the data's bounding box (a scene), else poisson (an "
             "object); poisson: implicit surface, closes holes (then trimmed); mls: moving-least-squares "
             "distance to the "
             "points' tangent planes, meshed near the data only (no global solve, open where the data end); "
             "advancing_front: interpolates the points, for clean dense data");
    s.choice(
        "source", &O::source,
        {{"preprocessed", SurfaceSource::kPreprocessed}, {"full_resolution", SurfaceSource::kFullResolution}},
        "points merged: the preprocessed (downsampled) clouds, or every valid scan point with normals "
        "recomputed (preprocess defaults, no voxel grid)");
    s.option("thin", &O::thin, Range::AtLeast(0),
             "grid spacing the merged points are thinned to before reconstruction (overlaps no longer "
             "dominate); 0 = off");
    s.choice(
        "mesher", &O::mesher,
        {{"marching_tetrahedra", PoissonMesher::kMarchingTetrahedra}, {"delaunay", PoissonMesher::kDelaunay}},
        "poisson: zero set meshed on a narrow-band grid (fast, fine, deterministic) or by CGAL's surface "
        "mesher (angle, radius, distance; CGAL 5.5 refines in memory-address order: not reproducible)");
    s.option("grid_spacing", &O::grid_spacing, Range::Positive(),
             "poisson (marching_tetrahedra) and mls: cube edge of the level-set grid (mesh detail)");
    s.option("depth", &O::depth, "", Range::Closed(0, 19),
             "poisson (marching_tetrahedra) and mls: octree-depth equivalent, grid_spacing = largest extent "
             "of the points / 2^depth; 0 = use grid_spacing");
    s.option("kernel_radius", &O::kernel_radius, Range::Positive(),
             "mls: radius h of the Gaussian weights exp(-d^2/h^2) of the neighbours' tangent planes");
    s.option("neighbors", &O::neighbors, "", Range::Closed(1, 256),
             "mls: nearest thinned points each value of the function averages");
    s.option("angle", &O::angle, "degrees", Range::OpenClosed(0, 30),
             "poisson, delaunay mesher: lower bound of the facet angles");
    s.option("radius", &O::radius, Range::Positive(),
             "poisson, delaunay mesher: upper bound of the surface Delaunay ball radii");
    s.option("distance", &O::distance, Range::Positive(),
             "poisson, delaunay mesher: upper bound of the distance from a ball centre to the surface");
    s.option("smoother_hole_filling", &O::smoother_hole_filling,
             "poisson: CGAL's two-pass Delaunay refinement, smoother surface over holes, about twice the "
             "solve time");
    s.option("seed", &O::seed, "", Range::AtLeast(0),
             "poisson, delaunay mesher: seed of its random initial points");
    s.option("radius_ratio_bound", &O::radius_ratio_bound, "", Range::Positive(),
             "advancing_front: CGAL's radius_ratio_bound (larger accepts longer triangles at the border)");
    s.option("beta", &O::beta, "radians", Range::Closed(0.01, 1.5),
             "advancing_front: CGAL's beta wedge angle");
    s.option("watertight", &O::watertight, "keep the closed Poisson surface: no trimming");
    s.option("trim_distance", &O::trim_distance, Range::AtLeast(0),
             "drop faces with a probe point (corner, edge midpoint, centroid) farther than this from the "
             "merged points; 0 = off");
    s.option("min_density", &O::min_density, "points per resolution^2", Range::AtLeast(0),
             "drop faces with fewer merged points per area around their centroid; 0 = off");
    s.option("density_radius", &O::density_radius, Range::Positive(),
             "radius around a face centroid the density is counted in");
    s.option("min_component_share", &O::min_component_share, "", Range::Closed(0, 1),
             "after trimming, drop face-connected pieces with less than this share of the area; 0 = off");
    s.option("fill_holes", &O::fill_holes, Range::AtLeast(0),
             "after trimming, fill every hole whose border is at most this long (CGAL's triangulate, refine "
             "and fair); longer borders stay open; 0 = off");
    s.option("vertex_quality", &O::vertex_quality,
             "write per-vertex quality in mesh.ply: distance_to_data, point_density (points per unit^2) and "
             "scan_count, within density_radius");
    s.option("color_radius", &O::color_radius, Range::AtLeast(0),
             "vertex colours: Gaussian-weighted mean of the merged points' colours (else intensity as grey) "
             "within this of each vertex; 0 = no colours");
    s.option("balance_colors", &O::balance_colors,
             "vertex colours: first divide out each scan's R, G, B gain, estimated from the colour ratios "
             "where scans overlap (exposure and white balance differences)");
    s.option("decimate_error", &O::decimate_error, Range::AtLeast(0),
             "decimate by quadric edge collapses (Garland-Heckbert) that keep every vertex within this of "
             "the planes of the faces it replaces (borders kept); 0 = off");
    s.option(
        "decimate_faces", &O::decimate_faces, "faces", Range::AtLeast(0),
        "decimation stops at this many faces (within decimate_error); 0 = as far as decimate_error allows");
    return s;
  }();
  return schema;
}

void check_options(const SurfaceOptions& o) {
  // Every single-option range is the schema's; what stays here relates options to each other.
  if (const std::string problem = surface_schema().range_problem(o); !problem.empty()) bad(problem);
  if (o.method == SurfaceMethod::kMls && o.watertight)
    bad("watertight: method mls meshes only near the data and closes no hole; use method poisson");
  if (o.method == SurfaceMethod::kMls && !(o.trim_distance.value > 0))
    bad("trim_distance: method mls needs a band around the data (> 0)");
  if (o.decimate_faces > 0 && !(o.decimate_error.value > 0))
    bad("decimate_faces: needs decimate_error > 0 (the bound every collapse keeps)");
}

const char* method_name(SurfaceMethod method) {
  switch (method) {
    case SurfaceMethod::kAuto:
      return "auto";
    case SurfaceMethod::kPoisson:
      return "poisson";
    case SurfaceMethod::kMls:
      return "mls";
    case SurfaceMethod::kAdvancingFront:
      return "advancing_front";
  }
  return "?";
}

}  // namespace s2m::surface
