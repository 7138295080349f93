// Pairwise ICP refinement of one scan against another: the options (section "pairwise_icp"), their
// resolution to absolute numbers, and icp::align over in-memory clouds. No files and no YAML here;
// docs/stages/pairwise_icp.md describes the algorithms.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "config/vocabulary.h"
#include "pipeline/core/icp_factor.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh_closest.h"
#include "pipeline/core/point_cloud.h"
#include "pipeline/core/progress.h"
#include "pipeline/core/rigid_fit.h"
#include "pipeline/core/robust_kernel.h"

namespace s2m::icp {

inline constexpr const char* kStageName = "pairwise_icp";

// How a moved source point finds its target partner.
enum class Association {
  kClosestPoint,    // the nearest target point
  kNormalShooting,  // of the nearest target points, the one nearest the line along the source normal
  kProjective,      // the nearest target point projecting near it in the target's range image
};

enum class PointToPointSolver {
  kSvd,   // Arun / Umeyama with the reflection fix
  kHorn,  // Horn's unit quaternion
};

// What the user writes under `pairwise_icp:`. Lengths are in scan units or `auto` (x resolution).
struct IcpOptions {
  // Error metric minimised. Symmetric by default: on curved scans point_to_plane's tangent planes
  // bias the fit along weakly constrained directions (docs/stages/pairwise_icp.md).
  Metric metric = Metric::kSymmetric;
  PointToPointSolver point_to_point_solver = PointToPointSolver::kSvd;  // closed form for point_to_point
  Association association = Association::kClosestPoint;                 // partner search (not ndt's)
  int max_iterations = 50;                                              // per pyramid level
  // Correspondences farther apart than this are ignored (at the finest level; coarser levels
  // scale it by their voxel ratio). 0 = no limit.
  Length max_correspondence_distance = Length::Auto(3.0);
  double correspondence_distance_decay = 1.0;  // factor applied to the distance after each iteration, (0, 1]
  Length min_correspondence_distance = Length::Auto(2.0);  // the decay stops here
  double outlier_k_sigma = 0;       // reject residuals > k x robust sigma (1.4826 x median |r|); 0 = off
  double trim_fraction = 1.0;       // keep this fraction of correspondences with the smallest residuals
  // Reject pairs whose normals differ by more; 0 = off (needs normals). On by default: near a thin
  // part (an ear, a sheet seen from both sides) the nearest neighbour may be the far side's, facing
  // away, and such pairs pull good alignments off (docs/stages/pairwise_icp.md).
  double max_normal_angle_deg = 45;
  // Ignore correspondences whose target point lies on the target scan's boundary (Turk & Levoy
  // 1994): a source point beyond the target's border has its nearest neighbour there, off the
  // surface's continuation, and pulls the pose (needs target normals; ignored without them).
  bool reject_boundaries = true;
  Length boundary_radius = Length::Auto(4.0);  // neighbourhood of the boundary test
  Length ndt_voxel = Length::Auto(4.0);        // metric ndt: edge of the target's distribution cells
  double boundary_angle_deg = 90;  // a point is on the boundary when its neighbours leave a gap this wide
  bool ransac_rejection = false;   // keep only the largest rigidly consistent subset (PCL SampleConsensus)
  Length ransac_threshold = Length::Auto(3.0);  // inlier distance of the RANSAC model
  int ransac_iterations = 100;                  // hypotheses per ICP iteration
  RobustKernel kernel = RobustKernel::kNone;    // IRLS weighting of the residuals
  Length kernel_scale = Length::Auto(1.0);      // kernel parameter k (lower bound when adaptive)
  bool adaptive_kernel_scale = true;  // k = max(kernel_scale, tuning constant x robust sigma) per iteration
  Length transformation_epsilon =
      Length::Auto(1e-4);                   // converged: update moves the centroid less than this...
  double rotation_epsilon_deg = 1e-4;       // ...and rotates less than this, degrees
  double euclidean_fitness_epsilon = 1e-6;  // converged: |mse change| <= this x previous mse; 0 = off
  int min_correspondences = 10;             // fewer inliers than this: stop (too_few_correspondences)
  int levels = 1;                           // coarse-to-fine pyramid levels of the source; 1 = no subsampling
  Length level_voxel_size = Length::Auto(1.0);  // voxel of the finest level when levels > 1
  double level_ratio = 2.0;                     // voxel (and distance) ratio between consecutive levels
  bool accelerate = false;                      // Besl-McKay extrapolation along consistent updates
  int seed = 1;                                 // RANSAC sampling seed
  // Pair acceptance (the stage, not align(), applies these):
  Length overlap_distance = Length::Auto(3.0);  // a source point within this of the target overlaps it
  double min_overlap = 0.1;                     // refined pairs overlapping less are rejected
  // Refined pairs whose plane RMSE (overlapping source points to the target's tangent planes)
  // exceeds this multiple of the scans' own noise are rejected: a slid fit cannot fake a residual
  // at the noise level (docs/stages/pairwise_icp.md). 0 = off.
  double max_noise_ratio = 3.5;
  // A refined pair is marked degenerate when the fit sees less than this share of some rotation's
  // or translation's point displacement (degeneracy.h; docs/stages/pairwise_icp.md: the shares).
  // Degenerate pairs stay accepted; global_relaxation ignores them along the weak directions.
  double degeneracy_ratio = 0.01;
};

// The declaration of section "pairwise_icp": YAML decoding, validation, docs and digest.
const Schema<IcpOptions>& icp_schema();

// Cross-field checks the schema cannot express. Throws StageError("pairwise_icp", "FIELD: why").
void check_options(const IcpOptions& options);

// What align() runs on: the options as given (checked by check_options) and their lengths in scan
// units. Made only by resolve(), so it has no defaults of its own.
struct ResolvedIcpOptions {
  IcpOptions options;
  double max_correspondence_distance = 0;  // finest level; +inf = no limit
  double min_correspondence_distance = 0;
  double boundary_radius = 0;
  double ndt_voxel = 0;
  double ransac_threshold = 0;
  double kernel_scale = 0;
  double transformation_epsilon = 0;
  // Voxel edge per pyramid level, coarse to fine; 0 = the source as it is. Level l's correspondence
  // distances are the finest ones x level_voxel_sizes[l] / level_voxel_sizes.back() (x 1 when 0).
  std::vector<double> level_voxel_sizes;
  int threads = 1;  // OpenMP threads; results are identical for any count
};

// Resolves `auto` lengths against `resolution` (scan units per point spacing) and builds the
// pyramid: levels L give voxels level_voxel_size x level_ratio^(L-1) ... x 1. Throws StageError
// when an auto length meets a resolution <= 0 or the options fail check_options.
ResolvedIcpOptions resolve(const IcpOptions& options, double resolution, int threads = 1);

// Checks what align() is given: the options (check_options) and the resolved lengths (finite, in
// range). Throws StageError.
void check(const ResolvedIcpOptions& resolved);

enum class TerminationReason {
  kTransformationEpsilon,  // the last update was below transformation/rotation epsilon (converged)
  kFitnessEpsilon,         // the mse changed by less than euclidean_fitness_epsilon (converged)
  kMaxIterations,          // max_iterations at the finest level without meeting a criterion
  kTooFewCorrespondences,  // fewer than min_correspondences inliers at the finest level
};
const char* termination_reason_name(TerminationReason reason);  // "transformation_epsilon", ...

// One ICP iteration, as recorded in the trace.
struct IcpIteration {
  int level = 0;               // pyramid level, 0 = coarsest
  int iteration = 0;           // within the level, from 0
  double max_distance = 0;     // correspondence distance used
  size_t correspondences = 0;  // source points matched within max_distance
  size_t inliers = 0;          // left after every rejection step
  double mse = 0;              // mean squared residual of the inliers before this update (metric's residual)
  double kernel_scale = 0;     // robust kernel parameter used (0 without a kernel)
  double update_rotation_deg = 0;  // rotation angle of this iteration's update
  double update_translation = 0;   // displacement of the source centroid by this update
  bool accelerated = false;        // a Besl-McKay extrapolation followed the update
};

struct IcpResult {
  Eigen::Isometry3d transform =
      Eigen::Isometry3d::Identity();  // source frame -> target frame (includes the guess)
  double fitness = 0;      // share of source points within the final max distance of the target, at the end
  double inlier_rmse = 0;  // RMS point-to-point distance of those points
  size_t correspondences = 0;  // their count
  double max_distance = 0;     // the final correspondence distance (after decay) that fitness refers to
  int iterations = 0;          // over all levels
  bool converged = false;      // the finest level met transformation or fitness epsilon
  TerminationReason termination = TerminationReason::kMaxIterations;
  // Open3D's GetInformationMatrixFromPointClouds at the final transform: sum over the source
  // points matched within max_distance of G^T G, G = [-[q]x | I] with q the target point; the
  // 6-vector ordering is (rotation x, y, z, translation x, y, z), rotation about the target origin.
  Matrix6d information = Matrix6d::Zero();
  // The point-to-plane Gauss-Newton matrix J^T J at the final transform over the same matched
  // points, J = (q x n_q, n_q) with n_q the target normal, same 6-vector and rotation origin as
  // `information`: what the surfaces constrain (a point only pins its neighbour along the normal),
  // whatever the metric. Zero and has_plane_information false without target normals.
  bool has_plane_information = false;
  Matrix6d plane_information = Matrix6d::Zero();
  std::vector<IcpIteration> trace;
  double seconds = 0;  // wall time (metrics only)

  std::string brief()
      const;  // "converged (transformation_epsilon) after 12 iterations: fitness 0.93, rmse 0.0004"
};

// Refines `initial_guess` (source -> target) by ICP. `target_tree` indexes target.points (build it
// once per target and reuse it across pairs). Needs target normals for point_to_plane and
// symmetric, source normals for symmetric and for the normal-angle rejection (StageError
// otherwise, also for an empty cloud or a tree of another size). Checks `cancel` between iterations
// (throws Cancelled). Deterministic and identical for any settings.threads.
IcpResult align(const PointCloud& source, const PointCloud& target, const KdTree& target_tree,
                const Eigen::Isometry3d& initial_guess, const ResolvedIcpOptions& settings,
                const CancelToken* cancel = nullptr);

// Same, with the target's boundary flags given (from boundary_points(), once per target and reused
// across pairs); `target_boundary` must have target.size() entries (or be empty: then computed
// here when settings.reject_boundaries asks for them).
IcpResult align(const PointCloud& source, const PointCloud& target, const KdTree& target_tree,
                const Eigen::Isometry3d& initial_guess, const ResolvedIcpOptions& settings,
                const std::vector<uint8_t>& target_boundary, const CancelToken* cancel = nullptr);

// Refines `initial_guess` (source -> the mesh's frame) against a triangle mesh instead of a cloud:
// each source point's partner is the closest point on the mesh's faces with that face's normal
// (Besl & McKay's point-to-entity matching), so every metric works; reject_boundaries drops
// partners on the mesh's open border. The result's fitness, RMSE and information matrices are
// taken against those closest points. Needs source normals as align() does.
IcpResult align_to_mesh(const PointCloud& source, const MeshClosestPoints& mesh,
                        const Eigen::Isometry3d& initial_guess, const ResolvedIcpOptions& settings,
                        const CancelToken* cancel = nullptr);

// Boundary flags of a cloud with normals (1 = boundary): a point is on the boundary when its
// neighbours within `radius` (at most 16 nearest), projected into its tangent plane, leave an
// angular gap wider than `gap_deg` (PCL's BoundaryEstimation criterion), or when it has fewer
// than 3 such neighbours. `tree` indexes cloud.points. All zeros for a cloud without normals.
std::vector<uint8_t> boundary_points(const PointCloud& cloud, const KdTree& tree, double radius,
                                     double gap_deg, int threads = 1);

// Open3D's information matrix (see IcpResult::information) of source under `transform` against
// target within max_distance (+inf = no limit).
Matrix6d information_matrix(const std::vector<Eigen::Vector3f>& source,
                            const std::vector<Eigen::Vector3f>& target, const KdTree& target_tree,
                            const Eigen::Isometry3d& transform, double max_distance, int threads = 1);

// Voxel-grid subsampling for the pyramid: the cells of voxel_groups (pipeline/core/voxel_grid.h,
// in the points' intrinsic frame, so the pyramid moves with the scan), each cell's points -> their
// centroid, normals averaged and renormalised, in first-point order. `normals` may be empty (then
// out_normals is emptied).
void voxel_subsample(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                     double voxel, std::vector<Eigen::Vector3f>* out_points,
                     std::vector<Eigen::Vector3f>* out_normals);

}  // namespace s2m::icp
