// Angle constants and rotation angles shared by the stages and tools, defined once so that every
// unit converts the same way.
#pragma once

#include <Eigen/Core>

namespace s2m {

inline constexpr double kPi = 3.14159265358979323846;  // the same double as M_PI
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;

// Rigid-motion 6-vectors and their 6 x 6 matrices (information, J^T J): rotation xyz first,
// then translation xyz, wherever they appear.
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// Rotation angle of a rotation matrix in radians, in [0, pi]: atan2 of the sine and cosine
// parts, accurate near 0 and near pi, unlike acos((trace - 1) / 2).
double rotation_angle(const Eigen::Matrix3d& r);

// rotation_angle(r) in degrees (computed as rotation_angle(r) * 180 / pi).
double rotation_angle_deg(const Eigen::Matrix3d& r);

}  // namespace s2m
