// Reading and writing scans as PointClouds, whatever the file format: PLY (incl. Stanford range
// grids), ASCII XYZ (x y z [nx ny nz]) and PCD (ascii and binary). The format comes from the
// file extension.
#pragma once

#include <string>

#include "pipeline/core/ply.h"
#include "pipeline/core/point_cloud.h"

namespace s2m {

// True for the extensions read_point_cloud understands (.ply .xyz .pcd, case-insensitive).
bool is_point_cloud_file(const std::string& path);

// Throws IoError naming the file and what is wrong. Points with NaN/Inf coordinates are kept
// as read: dropping them (with a count) is the preprocess stage's job, so a reader never hides data.
PointCloud read_point_cloud(const std::string& path);

// PLY <-> PointCloud. Vertex properties x y z, nx ny nz, red green blue, intensity/confidence;
// element range_grid with obj_info num_cols/num_rows; obj_info sensor_origin / view_direction.
PointCloud cloud_from_ply(const PlyData& ply, const std::string& path_for_errors);
PlyData cloud_to_ply(const PointCloud& cloud);

// Writes atomically; the format comes from the extension (.ply binary little-endian unless
// `ply_format` says otherwise, .xyz, .pcd binary).
void write_point_cloud(const std::string& path, const PointCloud& cloud,
                       PlyFormat ply_format = PlyFormat::kBinaryLittleEndian);

}  // namespace s2m
