// ASPRS LAS 1.0-1.4 point files (uncompressed), point data record formats 0-10: coordinates,
// intensity and, for the formats that carry it, RGB. LAZ is refused with a hint to decompress.
#pragma once

#include <string>

#include "pipeline/core/point_cloud.h"

namespace s2m {

// Coordinates are X * scale + offset computed in double, then stored as float (docs/io.md says
// what that costs for georeferenced files). Throws IoError naming the file: missing, not LAS, LAZ,
// unsupported version or format, sizes the file cannot hold, truncated point data.
// `offset` (the project's coordinate_offset) comes off in double, before the rounding.
PointCloud read_las(const std::string& path, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero());

}  // namespace s2m
