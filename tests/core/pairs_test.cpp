// Pair-result files round-trip exactly, and malformed ones are refused with the file named.
#include "pipeline/core/pairs.h"

#include <gtest/gtest.h>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

PairResult sample_pair() {
  PairResult p;
  p.source = "bun045";
  p.target = "bun000";
  p.accepted = true;
  p.method = "fpfh+icp";
  p.transform = Eigen::Translation3d(0.1, -0.2, 1.0 / 3.0) * Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized());
  p.fitness = 0.8123456789012345;
  p.inlier_rmse = 3.1e-4;
  p.inliers = 12345;
  p.overlap = 0.61;
  p.iterations = 17;
  p.converged = true;
  p.termination = "transformation_epsilon";
  p.has_information = true;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) p.information(r, c) = (r + 1) * (c + 1) / 7.0;
  p.error_trace = {1e-3, 5e-4, 3.1e-4};
  return p;
}

TEST(Pairs, RoundTripIsExact) {
  const std::string dir = test::scratch_dir("PairsRoundTrip");
  PairsFile f;
  f.stage = "pairwise_icp";
  f.resolution = 0.000533598200703428;
  f.pairs.push_back(sample_pair());
  PairResult rejected;
  rejected.source = "chin";
  rejected.target = "top3";
  rejected.reason = "overlap 3.0 % < min_overlap 10.0 %";
  f.pairs.push_back(rejected);
  write_pairs(dir + "/pairs.yaml", f);
  const PairsFile back = read_pairs(dir + "/pairs.yaml");
  ASSERT_EQ(back.pairs.size(), 2u);
  EXPECT_EQ(back.stage, "pairwise_icp");
  EXPECT_EQ(back.resolution, f.resolution);
  const PairResult& a = back.pairs[0];
  const PairResult& e = f.pairs[0];
  EXPECT_EQ(a.source, e.source);
  EXPECT_EQ(a.target, e.target);
  EXPECT_TRUE(a.accepted);
  EXPECT_EQ(a.transform.matrix(), e.transform.matrix());  // exact, not approximate
  EXPECT_EQ(a.fitness, e.fitness);
  EXPECT_EQ(a.inliers, e.inliers);
  EXPECT_EQ(a.information, e.information);
  EXPECT_EQ(a.error_trace, e.error_trace);
  EXPECT_EQ(a.termination, e.termination);
  EXPECT_FALSE(back.pairs[1].accepted);
  EXPECT_EQ(back.pairs[1].reason, rejected.reason);
  EXPECT_FALSE(back.pairs[1].has_information);
  // Writing what was read gives the same bytes.
  write_pairs(dir + "/again.yaml", back);
  EXPECT_EQ(read_text_file(dir + "/again.yaml"), read_text_file(dir + "/pairs.yaml"));
}

TEST(Pairs, ExportedFormatHasTheDocumentedKeys) {
  PairsFile f;
  f.pairs.push_back(sample_pair());
  const YAML::Node n = YAML::Load(pairs_to_yaml(f));
  const YAML::Node p = n["pairs"][0];
  for (const char* key : {"source", "target", "accepted", "transform", "fitness", "inlier_rmse"}) {
    EXPECT_TRUE(p[key]) << key;
  }
  ASSERT_EQ(p["transform"].size(), 4u);
  EXPECT_EQ(p["transform"][3][3].as<double>(), 1.0);
  EXPECT_DOUBLE_EQ(p["transform"][0][3].as<double>(), 0.1);
}

TEST(Pairs, MalformedFilesNameTheFile) {
  const std::string dir = test::scratch_dir("PairsMalformed");
  atomic_write_text(dir + "/a.yaml", "stage: x\n");
  EXPECT_THROW(read_pairs(dir + "/a.yaml"), IoError);
  atomic_write_text(dir + "/b.yaml", "pairs:\n  - {source: a, target: b, accepted: true, transform: [[1, 0, 0]]}\n");
  try {
    read_pairs(dir + "/b.yaml");
    FAIL() << "no error";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("b.yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("pair 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_pairs(dir + "/missing.yaml"), IoError);
}

}  // namespace
}  // namespace s2m
