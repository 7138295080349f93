// A frame attached to a point set itself, so that grids laid out in it move with the points: a
// rigid motion of the set moves the frame with it (up to rounding), and anything computed in the
// frame (voxel cells, keypoints) is the same whatever frame the scan was delivered in.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace s2m {

struct IntrinsicFrame {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();    // the centroid
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  // columns: unit principal axes, largest spread first

  // Coordinates of a point in the frame: axes^T (p - origin).
  Eigen::Vector3d local(const Eigen::Vector3d& p) const { return axes.transpose() * (p - origin); }
};

// Origin at the centroid, axes along the principal axes of the covariance in descending order of
// spread. The first two axes point where the third moment of the coordinates along them is
// positive (the longer tail), the third completes a right-handed frame, so a rotation of the
// points rotates the axes with them rather than flipping one. Where the moments vanish (a
// symmetric set) or two spreads are equal, an axis is only as well defined as the data make it;
// grids with cells symmetric about the origin do not care about the signs. Fewer than 3 points:
// the centroid and the identity axes. Deterministic (a fixed summation order).
IntrinsicFrame intrinsic_frame(const std::vector<Eigen::Vector3f>& points);

}  // namespace s2m
