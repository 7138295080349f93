// The `auto` coordinate offset: a round vector near the first scan, subtracted from georeferenced
// coordinates (UTM, site grids) so that float points keep their digits (docs/io.md).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "pipeline/core/point_cloud.h"

namespace s2m {

// An axis is shifted only when some valid point's |coordinate| on it exceeds this (scan units):
// below it a float still steps by less than 2^-10 (~1 mm in metres), finer than any scanner.
constexpr double kAutoOffsetThreshold = 1e4;
// The offset is a multiple of this (scan units), so that it reads as a round number.
constexpr double kAutoOffsetStep = 100.0;

// Per axis: the centre of the valid points' bounding box rounded to kAutoOffsetStep when the
// axis exceeds kAutoOffsetThreshold, else 0. Zero for a cloud with no valid point. Deterministic:
// a function of the points alone.
Eigen::Vector3d auto_coordinate_offset(const PointCloud& cloud);

// Poses and the offset o. A pose between file frames (scan file -> the files' common, e.g.
// georeferenced, frame) acts on local points (file - o) as Tr(-o) T Tr(o), and back.
Eigen::Isometry3d pose_to_local(const Eigen::Isometry3d& file_pose, const Eigen::Vector3d& offset);
Eigen::Isometry3d pose_to_file_frame(const Eigen::Isometry3d& local_pose, const Eigen::Vector3d& offset);

}  // namespace s2m
