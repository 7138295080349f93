// Keypoint selection for feature-based alignment: which points of a preprocessed scan carry a
// descriptor. Uniform voxel subsampling, deterministic (independent of point order ties and threads).
#pragma once

#include <Eigen/Core>
#include <vector>

namespace s2m {

// Indices (ascending) of one point per occupied voxel of a grid of cubes of edge voxel_size aligned
// at the origin: the point nearest the voxel's centre, the lower index on a tie. Unlike a centroid,
// the keypoint is a real point of the cloud, so it keeps its measured normal. voxel_size <= 0
// selects every point. Throws std::invalid_argument when the grid would overflow 64-bit keys.
std::vector<int> voxel_keypoints(const std::vector<Eigen::Vector3f>& points, double voxel_size);

}  // namespace s2m
