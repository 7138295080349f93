// The scanner's projection from its scan frame to its range grid's pixels, recovered from an
// organised scan's grid so that it outlives preprocess's downsampling: projective association
// (pairwise_icp) looks a point's partner up in the target's image instead of a KD-tree.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace s2m {

// Pixel coordinates: column u and row v, continuous, with cell (row, col) centred on (col, row).
struct SensorProjection {
  enum class Kind {
    // Each coordinate a ratio of two affine functions of the point: u = a.x~ / b.x~, v = c.x~ / d.x~
    // with x~ = (x, y, z, 1). A pinhole camera (b = d), an affine camera (b = d = (0, 0, 0, 1))
    // and a linear pushbroom or line scanner (one affine axis, one perspective) are all of it.
    kRational,
    // Azimuth and elevation about `origin` with the scan frame's z as the axis (a spinning LiDAR):
    // u = col_scale * wrap(azimuth - azimuth0) + col_offset, and v interpolated in the table of
    // each row's elevation (beams need not be evenly spaced).
    kSpherical,
  };
  Kind kind = Kind::kRational;
  int rows = 0;
  int cols = 0;
  size_t cells = 0;       // valid grid cells it was fitted to (how dense the native image is)
  double rms_pixels = 0;  // fit residual over those cells
  // kRational: the rows of the 4 x 4 matrix [a; b; c; d].
  Eigen::Matrix4d rational = Eigen::Matrix4d::Zero();
  // kSpherical:
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double azimuth0 = 0, col_scale = 0, col_offset = 0;  // radians; pixels per radian; pixels
  bool periodic = false;                               // the columns span a full turn
  std::vector<double> row_elevation;                   // radians, one per row, strictly monotone

  // The point's pixel, or nothing when it lies behind the sensor or outside the image by more
  // than half a cell (columns wrap when periodic).
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& p) const;

  // The same projection for points written with `offset` subtracted (local_point): x_local =
  // x - offset.
  SensorProjection shifted(const Eigen::Vector3d& offset) const;

  // One line of words for a PLY's obj_info ("projection rational ..."), and back. parse throws
  // std::invalid_argument saying what is wrong.
  std::string to_text() const;
  std::string brief() const;  // "rational, 0.0021 px RMS over 40256 cells"
  static SensorProjection parse(const std::string& words);
};

// Why a grid gave no projection (empty when one was fitted).
struct ProjectionFit {
  std::optional<SensorProjection> projection;
  std::string failure;  // "fewer than 12 valid cells", "residual 2.3 px above 0.5 px", ...
};

// Fits both kinds to a range grid's valid cells (index[row * cols + col] = point or -1, as
// RangeGrid) and keeps the one with the smaller residual when that is at most `max_rms_pixels`.
// The spherical kind is taken about `origin` (the sensor's, else the scan frame's). A rational
// fit must be pinned down: points close to one plane (a flat wall) leave its denominators free off
// that plane, and it is refused. The points must be finite.
ProjectionFit fit_projection(const std::vector<Eigen::Vector3f>& points, int rows, int cols,
                             const std::vector<int32_t>& index, const Eigen::Vector3d& origin,
                             double max_rms_pixels = 0.5);

// The spherical kind for a spinning multi-beam LiDAR delivered without its grid: the points'
// elevations about `origin` fall into rings, one per beam, told apart by the gaps between them
// (the largest jump in the sorted elevation gaps, at least kRingGapRatio x the widest gap inside a
// ring); each ring is a row at its median elevation, and the columns step by the median azimuth
// gap between neighbours along a ring, over a full turn. Refused when the elevations do not fall
// into at least 2 such rings, each narrower than half the gaps beside it and the median holding at
// least 32 points (a camera's points, a scan moved off its sensor, merged scans).
inline constexpr double kRingGapRatio = 4.0;
ProjectionFit fit_ring_projection(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& origin,
                                  double max_rms_pixels = 0.5);

}  // namespace s2m
