// Medians and the MAD-to-sigma factor the stages use for robust noise estimates. Two median
// definitions exist on purpose: each caller keeps the one its thresholds were tuned with.
#pragma once

#include <vector>

namespace s2m {

// 1.4826 x median |r| estimates the standard deviation of Gaussian residuals.
inline constexpr double kMadToSigma = 1.4826;

// The element at index size/2 of the sorted values (the upper of the two middles for an even
// count); reorders `values` (nth_element). 0 when empty.
double upper_median(std::vector<double>& values);

// The median: the middle value, or the mean of the two middle values for an even count. 0 when
// empty.
double median(std::vector<double> values);

}  // namespace s2m
