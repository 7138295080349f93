// Pair results (initial_alignment and pairwise_icp outputs) and scan poses as YAML files. The
// pair format is also what `scan2mesh export --pairs` writes for other tools: a top-level `pairs:`
// list; `transform` is 4 rows of 4 numbers mapping source-frame points into the target frame.
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "pipeline/core/math.h"

namespace s2m {

// A direction along which a refined pair's fit is weakly constrained (pairwise_icp's degeneracy
// test, docs/stages/pairwise_icp.md).
struct WeakDirection {
  std::string kind;  // "translation" or "rotation"
  Eigen::Vector3d direction =
      Eigen::Vector3d::UnitX();  // unit, target frame; rotation: the axis through `centre`
  double ratio = 0;              // share of the motion's point displacement the fit sees, 0..1
  // The sliding motion in the information matrices' 6-vector (rotation xyz about the target
  // origin in radians, translation xyz in scan units): this direction plus the compensating
  // motion of the other block. Its scale is arbitrary.
  Vector6d motion = Vector6d::Zero();
};

// How well a refined pair's fit constrains each motion block (see WeakDirection::ratio).
struct PairConstraint {
  bool assessed = false;         // false when the pair had no plane information (no normals)
  double translation_ratio = 0;  // weakest translation's ratio (Schur complement, rotation free)
  double rotation_ratio = 0;     // weakest rotation's ratio (translation free)
  Eigen::Vector3d translation_weakest = Eigen::Vector3d::UnitX();  // its direction, target frame
  Eigen::Vector3d rotation_weakest = Eigen::Vector3d::UnitX();     // its axis, target frame
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();                // centroid of the matched target points
  bool degenerate = false;          // some ratio is below pairwise_icp's degeneracy_ratio
  std::vector<WeakDirection> weak;  // every direction below it, translations first, weakest first
};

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
  // initial_alignment: how well a pose elsewhere fits, as a share of the chosen one (0 = none).
  double ambiguity = 0;
  // pairwise_icp only:
  int iterations = 0;
  bool converged = false;
  std::string termination;
  bool has_information = false;
  Matrix6d information = Matrix6d::Zero();  // (rotation xyz, translation xyz) ordering
  // Point-to-plane J^T J at the final pose (icp.h, IcpResult::plane_information), same ordering.
  bool has_plane_information = false;
  Matrix6d plane_information = Matrix6d::Zero();
  PairConstraint constraint;        // from plane_information and information
  std::vector<double> error_trace;  // RMSE per iteration
};

struct PairsFile {
  std::string stage;      // which stage wrote it
  double resolution = 0;  // the project's scan resolution the results refer to
  std::vector<PairResult> pairs;
};

// Throws IoError naming the file and the entry for malformed content.
PairsFile read_pairs(const std::string& path);
// The same from a loaded YAML document; `path` names it in errors.
PairsFile pairs_from_yaml(const YAML::Node& root, const std::string& path);
// Writes atomically; numbers with full precision, so read_pairs gives the same values back.
void write_pairs(const std::string& path, const PairsFile& pairs);
std::string pairs_to_yaml(const PairsFile& pairs);

// Per-scan poses (scan -> world), with the scan names, as YAML: `poses: [{scan, matrix}]`.
struct ScanPose {
  std::string scan;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

// Helpers shared by the YAML writers of core types.
std::string exact_number(double v);  // the shortest text that reads back to the same double
void emit_matrix4(YAML::Emitter& out, const Eigen::Matrix4d& m);  // 4 rows of 4 numbers, flow style
Eigen::Matrix4d read_matrix4(const YAML::Node& node, const std::string& path, const std::string& where);

}  // namespace s2m
