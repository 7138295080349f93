// Leica's ASCII point exports: PTX (one gridded scan with its registration transform) and PTS
// (plain point lines, optionally in counted blocks). docs/io.md states the conventions used.
#pragma once

#include <string>

#include "pipeline/core/point_cloud.h"

namespace s2m {

// PTX: header (columns, rows, scanner position, 3 axes, 4x4 row-vector transform whose last row is
// the translation), then columns x rows lines "x y z intensity [r g b]", column by column. Points
// come out in the registered frame (p * M), the grid as rows x cols, sensor.origin at the
// transform's translation. No-return points (exactly 0 0 0 in the file) stay (0,0,0) and keep
// their cell. A file with more than one scan is refused (IoError naming the count).
// `offset` (the project's coordinate_offset) comes off the registered points and the sensor origin
// in double, before the rounding (no-returns stay at (0, 0, 0)).
PointCloud read_ptx(const std::string& path, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero());

// PTS: optional count line, then "x y z", "x y z intensity", "x y z r g b" or
// "x y z intensity r g b" lines (the same column count throughout). A count line may start each
// further block. Intensity is kept as read.
PointCloud read_pts(const std::string& path, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero());

}  // namespace s2m
