// The two median definitions: upper_median takes the element at size/2, median averages the two
// middles of an even count; both give 0 for no values.
#include "pipeline/core/robust_stats.h"

#include <gtest/gtest.h>

#include <vector>

namespace s2m {
namespace {

TEST(RobustStats, UpperMedianTakesTheElementAtHalfTheSize) {
  std::vector<double> odd{5, 1, 3};
  EXPECT_EQ(upper_median(odd), 3.0);
  std::vector<double> even{4, 1, 3, 2};
  EXPECT_EQ(upper_median(even), 3.0);
  std::vector<double> none;
  EXPECT_EQ(upper_median(none), 0.0);
}

TEST(RobustStats, MedianAveragesTheTwoMiddles) {
  EXPECT_EQ(median({5, 1, 3}), 3.0);
  EXPECT_EQ(median({4, 1, 3, 2}), 2.5);
  EXPECT_EQ(median({}), 0.0);
}

}  // namespace
}  // namespace s2m
