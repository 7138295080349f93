// Global matching without descriptors (after Besl & McKay 1992, section VI): ICP started from a
// uniform set of rotations about the centroids (point-to-plane here, not their point-to-point), keeping the
// start that ends with the best fit. For shapes whose features are too smooth or too repetitive for FPFH,
// when most of each cloud overlaps the other (scan to model, whole-object scans): the starts put the
// centroids together, which is wrong for a small partial overlap.
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "pipeline/core/icp_factor.h"
#include "pipeline/core/kdtree.h"

namespace s2m::align {

// The 24 rotations of the cube (octahedral group), identity first.
std::vector<Eigen::Quaterniond> cube_rotations();

// n rotations spread uniformly over SO(3) by the Super-Fibonacci spiral (Alexa, CVPR 2022).
std::vector<Eigen::Quaterniond> super_fibonacci_rotations(int n);

// The start set: the 24 cube rotations when n <= 24, else a Super-Fibonacci set of n.
std::vector<Eigen::Quaterniond> start_rotations(int n);

struct MultistartOptions {
  int rotations = 64;                      // start rotations (>= 24; 24 = the cube group)
  double max_correspondence_distance = 0;  // final pairing bound, scan units (> 0)
  int coarse_iterations = 15;              // point-to-plane iterations from every start (on the subset)
  double initial_fraction = 0.3;           // first pairing bound of the coarse round, x the source extent
  int fine_iterations = 25;                // point-to-plane iterations of the best few starts (all points)
  int keep = 4;                            // starts refined after the coarse round
  int max_points = 800;                    // source points used by the coarse round (evenly spaced)
  double normal_angle_deg = 60;            // pairing gate for normals (also on the fitness count)
  double distinct_angle_deg = 10;          // results closer than this count as the same solution
  icp::Metric metric = icp::Metric::kPointToPlane;  // the ICP step's factor (refine.h)
};

struct MultistartResult {
  bool found = false;
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();  // source -> target
  double fitness = 0;  // share of source points within the bound, normals agreeing
  double rmse = 0;     // of those
  int pairs = 0;
  int best_start = -1;  // index into start_rotations(rotations)
  int starts = 0;
  double second_fitness = 0;  // best fitness of a solution distinct from the best (0 = none)
};

// Searches source -> target. Each start: rotate the source about its centroid and put that
// centroid on the target's. Starts run in parallel (`threads`, 0 = all) into fixed slots and are
// ranked by (fitness, then lower RMSE, then start index): identical for any thread count.
MultistartResult multistart_registration(const std::vector<Eigen::Vector3f>& source_points,
                                         const std::vector<Eigen::Vector3f>& source_normals,
                                         const std::vector<Eigen::Vector3f>& target_points,
                                         const std::vector<Eigen::Vector3f>& target_normals,
                                         const KdTree& target_tree, const MultistartOptions& options,
                                         int threads);

}  // namespace s2m::align
