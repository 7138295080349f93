// Tests of descriptor matching: nearest neighbours, mutual filter, ratio test.
#include "stages/initial_alignment/matching.h"

#include <gtest/gtest.h>

namespace s2m::align {
namespace {

FpfhDescriptor unit(int bin, float value = 100.0f) {
  FpfhDescriptor d{};
  d[bin] = value;
  return d;
}

TEST(MatchFeatures, RecoversAPermutation) {
  std::vector<FpfhDescriptor> source, target(5);
  for (int i = 0; i < 5; ++i) source.push_back(unit(i * 6));
  const int perm[5] = {3, 0, 4, 1, 2};  // target[perm[i]] ~ source[i]
  for (int i = 0; i < 5; ++i) {
    target[perm[i]] = source[i];
    target[perm[i]][32] = 1.0f;  // a little noise
  }
  const auto m = match_features(source, target, MatchOptions{true, 1.0}, 1);
  ASSERT_EQ(m.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(m[i].source, i);
    EXPECT_EQ(m[i].target, perm[i]);
    EXPECT_NEAR(m[i].distance, 1.0f, 1e-5);
  }
}

TEST(MatchFeatures, MutualFilterDropsOneSidedMatches) {
  // Source 0 and 1 both have target 0 as nearest; target 0's nearest is source 0.
  const std::vector<FpfhDescriptor> source = {unit(0, 100), unit(0, 80)};
  const std::vector<FpfhDescriptor> target = {unit(0, 101), unit(5, 100)};
  const auto all = match_features(source, target, MatchOptions{false, 1.0}, 1);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[1].target, 0);
  const auto mutual = match_features(source, target, MatchOptions{true, 1.0}, 2);
  ASSERT_EQ(mutual.size(), 1u);
  EXPECT_EQ(mutual[0].source, 0);
  EXPECT_EQ(mutual[0].target, 0);
}

TEST(MatchFeatures, RatioTestDropsAmbiguousMatches) {
  // Source 0 sits halfway between two targets (ratio 1); source 1 is close to target 2 only.
  FpfhDescriptor mid{};
  mid[0] = 50;
  mid[1] = 50;
  const std::vector<FpfhDescriptor> source = {mid, unit(10)};
  const std::vector<FpfhDescriptor> target = {unit(0), unit(1), unit(10, 99)};
  const auto m = match_features(source, target, MatchOptions{false, 0.8}, 1);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].source, 1);
  EXPECT_EQ(m[0].target, 2);
}

}  // namespace
}  // namespace s2m::align
