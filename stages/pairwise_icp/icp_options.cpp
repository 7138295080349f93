// The pairwise_icp section: its schema (decoding, ranges, docs, digest), the cross-field checks and
// the resolution of `auto` lengths into what align() runs on.
#include <cmath>
#include <limits>
#include <string>

#include "config/schema.h"
#include "config/yaml_util.h"
#include "pipeline/core/errors.h"
#include "stages/pairwise_icp/icp.h"

namespace s2m::icp {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

[[noreturn]] void fail(const std::string& message) { throw StageError(kStageName, message); }

}  // namespace

const Schema<IcpOptions>& icp_schema() {
  static const Schema<IcpOptions> schema = [] {
    Schema<IcpOptions> s(kStageName,
                         "Per overlapping pair: refine the initial alignment by ICP and measure its "
                         "fitness, RMSE and information matrix.");
    using O = IcpOptions;
    s.choice(
        "metric", &O::metric,
        {{"point_to_plane", Metric::kPointToPlane},
         {"point_to_point", Metric::kPointToPoint},
         {"symmetric", Metric::kSymmetric},
         {"gicp", Metric::kGeneralized},
         {"ndt", Metric::kNdt}},
        "error minimised: point_to_plane (target normals), point_to_point, symmetric (both clouds' normals), "
        "gicp (generalized ICP, plane-to-plane covariances from both clouds' normals), ndt (normal "
        "distributions of the target's voxels, ndt_voxel)");
    s.choice("point_to_point_solver", &O::point_to_point_solver,
             {{"svd", PointToPointSolver::kSvd}, {"horn", PointToPointSolver::kHorn}},
             "closed form of the point_to_point step: svd (Arun/Umeyama) or horn (unit quaternion)");
    s.choice("association", &O::association,
             {{"closest_point", Association::kClosestPoint},
              {"normal_shooting", Association::kNormalShooting},
              {"projective", Association::kProjective}},
             "partner of a source point: closest_point (nearest target point), normal_shooting (of its 8 "
             "nearest, the one nearest the line along the source normal; needs source normals) or projective "
             "(the nearest of the target points in its 3 x 3 cells of the target's range image, no KD-tree; "
             "needs scans with a range grid or a spinning LiDAR's rings)");
    s.option("ndt_voxel", &O::ndt_voxel, Range::Positive(),
             "metric ndt: edge of the cells whose points' mean and covariance stand for the target");
    s.option("max_iterations", &O::max_iterations, "", Range::Closed(1, 100000),
             "iterations per pyramid level");
    s.option("max_correspondence_distance", &O::max_correspondence_distance, Range::AtLeast(0),
             "pairs farther apart are ignored (finest level; coarser levels scale it); 0 = no limit");
    s.option("correspondence_distance_decay", &O::correspondence_distance_decay, "", Range::OpenClosed(0, 1),
             "factor applied to the correspondence distance after every iteration; 1 = fixed");
    s.option("min_correspondence_distance", &O::min_correspondence_distance, Range::AtLeast(0),
             "the decaying correspondence distance stops at this");
    s.option("outlier_k_sigma", &O::outlier_k_sigma, "robust sigmas", Range::AtLeast(0),
             "reject residuals above k x 1.4826 x median |residual|; 0 = off");
    s.option("trim_fraction", &O::trim_fraction, "", Range::OpenClosed(0, 1),
             "keep this fraction of the correspondences, those with the smallest residuals; 1 = all");
    s.option("max_normal_angle_deg", &O::max_normal_angle_deg, "degrees", Range::Closed(0, 180),
             "reject pairs whose normals differ by more than this; 0 = off (needs normals on both clouds)");
    s.option("reject_boundaries", &O::reject_boundaries,
             "ignore correspondences whose target point lies on the target scan's boundary (needs target "
             "normals)");
    s.option("boundary_radius", &O::boundary_radius, Range::Positive(),
             "neighbourhood radius of the boundary test of reject_boundaries");
    s.option(
        "boundary_angle_deg", &O::boundary_angle_deg, "degrees", Range::Closed(1, 359),
        "a point is on the boundary when its neighbours, seen in its tangent plane, leave a gap this wide");
    s.option("ransac_rejection", &O::ransac_rejection,
             "keep only the largest subset of correspondences consistent with one rigid motion");
    s.option("ransac_threshold", &O::ransac_threshold, Range::Positive(),
             "distance within which a correspondence supports a RANSAC hypothesis");
    s.option("ransac_iterations", &O::ransac_iterations, "", Range::Closed(1, 100000),
             "RANSAC hypotheses per ICP iteration");
    s.choice("kernel", &O::kernel,
             {{"none", RobustKernel::kNone},
              {"huber", RobustKernel::kHuber},
              {"cauchy", RobustKernel::kCauchy},
              {"tukey", RobustKernel::kTukey}},
             "robust kernel of the iteratively reweighted least squares");
    s.option("kernel_scale", &O::kernel_scale, Range::AtLeast(0),
             "kernel parameter k; with adaptive_kernel_scale its lower bound");
    s.option("adaptive_kernel_scale", &O::adaptive_kernel_scale,
             "k = max(kernel_scale, tuning constant x robust sigma of the residuals), every iteration");
    s.option("transformation_epsilon", &O::transformation_epsilon, Range::AtLeast(0),
             "converged when an update moves the source centroid less than this and rotates less than "
             "rotation_epsilon_deg");
    s.option("rotation_epsilon_deg", &O::rotation_epsilon_deg, "degrees", Range::AtLeast(0),
             "rotation part of the transformation_epsilon criterion");
    s.option("euclidean_fitness_epsilon", &O::euclidean_fitness_epsilon, "", Range::AtLeast(0),
             "converged when the inliers' mean squared error changes by at most this fraction; 0 = off");
    s.option("min_correspondences", &O::min_correspondences, "", Range::Closed(3, 1000000000),
             "stop when fewer correspondences survive rejection");
    s.option("levels", &O::levels, "", Range::Closed(1, 10),
             "coarse-to-fine pyramid levels (voxel-subsampled source); 1 = the source as it is");
    s.option("level_voxel_size", &O::level_voxel_size, Range::Positive(),
             "voxel of the finest pyramid level when levels > 1; coarser levels multiply it by level_ratio");
    s.option("level_ratio", &O::level_ratio, "", Range::OpenClosed(1, 100),
             "voxel and correspondence-distance ratio between consecutive pyramid levels");
    s.option("accelerate", &O::accelerate,
             "Besl-McKay acceleration: extrapolate along consistent update directions");
    s.option("seed", &O::seed, "", Range::AtLeast(0), "seed of the RANSAC sampling");
    s.option("overlap_distance", &O::overlap_distance, Range::Positive(),
             "after refinement, a source point within this distance of the target counts as overlapping");
    s.option("min_overlap", &O::min_overlap, "", Range::Closed(0, 1),
             "refined pairs whose overlap (share of source points) is below this are rejected");
    s.option(
        "max_noise_ratio", &O::max_noise_ratio, "", Range::AtLeast(0),
        "refined pairs whose plane RMSE exceeds this multiple of the scans' own noise are rejected; 0 = off");
    s.option("degeneracy_ratio", &O::degeneracy_ratio, "", Range::Closed(0, 1),
             "a refined pair is degenerate along a rotation or translation when its fit sees less than this "
             "share of the motion (a slide along a plane or a corridor: ~0); 0 = never");
    return s;
  }();
  return schema;
}

void check_options(const IcpOptions& o) {
  // Every single-option range is the schema's; what stays here relates options to each other.
  if (const std::string problem = icp_schema().range_problem(o); !problem.empty()) fail(problem);
  if (o.kernel != RobustKernel::kNone && !o.adaptive_kernel_scale && !(o.kernel_scale.value > 0))
    fail("kernel_scale: must be > 0 when adaptive_kernel_scale is false, got " + o.kernel_scale.text());
}

ResolvedIcpOptions resolve(const IcpOptions& o, double resolution, int threads) {
  check_options(o);
  auto length = [&](const Length& l, const char* name) {
    if (l.automatic && !(resolution > 0 && std::isfinite(resolution)))
      fail(std::string(name) + ": '" + l.text() + "' needs a positive scan resolution, got " +
           format_number(resolution));
    return l.resolve(resolution);
  };
  ResolvedIcpOptions s;
  s.options = o;
  s.max_correspondence_distance = length(o.max_correspondence_distance, "max_correspondence_distance");
  if (s.max_correspondence_distance == 0) s.max_correspondence_distance = kInf;
  s.min_correspondence_distance = length(o.min_correspondence_distance, "min_correspondence_distance");
  s.boundary_radius = length(o.boundary_radius, "boundary_radius");
  s.ndt_voxel = length(o.ndt_voxel, "ndt_voxel");
  s.ransac_threshold = length(o.ransac_threshold, "ransac_threshold");
  s.kernel_scale = length(o.kernel_scale, "kernel_scale");
  s.transformation_epsilon = length(o.transformation_epsilon, "transformation_epsilon");
  if (o.levels == 1) {
    s.level_voxel_sizes.push_back(0.0);
  } else {
    const double finest = length(o.level_voxel_size, "level_voxel_size");
    for (int l = o.levels - 1; l >= 0; --l)
      s.level_voxel_sizes.push_back(finest * std::pow(o.level_ratio, l));
  }
  s.threads = std::max(1, threads);
  check(s);
  return s;
}

void check(const ResolvedIcpOptions& s) {
  check_options(s.options);  // the options may have been changed since resolve()
  if (!(s.max_correspondence_distance > 0))
    fail("max_correspondence_distance: must be > 0 (+inf = no limit), got " +
         format_number(s.max_correspondence_distance));
  const auto finite_at_least_zero = [](double v, const char* name) {
    if (!(v >= 0) || !std::isfinite(v))
      fail(std::string(name) + ": must be finite and >= 0, got " + format_number(v));
  };
  finite_at_least_zero(s.min_correspondence_distance, "min_correspondence_distance");
  finite_at_least_zero(s.kernel_scale, "kernel_scale");
  finite_at_least_zero(s.transformation_epsilon, "transformation_epsilon");
  if (s.options.metric == Metric::kNdt && !(s.ndt_voxel > 0 && std::isfinite(s.ndt_voxel)))
    fail("ndt_voxel: must be finite and > 0, got " + format_number(s.ndt_voxel));
  if (s.options.reject_boundaries && !(s.boundary_radius > 0 && std::isfinite(s.boundary_radius)))
    fail("boundary_radius: must be finite and > 0, got " + format_number(s.boundary_radius));
  if (s.options.ransac_rejection && !(s.ransac_threshold > 0 && std::isfinite(s.ransac_threshold)))
    fail("ransac_threshold: must be finite and > 0, got " + format_number(s.ransac_threshold));
  if (s.options.kernel != RobustKernel::kNone && !s.options.adaptive_kernel_scale && !(s.kernel_scale > 0))
    fail("kernel_scale: must be > 0 when adaptive_kernel_scale is false");
  if (s.level_voxel_sizes.empty()) fail("level_voxel_sizes: needs at least one level");
  for (double v : s.level_voxel_sizes)
    if (!(v >= 0) || !std::isfinite(v))
      fail("level_voxel_sizes: each must be finite and >= 0, got " + format_number(v));
  if (s.threads < 1) fail("threads: must be >= 1, got " + std::to_string(s.threads));
}

}  // namespace s2m::icp
