// A virtual depth camera (Kinect / structured-light class): a pinhole depth image with noise
// growing with the square of depth, a working range, and invalid pixels left out of the cloud.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "tools/simulator/simulator.h"

namespace s2m {

// The camera model. Lengths in metres. Depth noise std (axial, along the optical axis):
// sigma(z) = noise_sigma + noise_quadratic * (z - noise_offset)^2, the fit published for the
// Kinect v1 by Nguyen, Izadi and Lovell (3DIMPVT 2012): 0.0012 + 0.0019 (z - 0.4)^2 m.
struct DepthCameraModel {
  int rows = 480;                   // image rows (row 0 = top), [1, 100000]
  int cols = 640;                   // image columns (column 0 = left), [1, 100000]
  double horizontal_fov_deg = 58;   // full horizontal field of view, (0, 170) degrees
  double vertical_fov_deg = 45;     // full vertical field of view, (0, 170) degrees
  double min_depth = 0.3;           // nearer pixels are invalid, metres (>= 0)
  double max_depth = 4.0;           // farther pixels are invalid, metres (> min_depth)
  double noise_sigma = 0.0012;      // depth noise std at noise_offset, metres
  double noise_quadratic = 0.0019;  // growth of the std with the squared depth, 1/metre
  double noise_offset = 0.4;        // depth where the std is smallest, metres (>= 0)
  double dropout = 0;               // probability that a valid pixel is lost, [0, 1)
  double max_incidence_deg = 80;    // more oblique surfaces give no depth, (0, 90]
  uint64_t seed = 1;                // every random draw derives from it (and the frame index)

  // Throws std::invalid_argument naming the first field out of range.
  void check() const;
  double depth_sigma(double depth) const {
    return noise_sigma + noise_quadratic * (depth - noise_offset) * (depth - noise_offset);
  }
  double focal_x() const;  // pixels: (cols / 2) / tan(horizontal_fov / 2)
  double focal_y() const;  // pixels: (rows / 2) / tan(vertical_fov / 2)
};

// Scan frame: the existing scanner's camera convention (the Stanford one): camera at the origin
// looking along -z, x right, y up in the image, so visible points have z < 0 and the viewing
// direction is +z (cloud.sensor.view_direction). Pixel (r, c) sees along
// ((c + 1/2 - cols/2) / fx, (rows/2 - r - 1/2) / fy, -1); its point is depth times that vector, so
// noise moves a point along its ray and its depth (-z) is the measured depth. Invalid pixels (no
// surface, outside [min_depth, max_depth], too oblique, dropped) are left out; cloud.grid
// (rows x cols) holds each valid pixel's point index and -1 elsewhere. Frame names, poses and
// determinism as simulate_lidar (own random stream).
std::vector<SimulatedScan> simulate_depth_camera(const TriangleMesh& mesh, const DepthCameraModel& model,
                                                 const std::vector<Eigen::Isometry3d>& poses);

}  // namespace s2m
