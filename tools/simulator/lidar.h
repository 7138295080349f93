// A virtual spinning multi-beam LiDAR: beams at fixed elevations swept through a full revolution,
// range noise growing with range, dropouts, and no-returns written as real sensors write them.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "tools/simulator/simulator.h"

namespace s2m {

// What the LiDAR writes where a beam got no return (no surface, out of range, dropped).
enum class NoReturn {
  kZeroPoint,  // an exact (0, 0, 0) point, as many real sensors' files do
  kOmit,       // nothing
};

// The sensor model. Lengths in metres (the scene's units). Beam b (0 = lowest) points at elevation
// lowest_elevation_deg + b * (highest - lowest) / (beams - 1); azimuth step a at 360 a / azimuth_steps
// degrees, counter-clockwise from +x seen from above.
struct LidarModel {
  int beams = 32;                     // beam count, [1, 1024]
  double lowest_elevation_deg = -16;  // lowest beam's elevation above the horizontal, degrees
  double highest_elevation_deg = 15;  // highest beam's elevation, degrees (> lowest unless beams = 1)
  int azimuth_steps = 1024;           // firings per revolution, [1, 100000]
  double min_range = 0.5;             // closer returns are discarded, metres (>= 0)
  double max_range = 100;             // farther returns are discarded, metres (> min_range)
  double noise_sigma = 0.01;          // range noise std at range 0, metres (sigma0)
  double noise_per_metre = 0.0002;    // added std per metre of range (k: sigma = sigma0 + k range)
  double dropout = 0;                 // probability that a valid return is lost, [0, 1)
  double max_incidence_deg = 90;      // returns more oblique than this are lost, (0, 90]; 90 = none
  NoReturn no_return = NoReturn::kZeroPoint;
  bool keep_grid = false;  // also store the beams x azimuth grid as cloud.grid
  uint64_t seed = 1;       // every random draw derives from it (and the frame index)

  // Throws std::invalid_argument naming the first field out of range.
  void check() const;
  double elevation_deg(int beam) const;  // beam in [0, beams)
  double range_sigma(double range) const { return noise_sigma + noise_per_metre * range; }
};

// Scan frame: the sensor at the origin, x forward, y left, z up. Points in grid order: row r is
// beam beams - 1 - r (row 0 = the highest beam, as in an image), then azimuth step by step. With
// kZeroPoint every cell writes one point (beams * azimuth_steps points); with kOmit only returns.
// With keep_grid, cloud.grid (rows = beams, cols = azimuth_steps) holds each return's point index
// and -1 for no return (a (0, 0, 0) point is never referenced by the grid).
// cloud.sensor.origin = (0, 0, 0); no view direction (the sensor sees all around).
// Frame i is named frame_names(poses.size())[i]; its pose is poses[i] (scan -> world).
// Deterministic for (mesh, model, poses) and identical for any thread count: frame i draws from
// its own generator (seed, i), one uniform (dropout) and one normal (noise) per cell in grid order.
std::vector<SimulatedScan> simulate_lidar(const TriangleMesh& mesh, const LidarModel& model,
                                          const std::vector<Eigen::Isometry3d>& poses);

// "frame_000", "frame_001", ... (more digits past 1000 frames): sorts in sequence order.
std::vector<std::string> frame_names(int count);

}  // namespace s2m
