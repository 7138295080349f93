// Reading and writing scans as PointClouds, whatever the file format: PLY (incl. Stanford range
// grids and meshes), ASCII XYZ (x y z [nx ny nz]), PCD (ascii and binary), KITTI .bin, LAS, PTX,
// PTS, OBJ and STL. The format comes from the file extension; docs/io.md describes each.
#pragma once

#include <string>

#include "pipeline/core/ply.h"
#include "pipeline/core/point_cloud.h"

namespace s2m {

// Every extension read_point_cloud reads, for messages.
inline constexpr const char* kScanExtensions = ".ply, .xyz, .pcd, .bin, .las, .ptx, .pts, .obj or .stl";
// The point formats alone: what a scan directory takes by default (a folder may also hold
// reference meshes, so .obj and .stl must be named to be taken).
inline constexpr const char* kPointFormatExtensions = ".ply, .xyz, .pcd, .bin, .las, .ptx, .pts";

// True for the extensions read_point_cloud reads (kScanExtensions, case-insensitive).
bool is_point_cloud_file(const std::string& path);
// True for the point formats (kPointFormatExtensions): is_point_cloud_file less .obj and .stl.
bool is_point_format_file(const std::string& path);

// Throws IoError naming the file and what is wrong. Points are kept as read (NaN/Inf coordinates,
// LiDAR no-returns at exactly (0,0,0)): dropping them with a count is the preprocess stage's job,
// so a reader never hides data. Meshes (.obj, .stl, PLY with faces) give their vertices, with
// area-weighted face normals as reference normals. `offset` (the project's coordinate_offset) is
// subtracted from every point, in double before the rounding to float (see local_point), and from
// the sensor origin; zero reads the file exactly as before.
PointCloud read_point_cloud(const std::string& path, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero());

// PLY <-> PointCloud. Vertex properties x y z, nx ny nz, red green blue, intensity (else
// scalar_intensity, else confidence); element face (normals from it when there is no nx ny nz);
// element range_grid with obj_info num_cols/num_rows; obj_info sensor_origin / view_direction.
PointCloud cloud_from_ply(const PlyData& ply, const std::string& path_for_errors,
                          const Eigen::Vector3d& offset = Eigen::Vector3d::Zero());
PlyData cloud_to_ply(const PointCloud& cloud);

// Writes atomically; the format comes from the extension (.ply binary little-endian unless
// `ply_format` says otherwise, .xyz, .pcd binary).
void write_point_cloud(const std::string& path, const PointCloud& cloud,
                       PlyFormat ply_format = PlyFormat::kBinaryLittleEndian);

}  // namespace s2m
