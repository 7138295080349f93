// Keypoint selection for feature-based alignment: which points of a preprocessed scan carry a
// descriptor. Uniform voxel subsampling, deterministic (independent of point order ties and threads).
#pragma once

#include <Eigen/Core>
#include <vector>

namespace s2m::align {

// Indices (ascending) of one point per occupied voxel of a grid of cubes of edge voxel_size aligned
// at the origin: the point nearest the voxel's centre, the lower index on a tie. Unlike a centroid,
// the keypoint is a real point of the cloud, so it keeps its measured normal. voxel_size <= 0
// selects every point. Throws std::invalid_argument when the grid would overflow 64-bit keys.
std::vector<int> voxel_keypoints(const std::vector<Eigen::Vector3f>& points, double voxel_size);

// voxel_keypoints on a grid in the cloud's intrinsic frame (pipeline/core/intrinsic_frame.h). A
// rigid motion of the cloud moves the grid with it, so the same points are picked (up to
// rounding) whatever frame the scan comes in; a grid fixed in the scan's frame picks different
// points after a motion and flipped marginal pair decisions. The cells sit at multiples of
// voxel_size on both sides of the centroid, so an axis whose sign the data leave open does not
// matter either.
std::vector<int> intrinsic_voxel_keypoints(const std::vector<Eigen::Vector3f>& points, double voxel_size);

}  // namespace s2m::align
