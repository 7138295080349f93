// Merging of posed scans and grid thinning (see merge.h).
#include "stages/surface/merge.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "pipeline/core/errors.h"

namespace s2m::surface {

namespace {

constexpr const char* kStage = "surface";

}  // namespace

MergedCloud merge_clouds(const std::vector<PointCloud>& clouds,
                         const std::vector<std::optional<Eigen::Isometry3d>>& poses) {
  if (clouds.size() != poses.size()) {
    throw StageError(kStage, "merge: " + std::to_string(clouds.size()) + " clouds but " +
                                 std::to_string(poses.size()) + " poses");
  }
  if (clouds.size() > std::numeric_limits<uint16_t>::max()) {
    throw StageError(kStage, "merge: more than 65535 scans cannot be indexed in the merged cloud");
  }
  MergedCloud out;
  size_t total = 0;
  for (size_t i = 0; i < clouds.size(); ++i) {
    if (poses[i]) total += clouds[i].size();
  }
  out.points.reserve(total);
  out.normals.reserve(total);
  out.scan.reserve(total);
  bool colors = false, intensity = false, all_colors = true, all_intensity = true;
  for (size_t i = 0; i < clouds.size(); ++i) {
    if (!poses[i] || clouds[i].empty()) continue;
    const bool c = clouds[i].colors.size() == clouds[i].size(),
               v = clouds[i].intensity.size() == clouds[i].size();
    colors = colors || c;
    intensity = intensity || v;
    all_colors = all_colors && c;
    all_intensity = all_intensity && v;
  }
  colors = colors && all_colors;
  intensity = intensity && all_intensity;
  if (colors) out.colors.reserve(total);
  if (intensity) out.intensity.reserve(total);
  for (size_t i = 0; i < clouds.size(); ++i) {
    if (!poses[i]) continue;
    const PointCloud& c = clouds[i];
    if (!c.empty() && !c.has_normals()) {
      throw StageError(kStage, "merge: scan " + std::to_string(i) + " has no normals");
    }
    const Eigen::Matrix3d rotation = poses[i]->linear();
    const Eigen::Vector3d translation = poses[i]->translation();
    out.sensors.push_back(c.sensor.origin ? std::optional<Eigen::Vector3d>(*poses[i] * *c.sensor.origin)
                                          : std::nullopt);
    for (size_t k = 0; k < c.size(); ++k) {
      const Eigen::Vector3d n = c.normals[k].cast<double>();
      const double length = n.norm();
      if (!c.points[k].allFinite() || !(length > 0) || !std::isfinite(length)) continue;
      out.points.push_back((rotation * c.points[k].cast<double>() + translation).cast<float>());
      out.normals.push_back((rotation * (n / length)).cast<float>());
      out.scan.push_back(static_cast<uint16_t>(i));
      if (colors) out.colors.push_back(c.colors[k]);
      if (intensity) out.intensity.push_back(c.intensity[k]);
    }
  }
  return out;
}

MergedCloud thin_cloud(const MergedCloud& cloud, double spacing) {
  if (!(spacing > 0) || cloud.size() == 0) return cloud;
  const size_t n = cloud.size();
  std::vector<std::array<int64_t, 3>> keys(n);
  for (size_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) keys[i][a] = static_cast<int64_t>(std::floor(cloud.points[i][a] / spacing));
  }
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return keys[a] < keys[b]; });

  MergedCloud out;
  out.sensors = cloud.sensors;
  for (size_t begin = 0; begin < n;) {
    size_t end = begin + 1;
    while (end < n && keys[order[end]] == keys[order[begin]]) ++end;
    Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
    for (size_t j = begin; j < end; ++j) normal_sum += cloud.normals[order[j]].cast<double>();
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    size_t used = 0;
    if (normal_sum.norm() > 1e-6) {
      for (size_t j = begin; j < end; ++j) {
        const size_t i = order[j];
        if (cloud.normals[i].cast<double>().dot(normal_sum) <= 0) continue;
        centroid += cloud.points[i].cast<double>();
        normal += cloud.normals[i].cast<double>();
        ++used;
      }
    }
    size_t nearest = order[begin];
    if (used > 0 && normal.norm() > 1e-6) {
      centroid /= static_cast<double>(used);
      normal.normalize();
      double best = std::numeric_limits<double>::infinity();
      for (size_t j = begin; j < end; ++j) {
        const double d = (cloud.points[order[j]].cast<double>() - centroid).squaredNorm();
        if (d < best) {
          best = d;
          nearest = order[j];
        }
      }
      out.points.push_back(centroid.cast<float>());
      out.normals.push_back(normal.cast<float>());
    } else {
      // Opposite normals in one cube: averaging would merge two sides of a sheet.
      const Eigen::Vector3d centre =
          (Eigen::Vector3d(keys[order[begin]][0], keys[order[begin]][1], keys[order[begin]][2]) +
           Eigen::Vector3d::Constant(0.5)) *
          spacing;
      double best = std::numeric_limits<double>::infinity();
      for (size_t j = begin; j < end; ++j) {
        const double d = (cloud.points[order[j]].cast<double>() - centre).squaredNorm();
        if (d < best) {
          best = d;
          nearest = order[j];
        }
      }
      out.points.push_back(cloud.points[nearest]);
      out.normals.push_back(cloud.normals[nearest]);
    }
    out.scan.push_back(cloud.scan[nearest]);
    begin = end;
  }
  return out;
}

}  // namespace s2m::surface
