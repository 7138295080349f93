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
  p.transform = Eigen::Translation3d(0.1, -0.2, 1.0 / 3.0) *
                Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized());
  p.fitness = 0.8123456789012345;
  p.inlier_rmse = 3.1e-4;
  p.inliers = 12345;
  p.overlap = 0.61;
  p.ambiguity = 0.4123456789;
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
  EXPECT_EQ(a.ambiguity, e.ambiguity);
  EXPECT_EQ(back.pairs[1].ambiguity, 0.0);  // not written when there is no runner-up
  EXPECT_EQ(a.termination, e.termination);
  EXPECT_FALSE(back.pairs[1].accepted);
  EXPECT_EQ(back.pairs[1].reason, rejected.reason);
  EXPECT_FALSE(back.pairs[1].has_information);
  // Writing what was read gives the same bytes.
  write_pairs(dir + "/again.yaml", back);
  EXPECT_EQ(read_text_file(dir + "/again.yaml"), read_text_file(dir + "/pairs.yaml"));
}

TEST(Pairs, ConstraintRoundTripsAndOldFilesStillRead) {
  const std::string dir = test::scratch_dir("PairsConstraint");
  PairsFile f;
  f.stage = "pairwise_icp";
  PairResult p = sample_pair();
  p.has_plane_information = true;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) p.plane_information(r, c) = (r == c ? 3.0 : 0.1) / (r + c + 1);
  PairConstraint& k = p.constraint;
  k.assessed = true;
  k.degenerate = true;
  k.translation_ratio = 1.0 / 3e4;
  k.rotation_ratio = 0.25;
  k.translation_weakest = Eigen::Vector3d(0.6, 0.8, 0);
  k.rotation_weakest = Eigen::Vector3d(0, 0, 1);
  k.centre = Eigen::Vector3d(1.5, -2.25, 1.0 / 7);
  WeakDirection w;
  w.kind = "translation";
  w.direction = k.translation_weakest;
  w.ratio = k.translation_ratio;
  w.motion << 0, 0, 1e-9, 0.6, 0.8, 0;
  k.weak.push_back(w);
  f.pairs.push_back(p);
  write_pairs(dir + "/pairs.yaml", f);
  const PairResult a = read_pairs(dir + "/pairs.yaml").pairs.at(0);
  EXPECT_TRUE(a.has_plane_information);
  EXPECT_EQ(a.plane_information, p.plane_information);
  EXPECT_TRUE(a.constraint.assessed);
  EXPECT_TRUE(a.constraint.degenerate);
  EXPECT_EQ(a.constraint.translation_ratio, k.translation_ratio);
  EXPECT_EQ(a.constraint.rotation_ratio, k.rotation_ratio);
  EXPECT_EQ(a.constraint.translation_weakest, k.translation_weakest);
  EXPECT_EQ(a.constraint.rotation_weakest, k.rotation_weakest);
  EXPECT_EQ(a.constraint.centre, k.centre);
  ASSERT_EQ(a.constraint.weak.size(), 1u);
  EXPECT_EQ(a.constraint.weak[0].kind, "translation");
  EXPECT_EQ(a.constraint.weak[0].direction, w.direction);
  EXPECT_EQ(a.constraint.weak[0].ratio, w.ratio);
  EXPECT_EQ(a.constraint.weak[0].motion, w.motion);
  // A file from before the degeneracy test (no plane_information, constraint, degenerate) reads
  // as unassessed.
  atomic_write_text(dir + "/old.yaml",
                    "stage: pairwise_icp\npairs:\n  - source: a\n    target: b\n    accepted: true\n"
                    "    transform: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n");
  const PairResult old = read_pairs(dir + "/old.yaml").pairs.at(0);
  EXPECT_FALSE(old.has_plane_information);
  EXPECT_FALSE(old.constraint.assessed);
  EXPECT_FALSE(old.constraint.degenerate);
  // A bad weak-direction kind is refused with the file named.
  std::string text = read_text_file(dir + "/pairs.yaml");
  text.replace(text.find("kind: translation"), 17, "kind: sideways");
  atomic_write_text(dir + "/bad.yaml", text);
  try {
    read_pairs(dir + "/bad.yaml");
    FAIL() << "accepted a bad kind";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos) << e.what();
  }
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
  atomic_write_text(dir + "/b.yaml",
                    "pairs:\n  - {source: a, target: b, accepted: true, transform: [[1, 0, 0]]}\n");
  try {
    read_pairs(dir + "/b.yaml");
    FAIL() << "no error";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("b.yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("pair 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_pairs(dir + "/missing.yaml"), IoError);
}

// Found by fuzzing: a top-level value of the wrong type escaped as a yaml-cpp exception instead of
// an IoError naming the file and line.
TEST(Pairs, WrongTypeOfTopLevelValueIsAnIoError) {
  const std::string dir = test::scratch_dir("PairsTopLevelTypes");
  atomic_write_text(dir + "/r.yaml", "stage: x\nresolution: 0.+01\npairs: []\n");
  try {
    read_pairs(dir + "/r.yaml");
    FAIL() << "no error";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("r.yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("resolution"), std::string::npos) << e.what();
    EXPECT_EQ(e.line(), 2);
  }
  atomic_write_text(dir + "/s.yaml", "stage: [a, b]\npairs: []\n");
  EXPECT_THROW(read_pairs(dir + "/s.yaml"), IoError);
}

}  // namespace
}  // namespace s2m
