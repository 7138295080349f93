// Test data for the initial-alignment tests: analytic surfaces sampled with exact normals, and
// "preprocessed" simulated views of the asymmetric blob (ray-cast, voxel-thinned, true normals).
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "pipeline/core/point_cloud.h"
#include "stages/initial_alignment/keypoints.h"
#include "tools/simulator/simulator.h"

namespace s2m::test {

constexpr double kPi = 3.14159265358979323846;

// A sphere sampled on a Fibonacci spiral, outward normals.
inline PointCloud sample_sphere(int n, double radius) {
  PointCloud c;
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(1.0 - z * z);
    const Eigen::Vector3d d(r * std::cos(golden * i), r * std::sin(golden * i), z);
    c.points.push_back((radius * d).cast<float>());
    c.normals.push_back(d.cast<float>());
  }
  return c;
}

// The plane z = 0 on a square grid of n x n points, normals +z.
inline PointCloud sample_plane(int n, double spacing) {
  PointCloud c;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      c.points.emplace_back(static_cast<float>(i * spacing), static_cast<float>(j * spacing), 0.0f);
      c.normals.emplace_back(0.0f, 0.0f, 1.0f);
    }
  return c;
}

// A bumpy height field z = f(x, y) with no symmetry, on [x0, x1] x [y0, y1] at `spacing`,
// exact unit normals (-f_x, -f_y, 1) / norm.
inline double height(double x, double y) {
  return 0.25 * std::sin(2.1 * x + 0.3) + 0.18 * std::cos(1.7 * y - 0.4) + 0.12 * x * y +
         0.08 * std::sin(3.3 * x * y);
}
inline PointCloud sample_height_field(double x0, double x1, double y0, double y1, double spacing) {
  PointCloud c;
  for (double x = x0; x <= x1 + 1e-12; x += spacing)
    for (double y = y0; y <= y1 + 1e-12; y += spacing) {
      const double fx =
          0.25 * 2.1 * std::cos(2.1 * x + 0.3) + 0.12 * y + 0.08 * 3.3 * y * std::cos(3.3 * x * y);
      const double fy =
          -0.18 * 1.7 * std::sin(1.7 * y - 0.4) + 0.12 * x + 0.08 * 3.3 * x * std::cos(3.3 * x * y);
      c.points.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(height(x, y)));
      c.normals.push_back(Eigen::Vector3d(-fx, -fy, 1.0).normalized().cast<float>());
    }
  return c;
}

inline PointCloud transformed(const PointCloud& in, const Eigen::Isometry3d& t) {
  PointCloud out = in;
  for (auto& p : out.points) p = (t * p.cast<double>()).cast<float>();
  for (auto& n : out.normals) n = (t.linear() * n.cast<double>()).cast<float>();
  return out;
}

inline Eigen::Isometry3d make_transform(double angle_deg, const Eigen::Vector3d& axis,
                                        const Eigen::Vector3d& t) {
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  x.linear() = Eigen::AngleAxisd(angle_deg * kPi / 180.0, axis.normalized()).toRotationMatrix();
  x.translation() = t;
  return x;
}

inline double rotation_error_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const Eigen::Matrix3d r = a.linear().transpose() * b.linear();
  return std::acos(std::clamp((r.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / kPi;
}

// The whole blob: vertices of its tessellation at relative sag `sag`, thinned to one per voxel of
// `voxel`, with exact analytic normals. Two sags give two different samplings of one surface.
inline PointCloud blob_samples(double sag, double voxel) {
  ShapeParams params = shape_params_for_size(Shape::kBlob, 1.0);
  params.max_relative_sag = sag;
  const TriangleMesh mesh = make_shape(Shape::kBlob, params);
  std::vector<Eigen::Vector3f> points;
  for (const auto& v : mesh.vertices) points.push_back(v.cast<float>());
  PointCloud c;
  for (int i : align::voxel_keypoints(points, voxel)) {
    c.points.push_back(points[i]);
    c.normals.push_back(shape_true_normal(Shape::kBlob, params, mesh.vertices[i]).cast<float>());
  }
  return c;
}

// Simulated views of the blob (radius 1) on an equatorial ring of `views` (elevation 0: views
// 180 degrees apart see disjoint halves), thinned to one point per voxel of `voxel`, with the
// simulator's exact triangle normals (facing the scanner), in their own scan frames.
struct BlobViews {
  std::vector<PointCloud> clouds;
  std::vector<Eigen::Isometry3d> poses;  // scan -> world
  double voxel = 0;
};
inline const BlobViews& blob_views() {
  static const BlobViews views = [] {
    BlobViews v;
    v.voxel = 0.03;
    ShapeParams params = shape_params_for_size(Shape::kBlob, 1.0);
    params.max_relative_sag = 1e-3;
    const TriangleMesh mesh = make_shape(Shape::kBlob, params);
    ScannerRig rig;
    rig.ring_views = 6;
    rig.elevation_deg = 0;
    rig.rows = 150;
    rig.cols = 200;
    rig.store_normals = true;
    rig.noise_sigma = 0.002;
    rig.seed = 7;
    for (const SimulatedScan& s : simulate_scans(mesh, rig)) {
      PointCloud c;
      for (int i : align::voxel_keypoints(s.cloud.points, v.voxel)) {
        c.points.push_back(s.cloud.points[i]);
        c.normals.push_back(s.cloud.normals[i]);
      }
      v.clouds.push_back(std::move(c));
      v.poses.push_back(s.pose);
    }
    return v;
  }();
  return views;
}

}  // namespace s2m::test
