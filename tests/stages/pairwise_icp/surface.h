// Test data for ICP: points sampled on an analytic, non-symmetric height field with exact normals,
// seen from two frames related by a known rigid motion, with Gaussian noise and gross outliers.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "pipeline/core/point_cloud.h"

namespace s2m::test {

// Wave amplitude and frequencies, bump height and width: enough relief that point-to-point ICP,
// which pairs with the nearest sample rather than the surface, is not trapped by the sampling.
inline constexpr double kWave = 0.3, kFx = 5.0, kFy = 4.5, kBump = 0.25, kWidth = 0.05;

// z = f(x, y): two incommensurate waves, an odd cubic and an off-centre bump, so no rigid motion
// other than the identity maps a patch of it onto itself.
inline double surface_height(double x, double y) {
  return kWave * std::sin(kFx * x + 0.5) * std::cos(kFy * y - 0.3) + 0.15 * x * x * y - 0.1 * y * y * y +
         kBump * std::exp(-((x - 0.35) * (x - 0.35) + (y + 0.25) * (y + 0.25)) / kWidth);
}

inline Eigen::Vector3d surface_normal(double x, double y) {
  const double g = std::exp(-((x - 0.35) * (x - 0.35) + (y + 0.25) * (y + 0.25)) / kWidth);
  const double fx = kWave * kFx * std::cos(kFx * x + 0.5) * std::cos(kFy * y - 0.3) + 0.3 * x * y +
                    kBump * g * (-2.0 * (x - 0.35) / kWidth);
  const double fy = -kWave * kFy * std::sin(kFx * x + 0.5) * std::sin(kFy * y - 0.3) + 0.15 * x * x -
                    0.3 * y * y + kBump * g * (-2.0 * (y + 0.25) / kWidth);
  return Eigen::Vector3d(-fx, -fy, 1.0).normalized();
}

struct SampleSpec {
  double half_extent = 1.0;       // samples cover [-h, h]^2 in (x, y)
  int grid = 80;                  // grid x grid jittered samples
  double noise = 0.0;             // std of Gaussian noise per coordinate
  double outlier_fraction = 0.0;  // share of points replaced by gross outliers off the surface
  unsigned seed = 1;
};

// Samples in the surface's own frame, mapped by `frame` (a point x of the surface is stored as
// frame * x; normals rotate alike). Outliers sit 0.1..0.4 above or below the surface.
inline PointCloud sample_surface(const SampleSpec& spec,
                                 const Eigen::Isometry3d& frame = Eigen::Isometry3d::Identity()) {
  std::mt19937 rng(spec.seed);
  std::uniform_real_distribution<double> jitter(-0.4, 0.4), unit(0.0, 1.0), offset(0.1, 0.4);
  std::normal_distribution<double> gauss(0.0, 1.0);
  PointCloud cloud;
  const double cell = 2.0 * spec.half_extent / spec.grid;
  for (int r = 0; r < spec.grid; ++r) {
    for (int c = 0; c < spec.grid; ++c) {
      const double x = -spec.half_extent + (c + 0.5 + jitter(rng)) * cell;
      const double y = -spec.half_extent + (r + 0.5 + jitter(rng)) * cell;
      Eigen::Vector3d p(x, y, surface_height(x, y));
      const Eigen::Vector3d n = surface_normal(x, y);
      if (unit(rng) < spec.outlier_fraction) p.z() += (unit(rng) < 0.5 ? -1.0 : 1.0) * offset(rng);
      const Eigen::Vector3d e(gauss(rng), gauss(rng), gauss(rng));
      p += spec.noise * e;
      cloud.points.push_back((frame * p).cast<float>());
      cloud.normals.push_back((frame.linear() * n).cast<float>());
    }
  }
  return cloud;
}

// Rotation by `angle_deg` about `axis` followed by a translation.
inline Eigen::Isometry3d make_motion(double angle_deg, const Eigen::Vector3d& axis,
                                     const Eigen::Vector3d& translation) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(angle_deg * M_PI / 180.0, axis.normalized()).toRotationMatrix();
  t.translation() = translation;
  return t;
}

// Rotation angle (degrees) and translation distance between two transforms.
inline double angle_error_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const Eigen::AngleAxisd aa(a.linear().transpose() * b.linear());
  return std::fabs(aa.angle()) * 180.0 / M_PI;
}
inline double translation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

}  // namespace s2m::test
