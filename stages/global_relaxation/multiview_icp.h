// Multiview ICP: after the pose-graph solve, all scan poses refined at once against every scan they
// overlap, at the point level (one Ceres problem over the correspondences of all overlapping
// pairs, re-associated over a few rounds). No files and no YAML; see docs/stages/global_relaxation.md.
#pragma once

#include <Eigen/Geometry>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/core/icp_factor.h"
#include "pipeline/core/point_cloud.h"
#include "pipeline/core/progress.h"

namespace s2m::relax {

// What multiview_icp() runs with; lengths absolute, in scan units. Made by resolve_multiview()
// from the user's options (RelaxOptions holds their defaults); only the solver's own constants
// below have values here.
struct ResolvedMultiviewOptions {
  // The correspondences' factor (pipeline/core/icp_factor.h): point_to_plane or symmetric.
  icp::Metric metric = icp::Metric::kPointToPlane;
  int rounds = 0;                    // re-association rounds at most
  double max_distance = 0;           // correspondence distance of the first round (> 0)
  double min_distance = 0;           // the distance shrinks by kMultiviewDistanceDecay per round down to this
  size_t max_points = 0;             // source points per scan, evenly spaced over the cloud; 0 = all
  double max_normal_angle_deg = 0;   // correspondences whose normals differ more are dropped
  double min_overlap = 0;            // an ordered pair is used when this share of the source sample matches
  // Partners a scan looks in: the scans whose world boxes meet its box, the nearest by centroid
  // first, at most this many (a pair counts when either scan picks the other), so a long sequence
  // costs in proportion to its length, not its square. 0 = every scan whose box meets.
  int max_partners = 0;
  // Drop correspondences at either scan's border (points whose neighbours lie to one side): a
  // range scan's edges are its noisiest points, and a source point beyond the target's edge
  // matches the edge point instead of its true partner.
  bool reject_boundary = false;
  double robust_scale = 0;  // Cauchy scale on the point residuals (scan units); 0 = plain least squares
  int max_iterations = 20;  // Ceres iterations per round
  // Converged: a round at min_distance moved no scan by more than these.
  double rotation_epsilon_deg = 1e-3;
  double translation_epsilon = 0;
};

inline constexpr double kMultiviewDistanceDecay = 0.7;

// Throws StageError("global_relaxation", "FIELD: why") for settings multiview_icp() cannot run.
void check_multiview(const ResolvedMultiviewOptions& settings);

struct MultiviewRound {
  double max_distance = 0;     // correspondence distance of the round
  size_t pairs = 0;            // ordered scan pairs with correspondences in the problem
  size_t correspondences = 0;  // residuals in the problem
  double rms_before = 0;       // RMS residual of the round's correspondences before / after its solve
  double rms_after = 0;
  int iterations = 0;           // Ceres steps (successful + unsuccessful)
  double max_rotation_deg = 0;  // largest pose change of the round
  double max_translation = 0;
  double seconds = 0;  // wall time of association + solve
};

struct MultiviewResult {
  std::vector<std::optional<Eigen::Isometry3d>> poses;  // refined, same frame as the input poses
  std::vector<MultiviewRound> rounds;
  // RMS residual of the correspondences within min_distance, associated at the input poses and
  // at the refined poses (each its own association, so both count what really lines up then).
  double rms_before = 0;
  double rms_after = 0;
  size_t correspondences_before = 0;
  size_t correspondences_after = 0;
  size_t pairs = 0;            // ordered pairs used in the last round
  std::vector<int> unrefined;  // posed scans without correspondences to the fixed scan's group
  bool converged = false;      // the last round met the epsilons
  double seconds = 0;          // wall time of the whole refinement
  std::string linear_solver;   // as Ceres reports it
  std::string sparse_library;

  std::string brief() const;  // one line for logs and the manifest
};

// Refines `poses` (scan -> world, nullopt = scan left out) of `clouds` (with normals; indexed like
// poses) by multiview ICP, holding scan `fixed` in place. Each round associates the sampled
// points of every scan with their nearest neighbour in every other scan whose world bounding box
// it meets (one KD-tree per scan, built once), keeps pairs within the round's distance and normal
// angle, and solves one Ceres problem (SPARSE_NORMAL_CHOLESKY, SuiteSparse) for a rigid
// correction of every scan connected to the fixed one through such pairs. Deterministic and
// identical for any `threads` (association runs in parallel into per-pair slots; Ceres on one
// thread). Throws StageError for bad settings, missing normals or a fixed scan without a pose;
// Cancelled between rounds.
MultiviewResult multiview_icp(const std::vector<const PointCloud*>& clouds,
                              const std::vector<std::optional<Eigen::Isometry3d>>& poses, int fixed,
                              const ResolvedMultiviewOptions& settings, int threads = 1,
                              const CancelToken* cancel = nullptr);

}  // namespace s2m::relax
