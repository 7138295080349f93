#include "pipeline/core/intrinsic_frame.h"

#include <Eigen/Eigenvalues>

namespace s2m {

IntrinsicFrame intrinsic_frame(const std::vector<Eigen::Vector3f>& points) {
  IntrinsicFrame f;
  if (points.empty()) return f;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& p : points) sum += p.cast<double>();
  f.origin = sum / static_cast<double>(points.size());
  if (points.size() < 3) return f;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d d = p.cast<double>() - f.origin;
    cov += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  // Eigen sorts ascending; the frame wants the largest spread first.
  Eigen::Matrix3d axes;
  for (int k = 0; k < 3; ++k) axes.col(k) = eig.eigenvectors().col(2 - k);
  Eigen::Vector3d third = Eigen::Vector3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d c = axes.transpose() * (p.cast<double>() - f.origin);
    third += c.cwiseProduct(c).cwiseProduct(c);
  }
  for (int k = 0; k < 2; ++k)
    if (third[k] < 0) axes.col(k) = -axes.col(k);
  axes.col(2) = axes.col(0).cross(axes.col(1));
  f.axes = axes;
  return f;
}

}  // namespace s2m
