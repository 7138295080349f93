// Pair results (initial_alignment and pairwise_icp outputs) and scan poses as YAML files. The
// pair format is also what `scan2mesh export --pairs` writes for other tools: a top-level `pairs:`
// list; `transform` is 4 rows of 4 numbers mapping source-frame points into the target frame.
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace s2m {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

struct PairResult {
  std::string source;  // scan names (file name without extension)
  std::string target;
  bool accepted = false;
  std::string reason;  // why rejected ("" when accepted)
  std::string method;  // e.g. "fpfh", "multistart", "given", "point_to_plane"
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();  // source frame -> target frame
  double fitness = 0;      // share of source points with a target point within the distance
  double inlier_rmse = 0;  // scan units
  size_t inliers = 0;      // correspondences counted in fitness / rmse
  double overlap = 0;      // estimated overlap of the pair (share of source points), 0..1
  // pairwise_icp only:
  int iterations = 0;
  bool converged = false;
  std::string termination;
  bool has_information = false;
  Matrix6d information = Matrix6d::Zero();  // (rotation xyz, translation xyz) ordering
  std::vector<double> error_trace;          // RMSE per iteration
};

struct PairsFile {
  std::string stage;  // which stage wrote it
  double resolution = 0;  // the project's scan resolution the results refer to
  std::vector<PairResult> pairs;
};

// Throws IoError naming the file and the entry for malformed content.
PairsFile read_pairs(const std::string& path);
// Writes atomically; numbers with full precision, so read_pairs gives the same values back.
void write_pairs(const std::string& path, const PairsFile& pairs);
std::string pairs_to_yaml(const PairsFile& pairs);

// Per-scan poses (scan -> world), with the scan names, as YAML: `poses: [{scan, matrix}]`.
struct ScanPose {
  std::string scan;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

// Helpers shared by the YAML writers of core types.
void emit_matrix4(YAML::Emitter& out, const Eigen::Matrix4d& m);  // 4 rows of 4 numbers, flow style
Eigen::Matrix4d read_matrix4(const YAML::Node& node, const std::string& path, const std::string& where);

}  // namespace s2m
