// Merging of the aligned scans into one oriented point set (world frame), and grid thinning of
// that set so densely overlapped regions do not outweigh singly scanned ones.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <vector>

#include "pipeline/core/point_cloud.h"

namespace s2m::surface {

// Oriented points in the world frame; scan[i] is the index (project order) of the scan point i
// came from.
struct MergedCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;  // unit, outward
  std::vector<uint16_t> scan;
  // Empty, or one per point: kept when every posed scan that has points carries them (a mix
  // would leave holes in the mesh's colour). Thinning does not carry them.
  std::vector<Eigen::Matrix<uint8_t, 3, 1>> colors;
  std::vector<float> intensity;
  // Per posed scan: its scanner's position in the world frame, when the scan knows it (a file
  // origin, a LiDAR's or depth camera's centre; not a far-away view direction).
  std::vector<std::optional<Eigen::Vector3d>> sensors;

  size_t size() const { return points.size(); }
};

// Applies poses[i] (scan -> world) to the points of clouds[i] and rotates their normals; clouds
// with no pose are left out. Points without a usable normal (zero or non-finite) or with a
// non-finite coordinate are dropped. Throws StageError("surface", ...) when the sizes disagree,
// a posed cloud has no normals, or there are more scans than a ushort index holds.
MergedCloud merge_clouds(const std::vector<PointCloud>& clouds,
                         const std::vector<std::optional<Eigen::Isometry3d>>& poses);

// Grid thinning: the points of each occupied cube of edge `spacing` (aligned at the origin) are
// replaced by one point, the centroid of those whose normal agrees (within 90 degrees) with
// their summed normal, carrying the renormalised sum of those normals and the scan of the point
// nearest the centroid. When the normals cancel (two sides of a thin sheet in one cube) the
// point nearest the cube centre is kept as it is. Output ordered by cube (x, then y, then z);
// spacing <= 0 returns the input unchanged. Deterministic for any thread count.
MergedCloud thin_cloud(const MergedCloud& cloud, double spacing);

}  // namespace s2m::surface
