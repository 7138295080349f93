// Tests of the stage-level pair choice: with prior poses (prior_candidate_pairs) a sequence's
// temporal neighbours always, loop closures where the priors make scans overlap, nothing else;
// without them (candidate_pairs) the scans whose descriptors match.
#include "stages/initial_alignment/initial_alignment_stage.h"

#include <gtest/gtest.h>

#include <memory>
#include <random>

namespace s2m::align {
namespace {

// A 3 x 1 m floor patch sampled every 5 cm, in its own frame (x along the strip).
std::vector<Eigen::Vector3f> patch() {
  std::vector<Eigen::Vector3f> p;
  for (int i = 0; i <= 60; ++i)
    for (int j = 0; j <= 20; ++j) p.emplace_back(0.05f * i, 0.05f * j, 0.0f);
  return p;
}

TEST(PriorCandidatePairs, TemporalNeighboursAndLoopClosuresOnly) {
  // Scans 0..4 step 2 m along x (consecutive ones share 1 m), scan 5 back at x = 0.5: it closes
  // the loop with scans 0 (2.5 m shared) and 1 (1.5 m), and follows scan 4 (8 m away) in time.
  const std::vector<double> x = {0, 2, 4, 6, 8, 0.5};
  const size_t n = x.size();
  std::vector<std::string> names;
  std::vector<ScanFeatures> features(n);
  std::vector<std::vector<Eigen::Vector3f>> points(n);
  std::vector<std::unique_ptr<KdTree>> trees;
  std::vector<std::optional<Eigen::Isometry3d>> poses;
  for (size_t i = 0; i < n; ++i) {
    names.push_back("scan" + std::to_string(i));
    points[i] = patch();
    features[i].keypoints = points[i];
    trees.push_back(std::make_unique<KdTree>(points[i]));
    poses.emplace_back(Eigen::Isometry3d(Eigen::Translation3d(x[i], 0, 0)));
  }
  AlignOptions options;  // prior 4 x 5 cm + 2 degrees x ~1.6 m: about 0.26 m of slack
  const double resolution = 0.05;
  const auto pairs = prior_candidate_pairs(names, features, trees, poses, options, resolution, 2);
  const std::vector<std::pair<int, int>> expected = {{1, 0}, {5, 0}, {2, 1}, {5, 1}, {3, 2}, {4, 3}, {5, 4}};
  EXPECT_EQ(pairs, expected);

  // The options' own pairs are added and excluded ones removed, as without priors.
  options.pairs = {{"scan4", "scan0"}};
  options.exclude_pairs = {{"scan1", "scan5"}};
  const auto edited = prior_candidate_pairs(names, features, trees, poses, options, resolution, 2);
  const std::vector<std::pair<int, int>> expected_edited = {{1, 0}, {4, 0}, {5, 0}, {2, 1}, {3, 2}, {4, 3}, {5, 4}};
  EXPECT_EQ(edited, expected_edited);
}

TEST(PriorCandidatePairs, ScansWithoutAPriorArePairedByTheFeatureRule) {
  // Three scans, the last without a prior: its pairs come from candidate_pairs (every pair with
  // few scans).
  std::vector<std::string> names = {"a", "b", "c"};
  std::vector<ScanFeatures> features(3);
  std::vector<std::vector<Eigen::Vector3f>> points(3, patch());
  std::vector<std::unique_ptr<KdTree>> trees;
  for (size_t i = 0; i < 3; ++i) {
    features[i].keypoints = points[i];
    trees.push_back(std::make_unique<KdTree>(points[i]));
  }
  std::vector<std::optional<Eigen::Isometry3d>> poses = {
      Eigen::Isometry3d(Eigen::Translation3d(0, 0, 0)), Eigen::Isometry3d(Eigen::Translation3d(0, 0, 0)),
      std::nullopt};
  const auto pairs = prior_candidate_pairs(names, features, trees, poses, AlignOptions{}, 0.05, 1);
  const std::vector<std::pair<int, int>> expected = {{1, 0}, {2, 0}, {2, 1}};
  EXPECT_EQ(pairs, expected);
  // Scans 0 and 1 follow each other in the order: tried even when the priors keep them 5 m apart.
  poses[1] = Eigen::Isometry3d(Eigen::Translation3d(0, 0, 5));
  EXPECT_EQ(prior_candidate_pairs(names, features, trees, poses, AlignOptions{}, 0.05, 1), expected);
}

// `groups` pairs of scans: the two scans of a group see the same surface (the same 40 random
// histograms, each with its own small noise), different groups see nothing in common.
std::vector<ScanFeatures> twin_scans(int groups) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> bin(0.0f, 100.0f);
  std::normal_distribution<float> noise(0.0f, 0.5f);
  std::vector<ScanFeatures> features;
  for (int g = 0; g < groups; ++g) {
    std::vector<FpfhDescriptor> surface(40);
    for (auto& d : surface)
      for (float& v : d) v = bin(rng);
    for (int twin = 0; twin < 2; ++twin) {
      std::vector<FpfhDescriptor> seen = surface;
      for (auto& d : seen)
        for (float& v : d) v += noise(rng);
      ScanFeatures f;
      f.descriptors = std::make_shared<const DescriptorIndex>(std::move(seen));
      features.push_back(std::move(f));
    }
  }
  return features;
}

TEST(CandidatePairs, RetrievalPairsTheScansThatShareSurfaceHoweverManyOthersThereAre) {
  AlignOptions options;
  options.all_pairs_up_to = 2;
  options.neighbors_per_scan = 1;
  options.sequence_neighbors = 0;
  for (int groups : {3, 40}) {
    const std::vector<ScanFeatures> features = twin_scans(groups);
    std::vector<std::string> names;
    for (size_t i = 0; i < features.size(); ++i) names.push_back("scan" + std::to_string(i));
    std::vector<std::pair<int, int>> expected;
    for (int g = 0; g < groups; ++g) expected.emplace_back(2 * g + 1, 2 * g);
    const auto pairs = candidate_pairs(names, features, options, 2);
    EXPECT_EQ(pairs, expected) << groups << " groups";
    EXPECT_EQ(candidate_pairs(names, features, options, 1), pairs) << groups << " groups, one thread";
  }
}

// Each scan is also paired with the next sequence_neighbors scans in order, whatever the
// descriptors say.
TEST(CandidatePairs, SequenceNeighboursAddTheFollowingScans) {
  AlignOptions options;
  options.all_pairs_up_to = 2;
  options.neighbors_per_scan = 1;
  options.sequence_neighbors = 1;
  const std::vector<ScanFeatures> features = twin_scans(5);  // twins (1, 0), (3, 2), ...
  std::vector<std::string> names;
  for (size_t i = 0; i < features.size(); ++i) names.push_back("scan" + std::to_string(i));
  std::vector<std::pair<int, int>> expected;
  for (int i = 0; i + 1 < 10; ++i) expected.emplace_back(i + 1, i);
  EXPECT_EQ(candidate_pairs(names, features, options, 2), expected);
}

}  // namespace
}  // namespace s2m::align
