// The `auto` coordinate offset (coordinate_offset.h).
#include "pipeline/core/coordinate_offset.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace s2m {

Eigen::Vector3d auto_coordinate_offset(const PointCloud& cloud) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  bool any = false;
  for (const auto& p : cloud.points) {
    // The preprocess notion of valid: finite and not a no-return at exactly (0, 0, 0).
    if (!p.allFinite() || (p.x() == 0 && p.y() == 0 && p.z() == 0)) continue;
    lo = lo.cwiseMin(p.cast<double>());
    hi = hi.cwiseMax(p.cast<double>());
    any = true;
  }
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  if (!any) return offset;
  for (int k = 0; k < 3; ++k) {
    if (std::max(std::abs(lo[k]), std::abs(hi[k])) <= kAutoOffsetThreshold) continue;
    offset[k] = std::round(0.5 * (lo[k] + hi[k]) / kAutoOffsetStep) * kAutoOffsetStep;
  }
  return offset;
}

Eigen::Isometry3d pose_to_local(const Eigen::Isometry3d& file_pose, const Eigen::Vector3d& offset) {
  if (offset == Eigen::Vector3d::Zero()) return file_pose;  // bit for bit, -0 included
  Eigen::Isometry3d local = file_pose;
  local.translation() = file_pose.translation() + file_pose.linear() * offset - offset;
  return local;
}

Eigen::Isometry3d pose_to_file_frame(const Eigen::Isometry3d& local_pose, const Eigen::Vector3d& offset) {
  if (offset == Eigen::Vector3d::Zero()) return local_pose;
  Eigen::Isometry3d file = local_pose;
  file.translation() = local_pose.translation() - local_pose.linear() * offset + offset;
  return file;
}

}  // namespace s2m
