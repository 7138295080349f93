// Uses the installed preprocess library on a plane 1 m in front of the sensor, sampled every
// 10 mm: the measured resolution must be the sampling and every normal must face the sensor.
#include <cmath>
#include <cstdio>

#include "stages/preprocess/preprocess.h"

int main() {
  s2m::PointCloud cloud;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j) cloud.points.emplace_back(0.01f * (i - 30), 0.01f * (j - 30), 1.0f);
  const double resolution = s2m::preprocess::scan_resolution(cloud, 1);
  if (std::fabs(resolution - 0.01) > 1e-4) {
    std::printf("resolution %g, expected 0.01\n", resolution);
    return 1;
  }
  const s2m::preprocess::PreprocessResult r =
      s2m::preprocess::preprocess_scan(cloud, s2m::preprocess::PreprocessOptions{}, resolution, 1);
  if (!r.cloud.has_normals() || r.cloud.size() < 1000) {
    std::printf("preprocess kept %zu points, normals %d\n", r.cloud.size(), r.cloud.has_normals());
    return 1;
  }
  for (const auto& n : r.cloud.normals) {
    if (!(n.z() < -0.99f)) {
      std::printf("normal (%g %g %g) does not face the sensor\n", n.x(), n.y(), n.z());
      return 1;
    }
  }
  std::printf("ok: resolution %g, %zu points, normals toward the sensor\n", resolution, r.cloud.size());
  return 0;
}
