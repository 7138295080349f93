// Stanford .conf pose files ("bmesh FILE tx ty tz qx qy qz qw"). Convention, verified on the
// bunny data: a point p of FILE maps into the common frame as p_world = R(q)^T * p + t.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

namespace s2m {

struct ConfEntry {
  std::string file;        // as written after "bmesh"
  Eigen::Isometry3d pose;  // maps scan points into the common frame
};

struct ConfFile {
  std::optional<Eigen::Isometry3d> camera;  // the "camera" line, kept for round trips
  std::vector<ConfEntry> entries;
};

// The pose that a .conf line (t, q) stands for, and back.
Eigen::Isometry3d pose_from_conf(const Eigen::Vector3d& t, const Eigen::Quaterniond& q);
void pose_to_conf(const Eigen::Isometry3d& pose, Eigen::Vector3d* t, Eigen::Quaterniond* q);

// Throws IoError with the line number for malformed lines.
ConfFile read_conf(const std::string& path);
// Writes atomically, full double precision.
void write_conf(const std::string& path, const ConfFile& conf);

// The pose of each scan (by its file path and its name) in a .conf, or nullopt when the .conf has
// none. An entry matches a scan when its file name equals the scan's file name, or the two agree
// without extension, or the entry's name without extension is the scan's name.
std::vector<std::optional<Eigen::Isometry3d>> match_conf_poses(const ConfFile& conf,
                                                               const std::vector<std::string>& scan_paths,
                                                               const std::vector<std::string>& scan_names);

}  // namespace s2m
