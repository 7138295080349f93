// Tests of descriptor matching: nearest neighbours, mutual filter, ratio test.
#include "stages/initial_alignment/matching.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <utility>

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

// Histogram-like descriptors: three 11-bin histograms, each summing to 100, drawn around a few
// shared shapes (so many are near each other, as FPFH of flat and of repeated surface are).
std::vector<FpfhDescriptor> histograms(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<FpfhDescriptor> shapes(8);
  for (auto& s : shapes)
    for (float& v : s) v = u(rng);
  std::vector<FpfhDescriptor> out(n);
  for (auto& d : out) {
    const FpfhDescriptor& s = shapes[rng() % shapes.size()];
    for (int a = 0; a < 3; ++a) {
      float sum = 0;
      for (int b = 0; b < kFpfhBins; ++b) sum += d[a * kFpfhBins + b] = s[a * kFpfhBins + b] + 0.2f * u(rng);
      for (int b = 0; b < kFpfhBins; ++b) d[a * kFpfhBins + b] *= 100.0f / sum;
    }
  }
  return out;
}

// The nearest descriptor by brute force: smallest squared distance, then lowest index.
int brute_nearest(const FpfhDescriptor& q, const std::vector<FpfhDescriptor>& data) {
  std::pair<float, int> best{INFINITY, -1};
  for (size_t j = 0; j < data.size(); ++j) {
    float d2 = 0;
    for (int b = 0; b < kFpfhDims; ++b) d2 += (q[b] - data[j][b]) * (q[b] - data[j][b]);
    best = std::min(best, std::make_pair(d2, static_cast<int>(j)));
  }
  return best.second;
}

// The index searches in rotated coordinates; the matches must be those of the plain exact search.
TEST(MatchFeatures, EqualsBruteForceMutualNearestNeighbours) {
  // The target: a shuffled, slightly perturbed copy of 1000 source descriptors (the overlap), near
  // twins of 200 of them, and 300 others.
  const std::vector<FpfhDescriptor> source = histograms(1500, 1);
  std::vector<FpfhDescriptor> target = histograms(300, 2);
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.0f, 0.3f);
  for (int i = 0; i < 1000; ++i) {
    FpfhDescriptor d = source[i];
    for (float& v : d) v += noise(rng);
    target.push_back(d);
    // A near twin for a fifth of them: which of the two is nearer rests on the last digits.
    if (i % 5 == 0) {
      d[i % kFpfhDims] += 2e-4f;
      target.push_back(d);
    }
  }
  std::shuffle(target.begin(), target.end(), rng);
  std::vector<std::pair<int, int>> expected;
  for (size_t i = 0; i < source.size(); ++i) {
    const int j = brute_nearest(source[i], target);
    if (brute_nearest(target[j], source) == static_cast<int>(i))
      expected.emplace_back(static_cast<int>(i), j);
  }
  ASSERT_GT(expected.size(), 300u);
  for (const int threads : {1, 2}) {
    const auto m = match_features(source, target, MatchOptions{true, 1.0}, threads);
    std::vector<std::pair<int, int>> got;
    for (const Correspondence& c : m) got.emplace_back(c.source, c.target);
    EXPECT_EQ(got, expected) << threads << " thread(s)";
  }
}

// One index per scan serves every pair: matching through prebuilt indices equals building them.
TEST(MatchFeatures, PrebuiltIndicesGiveTheSameMatches) {
  const std::vector<FpfhDescriptor> a = histograms(800, 3);
  const std::vector<FpfhDescriptor> b = histograms(900, 4);
  const DescriptorIndex ia(a), ib(b);
  EXPECT_EQ(ia.size(), a.size());
  const auto direct = match_features(a, b, MatchOptions{true, 1.0}, 1);
  const auto indexed = match_features(ia, ib, MatchOptions{true, 1.0}, 1);
  ASSERT_EQ(direct.size(), indexed.size());
  for (size_t i = 0; i < direct.size(); ++i) {
    EXPECT_EQ(direct[i].source, indexed[i].source);
    EXPECT_EQ(direct[i].target, indexed[i].target);
  }
}


// The bounded search: the nearest descriptor when it lies within the bound, -1 when it does not.
TEST(DescriptorIndex, NearestWithinMatchesBruteForce) {
  const std::vector<FpfhDescriptor> data = histograms(700, 6);
  const std::vector<FpfhDescriptor> queries = histograms(300, 7);
  const DescriptorIndex index(data);
  std::vector<float> bounds;
  std::vector<int> expected;
  for (size_t q = 0; q < queries.size(); ++q) {
    const int j = brute_nearest(queries[q], data);
    float d2 = 0;
    for (int b = 0; b < kFpfhDims; ++b) d2 += (queries[q][b] - data[j][b]) * (queries[q][b] - data[j][b]);
    // Alternately just above (by more than the summation order can move it) and clearly below the
    // nearest distance.
    const bool reach = q % 2 == 0;
    bounds.push_back(reach ? d2 * (1 + 1e-5f) : 0.9f * d2);
    expected.push_back(reach ? j : -1);
  }
  std::vector<int> got;
  index.nearest_within(queries, bounds, 2, &got);
  EXPECT_EQ(got, expected);
}

}  // namespace
}  // namespace s2m::align
