// Tests of the readable numbers: unit choice at each boundary, digits, durations and counts.
#include "pipeline/core/readable.h"

#include <gtest/gtest.h>

namespace s2m {
namespace {

TEST(Readable, SignificantDigitsWithoutExponent) {
  EXPECT_EQ(significant(0.000258413), "0.000258");
  EXPECT_EQ(significant(12.345), "12.3");
  EXPECT_EQ(significant(1234.6), "1235");
  EXPECT_EQ(significant(9.996), "10.0");  // rounding adds a digit: still three significant
  EXPECT_EQ(significant(0), "0");
  EXPECT_EQ(significant(-0.0421), "-0.0421");
}

TEST(Readable, LengthPicksTheUnitThatSuitsItsSize) {
  EXPECT_EQ(readable_length(0.000258413, "m"), "0.258 mm");
  EXPECT_EQ(readable_length(0.0000042, "m"), "4.20 \u00b5m");
  EXPECT_EQ(readable_length(0.00001, "m"), "0.0100 mm");  // 10 µm is the lower end of mm
  EXPECT_EQ(readable_length(0.9999, "m"), "1.00 m");      // would print as 1000 mm
  EXPECT_EQ(readable_length(5.8, "m"), "5.80 m");
  EXPECT_EQ(readable_length(1234.0, "m"), "1.23 km");
  EXPECT_EQ(readable_length(0.26, "mm"), "0.260 mm");
  EXPECT_EQ(readable_length(2.0, "in"), "50.8 mm");
  EXPECT_EQ(readable_length(0, "m"), "0 mm");
  EXPECT_EQ(readable_length(0.0123, "pixels"), "0.0123 pixels");  // not a length: kept as given
}

TEST(Readable, AnglesTimesMemoryCountsShares) {
  EXPECT_EQ(readable_angle(0.14812), "0.148\u00b0");
  EXPECT_EQ(readable_duration(0.027), "0.03 s");
  EXPECT_EQ(readable_duration(0.004), "0.004 s");
  EXPECT_EQ(readable_duration(12.44), "12.4 s");
  EXPECT_EQ(readable_duration(339.4), "5 min 39 s");
  EXPECT_EQ(readable_duration(59.97), "1 min 00 s");
  EXPECT_EQ(readable_duration(7500), "2 h 05 min");
  EXPECT_EQ(readable_memory(277.4), "277 MB");
  EXPECT_EQ(readable_memory(2795.5), "2.73 GB");
  EXPECT_EQ(readable_count(362272), "362,272");
  EXPECT_EQ(readable_count(999), "999");
  EXPECT_EQ(readable_count(1000000), "1,000,000");
  EXPECT_EQ(readable_percent(0.421), "42.1 %");
  EXPECT_EQ(readable_percent(0.9997), "99.97 %");  // not rounded up to 100 %
  EXPECT_EQ(readable_percent(1.0), "100.0 %");
  EXPECT_EQ(readable_percent(0.0004), "0.04 %");
}

}  // namespace
}  // namespace s2m
