// Uniform voxel keypoints: sort points by (voxel, distance to the voxel centre, index) and keep the
// first of each voxel.
#include "stages/initial_alignment/keypoints.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <tuple>

#include "pipeline/core/intrinsic_frame.h"

namespace s2m::align {

std::vector<int> voxel_keypoints(const std::vector<Eigen::Vector3f>& points, double voxel_size) {
  std::vector<int> all(points.size());
  std::iota(all.begin(), all.end(), 0);
  if (voxel_size <= 0 || points.empty()) return all;

  struct Entry {
    int64_t x, y, z;
    double d2;  // squared distance to the voxel centre
    int index;
  };
  // 2^40 voxels per axis keeps the keys exact in double and far from int64 overflow.
  constexpr double kMaxCell = 1099511627776.0;
  std::vector<Entry> entries(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = points[i].cast<double>();
    const Eigen::Vector3d c = (p / voxel_size).array().floor();
    if (!c.allFinite() || c.cwiseAbs().maxCoeff() > kMaxCell)
      throw std::invalid_argument("voxel_keypoints: voxel_size " + std::to_string(voxel_size) +
                                  " is too small for the extent of the points");
    const Eigen::Vector3d centre = (c.array() + 0.5) * voxel_size;
    entries[i] = Entry{static_cast<int64_t>(c.x()), static_cast<int64_t>(c.y()), static_cast<int64_t>(c.z()),
                       (p - centre).squaredNorm(), static_cast<int>(i)};
  }
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return std::tie(a.x, a.y, a.z, a.d2, a.index) < std::tie(b.x, b.y, b.z, b.d2, b.index);
  });
  std::vector<int> out;
  for (size_t i = 0; i < entries.size(); ++i) {
    const bool first = i == 0 || entries[i].x != entries[i - 1].x || entries[i].y != entries[i - 1].y ||
                       entries[i].z != entries[i - 1].z;
    if (first) out.push_back(entries[i].index);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<int> intrinsic_voxel_keypoints(const std::vector<Eigen::Vector3f>& points, double voxel_size) {
  if (voxel_size <= 0 || points.size() < 3) return voxel_keypoints(points, voxel_size);
  const IntrinsicFrame frame = intrinsic_frame(points);
  std::vector<Eigen::Vector3f> local(points.size());
  for (size_t i = 0; i < points.size(); ++i) local[i] = frame.local(points[i].cast<double>()).cast<float>();
  return voxel_keypoints(local, voxel_size);
}

}  // namespace s2m::align
