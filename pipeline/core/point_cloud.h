// The in-memory scan: points with optional normals, colours, per-point scalars and, for organised
// scans, the range grid that says where each point sits in the scanner's image.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/core/projection.h"

namespace s2m {

// Organised scan layout: index[row * cols + col] is the point index of that grid cell, or -1
// when the scanner saw nothing there. Row 0 is the first row stored in the file.
struct RangeGrid {
  int rows = 0;
  int cols = 0;
  std::vector<int32_t> index;

  int32_t at(int row, int col) const { return index[static_cast<size_t>(row) * cols + col]; }
  bool empty() const { return rows == 0 || cols == 0; }
};

// What the file says about the scanner, when it says anything.
struct SensorInfo {
  std::optional<Eigen::Vector3d> origin;          // scanner position in the scan frame
  std::optional<Eigen::Vector3d> view_direction;  // unit vector from the surface toward the scanner
};

struct PointCloud {
  std::vector<Eigen::Vector3f> points;   // scan frame, file units
  std::vector<Eigen::Vector3f> normals;  // empty, or one unit normal per point
  std::vector<Eigen::Matrix<uint8_t, 3, 1>> colors;  // empty, or RGB per point
  std::vector<float> intensity;          // empty, or one value per point (confidence/intensity)
  std::optional<RangeGrid> grid;         // organised layout, when the format carries one
  // The normals follow a mesh's faces (a scan delivered as a mesh): their signs are the winding's,
  // a reference orientation for the preprocess stage. Other file normals are recomputed unused.
  bool mesh_normals = false;
  SensorInfo sensor;
  // Scan frame -> the range grid's pixels, fitted from the grid (preprocess) and kept after the
  // grid itself is gone.
  std::optional<SensorProjection> projection;

  size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool has_normals() const { return !normals.empty() && normals.size() == points.size(); }
};

// A point read in double, moved into the local frame: `offset` (a project's coordinate_offset)
// subtracted before the one rounding to float, so georeferenced coordinates keep their digits. An
// exact (0, 0, 0), a scanner's no-return, stays there for preprocess to drop.
inline Eigen::Vector3f local_point(double x, double y, double z, const Eigen::Vector3d& offset) {
  if (x == 0 && y == 0 && z == 0)
    return Eigen::Vector3f(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
  return Eigen::Vector3f(static_cast<float>(x - offset.x()), static_cast<float>(y - offset.y()),
                         static_cast<float>(z - offset.z()));
}

}  // namespace s2m
