// Global relaxation of scan poses: a pose graph (one node per scan, one edge per accepted pair)
// solved with Ceres, with a robust loss on loop closures and explicit pruning of inconsistent
// edges. No files and no YAML here; docs/stages/global_relaxation.md defines the error.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "config/vocabulary.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/robust_kernel.h"
#include "pipeline/core/spanning_tree.h"
#include "stages/global_relaxation/multiview_icp.h"

namespace s2m::relax {

inline constexpr const char* kStageName = "global_relaxation";

enum class OnDisconnected {
  kFail,              // throw StageError naming the scans not connected to the rest
  kLargestComponent,  // relax the largest connected component, leave the other scans without a pose
};

// What the user writes under `global_relaxation:`.
// Whether global relaxation refines the poses by multiview ICP: always, never, or (auto) when the
// scans are noise-limited, that is when the project's working resolution is set by the noise
// rather than the sampling (the preprocess summary's resolution > spacing). There each pair's fit
// carries a bias of its own scans' noisy normals that the graph cannot average away, and the joint
// re-association removes most of it; on sampling-limited scans it bought no accuracy.
enum class MultiviewMode { kAuto, kOn, kOff };
bool multiview_runs(MultiviewMode mode, double resolution, double spacing);

// How the scans meet the project's model (global_relaxation, `model_fit`).
enum class ModelFitMode {
  kSet,      // one rigid motion for all registered scans
  kPerScan,  // that, then each scan refined alone against the model
};

struct RelaxOptions {
  std::string fixed_scan;  // scan whose pose stays identity; "" = the first one
  OnDisconnected on_disconnected = OnDisconnected::kFail;  // what a graph in several pieces does
  RobustKernel robust_loss = RobustKernel::kCauchy;            // loss on every edge (spanning-tree edges included)
  // Scale of the robust loss in whitened residual units; 0 = auto: max(1, 1.4826 x median edge
  // residual), the median taken after a first plain solve, then after each pruning round.
  double robust_scale = 0;
  // After convergence, an edge whose whitened residual exceeds this is removed and the graph
  // re-solved (worst edge first, one per round, until none is left above); 0 = no pruning.
  double prune_threshold = 10.0;
  // Before any solve, an edge is removed when no triangle of edges through it closes within
  // cycle_tolerance x information_sigma (at its overlap's centre) and cycle_rotation_deg, and one
  // of its triangles runs through two edges that close elsewhere: a slid pair of a repetitive
  // scene contradicts confirmed pairs, while right pairs close with each other. Degenerate pairs
  // take no part (their slide is free); bridges stay. 0 = off.
  double cycle_tolerance = 3.0;
  double cycle_rotation_deg = 2.0;
  int max_iterations = 200;  // Ceres iterations per solve
  // Point noise sigma the pairs' Open3D information matrices are divided by (with the median
  // inlier count), so a whitened residual of 1 ~ an RMS point displacement of one sigma.
  Length information_sigma = Length::Auto(1.0);
  // After the solve, a scan whose pose covariance has a translation std (or a rotation std times
  // its overlaps' radius) above this many information_sigma is reported undetermined: the data do
  // not fix it. So is a scan held by the prior, whatever its std (relax()). Stds seen, constrained
  // or not: docs/stages/global_relaxation.md.
  double undetermined_std = 1000;

  // Multiview ICP after the graph solve (multiview_icp.h): every pose refined at once against all
  // the scans it overlaps, at the point level. `auto` runs it on noise-limited scans only
  // (multiview_runs()); docs/stages/global_relaxation.md has the figures on both kinds.
  MultiviewMode multiview_icp = MultiviewMode::kAuto;
  // With the project's `model`: fit the registered scans to it as one rigid set (their poses
  // relative to each other kept), or then each scan alone from there (model_fit.h).
  ModelFitMode model_fit = ModelFitMode::kSet;
  icp::Metric multiview_metric = icp::Metric::kPointToPlane;          // residual of a correspondence
  int multiview_rounds = 10;                                          // re-association rounds at most
  Length multiview_max_distance = Length::Auto(4.0);  // correspondence distance of the first round
  Length multiview_min_distance = Length::Auto(2.0);  // shrinks x0.7 per round down to this
  int multiview_max_points = 10000;                   // sampled points per scan; 0 = all
  double multiview_max_normal_angle_deg = 45;  // correspondences with normals further apart are dropped
  bool multiview_reject_boundary = true;       // drop correspondences at the scans' borders
  double multiview_min_overlap = 0.05;  // share of a scan's sample matching another scan to use the pair
  int multiview_max_partners = 12;      // nearest box-meeting scans a scan is paired with; 0 = all
  Length multiview_robust_scale = Length::Auto(1.0);  // Cauchy scale on point residuals; 0 = plain
};

// The declaration of section "global_relaxation": YAML decoding, validation, docs and digest.
const Schema<RelaxOptions>& relax_schema();

// Cross-field checks; throws StageError("global_relaxation", "FIELD: why").
void check_options(const RelaxOptions& options);

// The multiview ICP settings of `options` at `resolution` (scan units); throws StageError when an
// `auto` length meets a resolution <= 0 or a value is out of range.
ResolvedMultiviewOptions resolve_multiview(const RelaxOptions& options, double resolution);

// One relative-pose measurement: `transform` maps points of scan `source` into scan `target`'s
// frame. `information` (6x6, order rotation xyz then translation xyz) weighs the error xi of
// docs/stages/global_relaxation.md, a small motion of the source applied in the target frame.
// It is a spanning-tree edge (source, target, transform, weight: larger = more trusted, default
// 1 here) with what the relaxation needs besides.
struct RelaxEdge : PoseEdge {
  RelaxEdge() { weight = 1; }
  Matrix6d information = Matrix6d::Identity();
  // Motions (same 6-vector as `information`) the pair does not constrain: its degenerate
  // directions. graph_from_pairs has already removed them from `information`; relax() then holds
  // the scans along them with a prior (see relax()).
  std::vector<Vector6d> free_motions;
  // The information the pair's overlap would give if every point displacement were seen (Open3D's
  // point-to-point matrix, normalised like `information`): the metric of the prior. Zero = use
  // `information`.
  Matrix6d reference_information = Matrix6d::Zero();
  double radius = 0;  // RMS distance of the overlap's points from their centroid, scan units; 0 = unknown
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // that centroid in the target frame (0 = unknown)
};

struct PoseGraph {
  std::vector<std::string> scans;  // node names; index = node id
  std::vector<RelaxEdge> edges;
  double sigma = 1;  // information_sigma in scan units: the unit of the whitened residuals
};

// `information` without what it says about `motions` (columns of 6-vectors): the information
// left when the coordinates along the motions are free nuisance parameters,
// I - I D (D^T I D)^-1 D^T I. It gives 0 along every motion and is unchanged on motions
// I-orthogonal to them.
Matrix6d remove_motions(const Matrix6d& information, const std::vector<Vector6d>& motions);

// The graph of the accepted pairs. A degenerate pair (PairResult::constraint) keeps its weak
// motions as free_motions, removed from its information (remove_motions). Each Open3D information matrix is
// divided by sigma^2 x the median inlier count over the accepted pairs (sigma = information_sigma at
// `resolution`), which keeps the edges' relative weights and makes the whitened residual dimensionless. A
// pair without an information matrix gets diag(e^2, e^2, e^2, 1, 1, 1) x inliers / (median x sigma^2), e the
// median edge translation length (a rotation moves points about that far per radian). Pairs
// naming unknown scans are skipped.
PoseGraph graph_from_pairs(const std::vector<PairResult>& pairs, const std::vector<std::string>& scans,
                           const RelaxOptions& options, double resolution);

// The error of one edge under poses (scan -> world): xi = (log(R_d), t_d) with
// D = (P_target^-1 P_source) T_edge^-1, the motion that takes the measured source placement in
// the target frame to the estimated one.
Eigen::Matrix<double, 6, 1> edge_error(const RelaxEdge& edge, const Eigen::Isometry3d& source_pose,
                                       const Eigen::Isometry3d& target_pose);
// sqrt(xi^T I xi).
double whitened_residual(const RelaxEdge& edge, const Eigen::Isometry3d& source_pose,
                         const Eigen::Isometry3d& target_pose);

// One Ceres solve, as its summary reports it.
struct SolveSummary {
  double initial_cost = 0;  // Ceres cost (1/2 sum of rho(|r|^2)) before / after
  double final_cost = 0;
  int iterations = 0;       // successful + unsuccessful steps
  bool converged = false;   // termination_type == CONVERGENCE
  double robust_scale = 0;  // loss scale used; 0 = no robust loss in this solve
  std::string message;      // Ceres' summary.message
  double seconds = 0;       // summary.total_time_in_seconds
};

struct PrunedEdge {
  int edge = 0;             // index into PoseGraph::edges
  double residual = 0;      // whitened residual when it was removed
  double rotation_deg = 0;  // |log(R_d)| then
  double translation = 0;   // |t_d| then, scan units
  // Removed by the cycle check before the solve: then residual is the best-closing triangle's
  // translation gap at the overlap centre in information_sigma units, rotation_deg and
  // translation that triangle's gaps.
  bool by_cycles = false;
};

// A scan's pose uncertainty after the solve, relative to the fixed scan.
struct PoseUncertainty {
  bool computed = false;  // false for the fixed scan, scans left out, or when Ceres could not compute it
  // 6x6 covariance of (rotation vector in the fixed scan's axes about the scan's origin, radians;
  // position of the scan's origin in the fixed frame, scan units): a pose P = exp(w) R, t + d.
  Matrix6d covariance = Matrix6d::Zero();
  double translation_std = 0;  // sqrt of the largest eigenvalue of the translation block, scan units
  Eigen::Vector3d translation_direction = Eigen::Vector3d::UnitX();  // its eigenvector (fixed frame)
  double rotation_std_deg = 0;                                       // same for the rotation block, degrees
  Eigen::Vector3d rotation_axis = Eigen::Vector3d::UnitX();
  // false: the covariance is rank-deficient, undetermined_std is exceeded, or along the worst
  // translation or rotation direction the posterior variance is >= 1/4 of the prior's alone
  // (the pairs add less than 3x the prior's information: the prior, not the data, holds it).
  bool determined = true;
  std::string why;  // for an undetermined scan: "translation along [..] (std ..)", ...
};

struct RelaxResult {
  std::vector<std::optional<Eigen::Isometry3d>> poses;  // scan -> fixed scan frame; empty when left out
  std::vector<std::optional<Eigen::Isometry3d>> initial_poses;  // the start the solver was given
  int fixed = 0;                                                // node held at identity
  std::vector<int> disconnected;   // nodes outside the relaxed component (only with largest_component)
  std::vector<PrunedEdge> pruned;  // in removal order
  std::vector<int> used_edges;     // edges in the final solve
  // Whitened residual per edge of the graph at the final poses; -1 for edges not in the final
  // solve (pruned, or outside the relaxed piece).
  std::vector<double> edge_residuals;
  std::vector<SolveSummary> solves;  // every Ceres solve, in order
  // Over all solves:
  double initial_cost = 0;     // of the first solve
  double final_cost = 0;       // of the last solve
  int iterations = 0;          // summed
  double seconds = 0;          // summed
  std::string linear_solver;   // summary.linear_solver_type_used, e.g. "SPARSE_NORMAL_CHOLESKY"
  std::string sparse_library;  // sparse library the solver ran with, e.g. "SUITE_SPARSE"
  std::string message;         // last solve's Ceres message
  bool converged = false;      // every solve converged
  int threads_used = 1;        // Ceres evaluation threads (capped at 1, see relax())
  // Per scan (index = node), from ceres::Covariance (SPARSE_QR, SuiteSparse) at the final poses.
  std::vector<PoseUncertainty> uncertainty;
  std::string covariance_message;  // "" when computed; else why not (e.g. rank-deficient)
  int priors = 0;                  // scans held by a prior toward their start pose (free motions present)

  std::string brief() const;  // one line for logs and the manifest
};

// Relaxes the graph. When some edge has free motions and the edges without any do not join every
// relaxed scan, every relaxed scan but the fixed one also gets a prior toward its start pose with 1e-6 x the
// reference information of its edges: along the motions no pair constrains the scans stay at the start (the
// given poses, else the spanning tree's); elsewhere the prior moves them by ~1e-6 of their correction.
// `initial` (scan -> world per node; any frame, re-expressed relative to the fixed scan) is the start; empty
// = the maximum-weight spanning tree of the edges. Every edge, spanning-tree edges included, gets the robust
// loss (a heavy false edge can sit in the tree). Throws StageError on a bad fixed scan, a malformed graph, or
// a disconnected graph with on_disconnected = fail. Identical results for any `threads`: Ceres' threaded
// evaluator sums costs in scheduling order, so the solve currently uses at most one thread (threads_used).
RelaxResult relax(const PoseGraph& graph, const RelaxOptions& options,
                  const std::vector<Eigen::Isometry3d>& initial = {}, int threads = 1);

// Connected components of the graph's nodes, largest first (ties: the one with the smallest node).
std::vector<std::vector<int>> connected_components(int node_count, const std::vector<RelaxEdge>& edges);

}  // namespace s2m::relax
