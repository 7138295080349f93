// Angle constants and rotation angles: the constants are the usual doubles, and the angle is
// accurate at both ends of [0, 180] degrees.
#include "pipeline/core/math.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

namespace s2m {
namespace {

TEST(Math, ConstantsAreTheUsualDoubles) {
  EXPECT_EQ(kPi, M_PI);
  EXPECT_EQ(kDegToRad, M_PI / 180.0);
  EXPECT_EQ(kRadToDeg, 180.0 / M_PI);
}

TEST(Math, RotationAngleIsAccurateAtBothEnds) {
  for (double deg : {0.0, 1e-6, 0.05, 30.0, 90.0, 179.9, 180.0}) {
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(deg * kPi / 180.0, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
    EXPECT_NEAR(rotation_angle_deg(r), deg, 1e-9 + 1e-9 * deg) << deg;
    EXPECT_EQ(rotation_angle_deg(r), rotation_angle(r) * 180.0 / kPi);
  }
}

}  // namespace
}  // namespace s2m
