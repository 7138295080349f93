// How well two overlapping scans agree under a relative pose, without a ground truth: the spread
// of the point-to-plane distances where they overlap. A better registration of the same data
// leaves a smaller spread; comparing it under two pose sets (ours and a reference's) tells which
// one the scans themselves support.
#pragma once

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "pipeline/core/kdtree.h"
#include "pipeline/core/point_cloud.h"

namespace s2m {

// The signed distances n_t . (T p - q), in source order, of the source points (moved by
// `transform`, source frame -> target frame) whose nearest target point q lies within
// `max_distance`, is not flagged in `target_excluded` (empty = none; one flag per target point),
// and has a normal n_t with n_t . (R n_p) >= min_cos. Both clouds need normals; `tree` indexes
// target.points. Exact, so independent of `threads`.
std::vector<double> overlap_plane_distances(const PointCloud& source, const PointCloud& target, const KdTree& tree,
                                            const Eigen::Isometry3d& transform, double max_distance, double min_cos,
                                            const std::vector<uint8_t>& target_excluded = {}, int threads = 1);

struct OverlapSpread {
  size_t pairs = 0;   // source points with a target partner (within the distance, normals agreeing)
  double spread = 0;  // 1.4826 x median |n_t . (T p - q)| over them, scan units (0 without pairs)
};

// For each source point moved by `transform` (source frame -> target frame), its nearest target
// point within `max_distance` counts when the two normals (both clouds need them) agree within
// `max_normal_angle_deg`; the result is the robust spread of the distances to the target's
// tangent planes there. `tree` indexes target.points. Exact, so independent of `threads`.
OverlapSpread overlap_spread(const PointCloud& source, const PointCloud& target, const KdTree& tree,
                             const Eigen::Isometry3d& transform, double max_distance,
                             double max_normal_angle_deg = 45, int threads = 1);

// A scan's own noise as two overlapping scans would see it: 1.4826 x the median distance of each
// query (a point of `cloud`) to the tangent plane of its nearest neighbour across the sampling
// line, i.e. the nearest of its kNoiseNeighbors neighbours lying more than 45 degrees off the line
// to its nearest one (directions taken in the query's tangent plane). The neighbour along the line shares the scan line's systematic error (a
// LiDAR beam's bias, a scanner row's), which another scan does not: multi-beam LiDAR scans fit
// their own ring 2.7x tighter than their neighbouring rings, while on isotropic range grids the
// two agree within 5 % (docs/stages/pairwise_icp.md). `tree` indexes cloud.points; the cloud
// needs normals. 0 when no query has such a neighbour. Exact, so independent of `threads`.
constexpr int kNoiseNeighbors = 16;
double self_plane_noise(const PointCloud& cloud, const KdTree& tree, const std::vector<Eigen::Vector3f>& queries,
                        int threads = 1);

}  // namespace s2m
