// Sample consensus (RANSAC) over putative correspondences: 3-point samples, cheap prerejection
// (degenerate triangle, edge-length similarity, distance and normal checks after the sample's
// transform), inlier counting, confidence-based stop, and a weighted least-squares refit.
// Seeded and identical for any thread count.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <vector>

#include "stages/initial_alignment/matching.h"

namespace s2m::align {

struct RansacOptions {
  double max_correspondence_distance = 0;  // inlier bound |T p_s - p_t|, scan units (> 0)
  double edge_length_similarity = 0.9;     // prerejection: shorter/longer of each edge pair >= this, (0, 1)
  double normal_angle_deg = 30;            // prerejection: angle(R n_s, n_t) <= this; >= 180 = off
  int max_iterations = 100000;             // samples drawn at most
  double confidence = 0.999;               // stop when a better sample is this unlikely to come, (0, 1)
  int batch_size = 256;                    // samples drawn and evaluated per parallel batch
  int max_hypotheses = 4;                  // distinct hypotheses returned, best first
  // Hypotheses count as distinct when their rotations differ by more than this (degrees) or they
  // move the source centroid apart by more than 3 max_correspondence_distance.
  double distinct_angle_deg = 10;
};

// Why a sample was turned down before inlier counting.
enum class SampleCheck {
  kAccepted,
  kDegenerate,  // repeated point or (nearly) collinear triangle
  kEdgeLength,  // a source edge and its target edge differ by more than the similarity allows
  kDistance,    // a sample point lands farther than max_correspondence_distance from its match
  kNormal,      // a transformed source normal disagrees with its match's normal
};
const char* sample_check_name(SampleCheck check);

// The edge-length test of Open3D's CorrespondenceCheckerBasedOnEdgeLength: for every pair of the
// three points, min(|a_i - a_j|, |b_i - b_j|) >= similarity * max(...).
bool edge_lengths_similar(const std::array<Eigen::Vector3d, 3>& a, const std::array<Eigen::Vector3d, 3>& b,
                          double similarity);

// Least-squares rigid transform T minimising sum w_i |T s_i - t_i|^2 (weighted Kabsch/Umeyama
// without scale, reflection-corrected). Empty weights = all 1. Needs >= 3 non-collinear points
// with positive weight; returns false (and leaves *out) otherwise.
bool fit_rigid(const std::vector<Eigen::Vector3d>& source, const std::vector<Eigen::Vector3d>& target,
               const std::vector<double>& weights, Eigen::Isometry3d* out);

// The whole prerejection of one sample: on kAccepted, *transform is the sample's rigid fit.
// Normals may be null (normal check skipped).
SampleCheck check_sample(const std::array<Eigen::Vector3d, 3>& source,
                         const std::array<Eigen::Vector3d, 3>& target,
                         const std::array<Eigen::Vector3d, 3>* source_normals,
                         const std::array<Eigen::Vector3d, 3>* target_normals, const RansacOptions& options,
                         Eigen::Isometry3d* transform);

struct RansacHypothesis {
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  int inliers = 0;         // correspondences within max_correspondence_distance
  double inlier_rmse = 0;  // of those
};

struct RansacResult {
  bool found = false;  // some sample passed prerejection and had >= 3 inliers
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();  // source -> target, = hypotheses[0]
  int inliers = 0;
  double inlier_rmse = 0;
  std::vector<int> inlier_indices;  // into the correspondences, ascending
  // Distinct refit hypotheses, most inliers first; [1] (if any) is the runner-up a symmetric or
  // ambiguous pair produces.
  std::vector<RansacHypothesis> hypotheses;
  int iterations = 0;           // samples drawn
  int required_iterations = 0;  // last confidence-based estimate
  int rejected_degenerate = 0;
  int rejected_edge_length = 0;
  int rejected_distance = 0;
  int rejected_normal = 0;
  int evaluated = 0;  // samples that reached inlier counting
};

// RANSAC over `correspondences` between source and target points (normals may be empty: no normal
// check). Samples come from std::mt19937_64(seed) in sequence; batches are evaluated in parallel
// (`threads`, 0 = all) into fixed slots and ranked by (inliers, then draw order), so the result
// depends on the seed, never on the thread count. The stop test runs between batches.
RansacResult ransac_registration(const std::vector<Eigen::Vector3f>& source_points,
                                 const std::vector<Eigen::Vector3f>& source_normals,
                                 const std::vector<Eigen::Vector3f>& target_points,
                                 const std::vector<Eigen::Vector3f>& target_normals,
                                 const std::vector<Correspondence>& correspondences,
                                 const RansacOptions& options, uint64_t seed, int threads);

// Rotation angle (degrees) of a^-1 b.
double rotation_difference_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);

}  // namespace s2m::align
