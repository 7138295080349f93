// Tests of the length-unit table and the scale between two units.
#include "pipeline/core/units.h"

#include <gtest/gtest.h>

namespace s2m {
namespace {

TEST(Units, MetresPerUnitOfTheKnownUnits) {
  EXPECT_DOUBLE_EQ(*metres_per_unit("m"), 1.0);
  EXPECT_DOUBLE_EQ(*metres_per_unit("mm"), 0.001);
  EXPECT_DOUBLE_EQ(*metres_per_unit("in"), 0.0254);
  EXPECT_DOUBLE_EQ(*metres_per_unit("ft"), 0.3048);
  EXPECT_FALSE(metres_per_unit("furlong"));
  EXPECT_FALSE(metres_per_unit("M"));  // unit names are case-sensitive (Mm would be megametres)
}

TEST(Units, ScaleBetweenUnits) {
  EXPECT_DOUBLE_EQ(*unit_scale("m", "mm"), 1000.0);
  EXPECT_DOUBLE_EQ(*unit_scale("mm", "m"), 0.001);
  EXPECT_NEAR(*unit_scale("in", "mm"), 25.4, 1e-12);
  EXPECT_NEAR(*unit_scale("ft", "in"), 12.0, 1e-12);
  EXPECT_DOUBLE_EQ(*unit_scale("cm", "cm"), 1.0);
  EXPECT_FALSE(unit_scale("m", "parsec"));
  EXPECT_FALSE(unit_scale("pixels", "mm"));
}

}  // namespace
}  // namespace s2m
