// A compact ICP used inside initial alignment only: to polish RANSAC hypotheses before the pair
// decision and as the local step of the multistart search. The full pairwise registration with
// its information matrix is the pairwise_icp stage's job.
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "pipeline/core/icp_factor.h"
#include "pipeline/core/kdtree.h"

namespace s2m::align {

struct RefineOptions {
  int iterations = 20;                     // at most
  double max_correspondence_distance = 0;  // final pairing bound, scan units (> 0)
  // Pairing bound of the first iteration (0 = max_correspondence_distance); it shrinks
  // geometrically to the final bound over the first 2/3 of the iterations, so far starts can
  // still pull in.
  double initial_distance = 0;
  double normal_angle_deg = 60;  // pairs whose normals differ by more are skipped; >= 180 = off
  // Stop when an iteration moves every point by less than this, scan units (0 = never early).
  double convergence_distance = 0;
  // The step's factor (icp_factor.h): point_to_plane, symmetric or gicp; the last two need the
  // source normals and fall back to point_to_plane without them.
  icp::Metric metric = icp::Metric::kPointToPlane;
};

struct RefineResult {
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();  // source -> target
  double fitness = 0;     // share of source points paired within the final bound (normals agreeing)
  double rmse = 0;        // of the paired distances
  double plane_rmse = 0;  // of the paired points' distances to the target's tangent planes
  int pairs = 0;
  int iterations = 0;
};

// ICP (point-to-plane unless options.metric says otherwise) of source points (with normals, may
// be empty: no normal test) onto a target
// cloud with normals and its KD-tree; each step is clamped to a trust region (a few degrees, the
// pairing bound) so that starts far from the answer do not overshoot. Sequential and deterministic; `threads`
// only parallelises the exact nearest-neighbour queries.
RefineResult refine_icp(const std::vector<Eigen::Vector3f>& source_points,
                        const std::vector<Eigen::Vector3f>& source_normals,
                        const std::vector<Eigen::Vector3f>& target_points,
                        const std::vector<Eigen::Vector3f>& target_normals, const KdTree& target_tree,
                        const Eigen::Isometry3d& initial, const RefineOptions& options, int threads = 1);

// Fitness and RMSE of a transform under the same pairing rule, without moving it.
RefineResult evaluate_alignment(const std::vector<Eigen::Vector3f>& source_points,
                                const std::vector<Eigen::Vector3f>& source_normals,
                                const std::vector<Eigen::Vector3f>& target_points,
                                const std::vector<Eigen::Vector3f>& target_normals, const KdTree& target_tree,
                                const Eigen::Isometry3d& transform, double max_distance,
                                double normal_angle_deg, int threads = 1);

}  // namespace s2m::align
