// Poisson reconstruction through CGAL's implicit function, meshed by narrow-band marching
// tetrahedra (ours) or by CGAL's surface mesher (see poisson.h).
#include "stages/surface/poisson.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/facets_in_complex_2_to_triangle_mesh.h>
#include <CGAL/Implicit_surface_3.h>
#include <CGAL/Poisson_reconstruction_function.h>
#include <CGAL/Random.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_default_triangulation_3.h>
#include <CGAL/make_surface_mesh.h>
#include <CGAL/property_map.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <streambuf>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include "pipeline/core/errors.h"
#include "pipeline/core/kdtree.h"
#include "stages/surface/trim.h"

namespace s2m::surface {

namespace {

constexpr const char* kStage = "surface";

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Vector = Kernel::Vector_3;
using PointWithNormal = std::pair<Point, Vector>;
using Function = CGAL::Poisson_reconstruction_function<Kernel>;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// CGAL's Poisson code writes statistics to std::cerr; library code must not print.
class QuietStderr {
 public:
  QuietStderr() : old_(std::cerr.rdbuf(&sink_)) {}
  ~QuietStderr() { std::cerr.rdbuf(old_); }
  QuietStderr(const QuietStderr&) = delete;
  QuietStderr& operator=(const QuietStderr&) = delete;

 private:
  struct NullBuffer : std::streambuf {
    int overflow(int c) override { return traits_type::not_eof(c); }
  };
  NullBuffer sink_;
  std::streambuf* old_;
};

}  // namespace

PoissonResult poisson_reconstruct(const std::vector<Eigen::Vector3f>& points,
                                  const std::vector<Eigen::Vector3f>& normals, const PoissonOptions& options,
                                  int threads, const CancelToken* cancel) {
  if (points.size() != normals.size()) {
    throw StageError(kStage, "poisson: " + std::to_string(points.size()) + " points but " +
                                 std::to_string(normals.size()) + " normals");
  }
  if (points.size() < 10) {
    throw StageError(kStage,
                     "poisson: needs at least 10 oriented points, got " + std::to_string(points.size()));
  }
  if (options.mesher == PoissonMesher::kMarchingTetrahedra && !(options.grid_spacing > 0)) {
    throw StageError(kStage, "grid_spacing: must be > 0");
  }
  if (options.mesher == PoissonMesher::kDelaunay) {
    if (!(options.angle > 0 && options.angle <= 30))
      throw StageError(kStage, "angle: must be in (0, 30] degrees");
    if (!(options.radius > 0)) throw StageError(kStage, "radius: must be > 0");
    if (!(options.distance > 0)) throw StageError(kStage, "distance: must be > 0");
  }
  if (!(options.band_distance >= 0) || !std::isfinite(options.band_distance)) {
    throw StageError(kStage, "band_distance: must be a finite length >= 0 (0 = no band)");
  }
  if (options.band_distance > 0 && options.band_points && options.band_points->empty()) {
    throw StageError(kStage, "band_points: the band needs at least one point");
  }
  threads = std::max(1, threads);
  PoissonResult result;
  result.input_points = points.size();

  std::vector<PointWithNormal> input;
  input.reserve(points.size());
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = points[i].cast<double>();
    const Eigen::Vector3d n = normals[i].cast<double>();
    input.emplace_back(Point(p.x(), p.y(), p.z()), Vector(n.x(), n.y(), n.z()));
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }

  auto start = std::chrono::steady_clock::now();
  // On the heap, so marching tetrahedra can free the triangulation before the band's face test.
  auto owned = std::make_unique<Function>(input.begin(), input.end(),
                                          CGAL::First_of_pair_property_map<PointWithNormal>(),
                                          CGAL::Second_of_pair_property_map<PointWithNormal>());
  Function& function = *owned;
  bool solved = false;
  {
    QuietStderr quiet;
    solved = function.compute_implicit_function(options.smoother_hole_filling);
  }
  if (!solved) throw StageError(kStage, "poisson: CGAL could not solve the Poisson equation");
  result.solve_seconds = seconds_since(start);
  result.triangulation_vertices = function.tr().number_of_vertices();
  if (cancel) cancel->check();

  start = std::chrono::steady_clock::now();
  if (options.mesher == PoissonMesher::kMarchingTetrahedra) {
    const Function::Triangulation& tr = function.tr();
    // The function interpolated linearly in the Delaunay cell holding the point, as CGAL's own
    // operator() does, but with one walk hint per thread so batches run in parallel.
    const BatchEvaluator evaluate = [&](const std::vector<Eigen::Vector3d>& at, std::vector<double>* out) {
      const long long n = static_cast<long long>(at.size());
#pragma omp parallel num_threads(threads)
      {
        Function::Cell_handle hint;
#pragma omp for schedule(static)
        for (long long i = 0; i < n; ++i) {
          const Point q(at[i].x(), at[i].y(), at[i].z());
          hint = tr.locate(q, hint);
          double value = 0;
          if (tr.is_infinite(hint)) {
            const int inf = hint->index(tr.infinite_vertex());
            value = hint->vertex((inf + 1) & 3)->f();
          } else {
            Eigen::Matrix3d m;
            Eigen::Vector3d corner[4];
            for (int k = 0; k < 4; ++k) {
              const Point& c = hint->vertex(k)->point();
              corner[k] = Eigen::Vector3d(c.x(), c.y(), c.z());
            }
            for (int k = 0; k < 3; ++k) m.col(k) = corner[k] - corner[3];
            const Eigen::Vector3d w = m.partialPivLu().solve(at[i] - corner[3]);
            value = w[0] * hint->vertex(0)->f() + w[1] * hint->vertex(1)->f() + w[2] * hint->vertex(2)->f() +
                    (1.0 - w.sum()) * hint->vertex(3)->f();
          }
          (*out)[i] = value;
        }
      }
    };
    // Room around the data for surface the function closes over holes.
    const double margin = 0.25 * (hi - lo).maxCoeff() + 2 * options.grid_spacing;
    BandedLevelSet level = mesh_level_set_near(
        evaluate, points, options.grid_spacing, margin, options.band_distance, options.band_points,
        options.max_cells, threads, cancel, [&] {
          owned.reset();  // the triangulation is freed before the band's face test
          input.clear();
          input.shrink_to_fit();
        });
    move_level_set_into(std::move(level), &result);
  } else {
    using STr = CGAL::Surface_mesher::Surface_mesh_default_triangulation_3_generator<Kernel>::Type;
    using C2t3 = CGAL::Surface_mesh_complex_2_in_triangulation_3<STr>;
    using Surface = CGAL::Implicit_surface_3<Kernel, Function>;
    const Point inner = function.get_inner_point();
    const double bounding_radius = std::sqrt(function.bounding_sphere().squared_radius());
    const double sphere_radius = 5.0 * bounding_radius;
    const double dichotomy_error = options.distance / 1000.0;
    Surface surface(function, Kernel::Sphere_3(inner, sphere_radius * sphere_radius),
                    dichotomy_error / sphere_radius);
    CGAL::Surface_mesh_default_criteria_3<STr> criteria(options.angle, options.radius, options.distance);
    STr tr;
    C2t3 c2t3(tr);
    // The mesher's initial points come from CGAL's default generator, seeded from the clock.
    CGAL::get_default_random() = CGAL::Random(static_cast<unsigned int>(options.seed));
    CGAL::make_surface_mesh(c2t3, surface, criteria, CGAL::Manifold_with_boundary_tag());
    CGAL::Surface_mesh<Point> out;
    CGAL::facets_in_complex_2_to_triangle_mesh(c2t3, out);
    // The complex lists its facets in handle (memory address) order: sort vertices by position
    // and faces by index so equal surfaces give equal meshes.
    std::vector<CGAL::Surface_mesh<Point>::Vertex_index> order(out.vertices().begin(), out.vertices().end());
    std::sort(order.begin(), order.end(), [&](auto a, auto b) { return out.point(a) < out.point(b); });
    std::vector<int32_t> index(out.number_of_vertices() + out.number_of_removed_vertices(), -1);
    for (auto v : order) {
      index[v.idx()] = static_cast<int32_t>(result.mesh.vertices.size());
      const Point& p = out.point(v);
      result.mesh.vertices.emplace_back(p.x(), p.y(), p.z());
    }
    for (auto f : out.faces()) {
      std::array<int32_t, 3> tri{};
      int k = 0;
      for (auto v : CGAL::vertices_around_face(out.halfedge(f), out)) {
        if (k < 3) tri[k] = index[v.idx()];
        ++k;
      }
      if (k != 3) continue;
      // Smallest index first, orientation kept.
      std::rotate(tri.begin(), std::min_element(tri.begin(), tri.end()), tri.end());
      result.mesh.faces.push_back(tri);
    }
    std::sort(result.mesh.faces.begin(), result.mesh.faces.end());
  }
  if (options.mesher != PoissonMesher::kMarchingTetrahedra) result.faces_built = result.mesh.face_count();
  result.mesh_seconds = seconds_since(start);
  return result;
}

}  // namespace s2m::surface
