// Tests of project loading (config/project.h): every issue located at the right line and column,
// the scan list forms, paths and ${VAR}, poses, stage sections, the init template and the docs.
#include "config/project.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "pipeline/core/errors.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

namespace fs = std::filesystem;

enum class Mode { kFast, kAccurate };

struct TestOptions {
  int iterations = 30;
  Length radius = Length::Auto(2.0);
  Length step = Length::Absolute(0.01);
  Mode mode = Mode::kFast;
};

struct OtherOptions {
  bool enabled = true;
  double weight = 1.5;
  std::string label;  // empty by default: the template must quote it
  Eigen::Vector3d up{0.0, 0.0, 1.0};
};

const Schema<TestOptions>& test_schema() {
  static const Schema<TestOptions> schema = [] {
    Schema<TestOptions> s("test", "first stage for tests");
    s.option("iterations", &TestOptions::iterations, "", Range::Closed(1, 100), "iteration cap")
        .option("radius", &TestOptions::radius, Range::Positive(), "search radius")
        .option("step", &TestOptions::step, Range::Positive(), "step length")
        .choice("mode", &TestOptions::mode, {{"fast", Mode::kFast}, {"accurate", Mode::kAccurate}},
                "speed or accuracy");
    return s;
  }();
  return schema;
}

const Schema<OtherOptions>& other_schema() {
  static const Schema<OtherOptions> schema = [] {
    Schema<OtherOptions> s("other", "second stage for tests");
    s.option("enabled", &OtherOptions::enabled, "switch")
        .option("weight", &OtherOptions::weight, "", Range::AtLeast(0), "a weight")
        .option("label", &OtherOptions::label, "a name")
        .option("up", &OtherOptions::up, "", "up direction");
    return s;
  }();
  return schema;
}

const std::vector<const SectionSchema*>& schemas() {
  static const std::vector<const SectionSchema*> list = {&test_schema(), &other_schema()};
  return list;
}

std::string write(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

// Dummy scans: load_project only checks that they exist.
void touch(const std::string& dir, const std::vector<std::string>& names) {
  for (const auto& n : names) write(dir + "/" + n, "ply\n");
}

// The formatted issues of a project that must not load.
std::vector<std::string> issues_of(const std::string& path) {
  try {
    load_project(path, schemas());
  } catch (const ConfigError& e) {
    std::vector<std::string> out;
    for (const auto& i : e.issues()) out.push_back(i.format());
    return out;
  }
  return {"loaded without issues"};
}

::testing::AssertionResult has_issue(const std::vector<std::string>& issues, const std::string& expected) {
  for (const auto& i : issues)
    if (i == expected) return ::testing::AssertionSuccess();
  auto r = ::testing::AssertionFailure() << "no issue '" << expected << "' among:";
  for (const auto& i : issues) r << "\n  " << i;
  return r;
}

Eigen::Matrix4d rows(std::initializer_list<double> v) {
  Eigen::Matrix4d m;
  auto it = v.begin();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = *it++;
  return m;
}

TEST(Project, MinimalProjectGetsDefaults) {
  const std::string dir = test::scratch_dir("config_minimal");
  touch(dir, {"bun000.ply", "b.xyz"});
  const std::string file = write(dir + "/p.yaml", "name: demo\nscans:\n  - bun000.ply\n  - ./sub/../b.xyz\n");
  const Project p = load_project(file, schemas());
  EXPECT_EQ(p.file, file);
  EXPECT_EQ(p.directory, dir);
  EXPECT_EQ(p.name, "demo");
  EXPECT_EQ(p.workspace, dir + "/work");
  EXPECT_EQ(p.units, "m");
  EXPECT_EQ(p.threads, 0);
  EXPECT_EQ(p.seed, 1u);
  ASSERT_EQ(p.scans.size(), 2u);
  EXPECT_EQ(p.scans[0].name, "bun000");
  EXPECT_EQ(p.scans[0].path, dir + "/bun000.ply");
  EXPECT_FALSE(p.scans[0].initial_pose.has_value());
  EXPECT_EQ(p.scans[1].name, "b");
  EXPECT_EQ(p.scans[1].path, dir + "/b.xyz");  // normalised
  EXPECT_EQ(p.scan_index("b"), 1);
  EXPECT_EQ(p.scan_index("c"), -1);
  EXPECT_TRUE(p.initial_poses_file.empty());
  EXPECT_TRUE(p.stage_section("test").IsNull());
}

TEST(Project, ModelMustBeAnExistingMeshFile) {
  const std::string dir = test::scratch_dir("config_model");
  touch(dir, {"a.ply", "cad.stl"});
  write(dir + "/poses.conf", "bmesh a.ply 0 0 0 0 0 0 1\n");
  const Project p =
      load_project(write(dir + "/ok.yaml", "name: m\nscans: [a.ply]\nmodel: cad.stl\n"), schemas());
  EXPECT_EQ(p.model_file, dir + "/cad.stl");
  EXPECT_TRUE(
      has_issue(issues_of(write(dir + "/missing.yaml", "name: m\nscans: [a.ply]\nmodel: nosuch.ply\n")),
                dir + "/missing.yaml:3:8: model mesh not found: " + dir + "/nosuch.ply"));
  EXPECT_TRUE(has_issue(
      issues_of(write(dir + "/conf.yaml", "name: m\nscans: [a.ply]\nmodel: poses.conf\n")),
      dir + "/conf.yaml:3:8: model: '" + dir + "/poses.conf' is not a mesh file (.ply, .obj, .off, .stl)"));
}

TEST(Project, TopLevelKeysAreRead) {
  const std::string dir = test::scratch_dir("config_top");
  touch(dir, {"a.ply"});
  write(dir + "/gt.conf", "bmesh a.ply 0 0 0 0 0 0 1\n");
  write(dir + "/ref.ply", "ply\n");
  const std::string file = write(dir + "/proj/p.yaml",
                                 "name: demo\nworkspace: ../out//ws\nunits: mm\nthreads: 3\nseed: 42\n"
                                 "scans: [../a.ply]\nground_truth: ../gt.conf\nreference_mesh: " +
                                     dir + "/ref.ply\nstages:\n  test:\n    iterations: 12\n");
  const Project p = load_project(file, schemas());
  EXPECT_EQ(p.directory, dir + "/proj");
  EXPECT_EQ(p.workspace, dir + "/out/ws");
  EXPECT_EQ(p.units, "mm");
  EXPECT_EQ(p.threads, 3);
  EXPECT_EQ(p.seed, 42u);
  EXPECT_EQ(p.ground_truth_file, dir + "/gt.conf");
  EXPECT_EQ(p.reference_mesh_file, dir + "/ref.ply");
  EXPECT_EQ(test_schema().decode_or_throw(p.stage_section("test"), p.file).iterations, 12);
  EXPECT_TRUE(p.stage_section("other").IsNull());
}

TEST(Project, CoordinateOffsetIsAVectorOrAuto) {
  const std::string dir = test::scratch_dir("config_offset");
  touch(dir, {"a.ply"});
  const Project none = load_project(write(dir + "/none.yaml", "name: d\nscans: [a.ply]\n"), schemas());
  EXPECT_FALSE(none.coordinate_offset.given);
  EXPECT_EQ(none.coordinate_offset.text(), "none");
  const Project fixed = load_project(
      write(dir + "/fixed.yaml", "name: d\ncoordinate_offset: [558300, 5210000.5, -2]\nscans: [a.ply]\n"),
      schemas());
  EXPECT_TRUE(fixed.coordinate_offset.given);
  EXPECT_FALSE(fixed.coordinate_offset.automatic);
  EXPECT_EQ(fixed.coordinate_offset.value, Eigen::Vector3d(558300, 5210000.5, -2));
  EXPECT_EQ(fixed.coordinate_offset.text(), "[558300, 5210000.5, -2]");
  const Project automatic = load_project(
      write(dir + "/auto.yaml", "name: d\ncoordinate_offset: auto\nscans: [a.ply]\n"), schemas());
  EXPECT_TRUE(automatic.coordinate_offset.automatic);
  EXPECT_EQ(automatic.coordinate_offset.text(), "auto");

  const std::string bad = write(dir + "/bad.yaml", "name: d\ncoordinate_offset: [1, 2]\nscans: [a.ply]\n");
  EXPECT_TRUE(has_issue(
      issues_of(bad),
      bad + ":2:20: coordinate_offset: expected [x, y, z] (3 numbers) or auto, got a list of 2 items"));
  const std::string word = write(dir + "/word.yaml", "name: d\ncoordinate_offset: utm\nscans: [a.ply]\n");
  EXPECT_TRUE(has_issue(
      issues_of(word), word + ":2:20: coordinate_offset: expected [x, y, z] (3 numbers) or auto, got 'utm'"));
}

TEST(Project, MisspelledOptionAndNegativeLengthBothReportedAtLineAndColumn) {
  const std::string dir = test::scratch_dir("config_two_issues");
  touch(dir, {"a.ply"});
  const std::string file = write(dir + "/p.yaml",
                                 "name: demo\n"          // 1
                                 "scans:\n"              // 2
                                 "  - a.ply\n"           // 3
                                 "stages:\n"             // 4
                                 "  test:\n"             // 5
                                 "    iteratons: 5\n"    // 6: key at column 5
                                 "    radius: -0.1\n");  // 7: value at column 5 + len("radius: ") = 13
  const auto issues = issues_of(file);
  ASSERT_EQ(issues.size(), 2u) << issues[0];
  EXPECT_EQ(issues[0], file + ":6:5: unknown option 'iteratons' in stages.test (did you mean 'iterations'?)");
  EXPECT_EQ(issues[1], file + ":7:13: stages.test.radius: must be > 0, got -0.1");
}

TEST(Project, WrongTypesAndOutOfRangeValues) {
  const std::string dir = test::scratch_dir("config_types");
  touch(dir, {"a.ply"});
  const std::string file = write(dir + "/p.yaml",
                                 "name: [demo]\n"          // 1: value at column 7
                                 "threads: many\n"         // 2: column 10
                                 "seed: -1\n"              // 3: column 7
                                 "scans: [a.ply]\n"        // 4
                                 "stages:\n"               // 5
                                 "  test:\n"               // 6
                                 "    iterations: 1000\n"  // 7: column 17
                                 "    mode: [fast]\n"      // 8: column 11
                                 "  other:\n"              // 9
                                 "    weight: heavy\n"     // 10: column 13
                                 "    up: [0, 1]\n");      // 11: column 9
  const auto issues = issues_of(file);
  EXPECT_EQ(issues.size(), 7u);
  EXPECT_TRUE(has_issue(issues, file + ":1:7: name: expected a non-empty string, got a list"));
  EXPECT_TRUE(has_issue(issues, file + ":2:10: threads: expected an integer, got 'many'"));
  EXPECT_TRUE(has_issue(issues, file + ":3:7: seed: must be >= 0, got -1"));
  EXPECT_TRUE(has_issue(issues, file + ":7:17: stages.test.iterations: must be [1, 100], got 1000"));
  EXPECT_TRUE(
      has_issue(issues, file + ":8:11: stages.test.mode: expected one of fast | accurate, got a list"));
  EXPECT_TRUE(has_issue(issues, file + ":10:13: stages.other.weight: expected a number, got 'heavy'"));
  EXPECT_TRUE(has_issue(issues, file + ":11:9: stages.other.up: expected a list of 3 numbers, got a list"));
}

TEST(Project, UnknownStageAndUnknownTopLevelKeySuggestNames) {
  const std::string dir = test::scratch_dir("config_unknown");
  touch(dir, {"a.ply"});
  const std::string file = write(dir + "/p.yaml",
                                 "name: demo\n"
                                 "scan:\n"  // 2: misspelled, so 'scans' is missing
                                 "  - a.ply\n"
                                 "stages:\n"
                                 "  tset:\n"  // 5, column 3
                                 "    iterations: 3\n"
                                 "  other: {}\n"
                                 "  colour: {}\n");  // 8: nothing close
  const auto issues = issues_of(file);
  ASSERT_EQ(issues.size(), 4u);
  // Unlocated issues come first, then in file order.
  EXPECT_EQ(issues[0], file + ": missing required key 'scans'");
  EXPECT_EQ(issues[1], file + ":2:1: unknown key 'scan' in the project file (did you mean 'scans'?)");
  EXPECT_EQ(issues[2], file + ":5:3: unknown stage 'tset' in stages (did you mean 'test'?)");
  EXPECT_EQ(issues[3], file + ":8:3: unknown stage 'colour' in stages");
}

TEST(Project, ThreadCountHasAnUpperBound) {
  const std::string dir = test::scratch_dir("config_threads");
  touch(dir, {"a.ply"});
  const std::string file = write(dir + "/p.yaml", "name: demo\nthreads: 100000\nscans: [a.ply]\n");
  EXPECT_EQ(issues_of(file),
            (std::vector<std::string>{file + ":2:10: threads: must be at most 65536, got 100000"}));
}

TEST(Project, MissingScanFileIsNamed) {
  const std::string dir = test::scratch_dir("config_missing_scan");
  touch(dir, {"a.ply"});
  const std::string file = write(dir + "/p.yaml", "name: demo\nscans:\n  - a.ply\n  - scans/missing.ply\n");
  const auto issues = issues_of(file);
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0], file + ":4:5: scan file not found: " + dir + "/scans/missing.ply");
}

TEST(Project, DuplicateScanNamesPointAtTheFirst) {
  const std::string dir = test::scratch_dir("config_duplicates");
  touch(dir, {"a.ply", "sub/a.ply", "b.ply", "c.ply"});
  const std::string file = write(dir + "/p.yaml",
                                 "name: demo\n"
                                 "scans:\n"
                                 "  - a.ply\n"            // 3: name 'a' from the file name
                                 "  - file: sub/a.ply\n"  // 4: file at column 11
                                 "  - file: b.ply\n"
                                 "    name: a\n"  // 6: name at column 11
                                 "  - file: c.ply\n"
                                 "    name: x/y\n");  // 8: not usable as a file name
  const auto issues = issues_of(file);
  ASSERT_EQ(issues.size(), 3u);
  EXPECT_EQ(issues[0], file + ":4:11: duplicate scan name 'a' (also at line 3)");
  EXPECT_EQ(issues[1], file + ":6:11: duplicate scan name 'a' (also at line 3)");
  EXPECT_EQ(issues[2], file + ":8:11: scan name 'x/y' cannot be used as a file name");
}

TEST(Project, ScanEntryProblemsAreAllReported) {
  const std::string dir = test::scratch_dir("config_entries");
  touch(dir, {"a.ply", "notes.txt"});
  const std::string file = write(dir + "/p.yaml",
                                 "name: demo\n"
                                 "scans:\n"
                                 "  - fiel: a.ply\n"  // 3: unknown key; no file
                                 "  - notes.txt\n"    // 4: not a point cloud
                                 "  - [a.ply]\n"      // 5
                                 "  - file: a.ply\n"
                                 "    pose: {rotation: 1}\n");  // 7: key at column 12
  const auto issues = issues_of(file);
  EXPECT_TRUE(has_issue(issues, file + ":3:5: unknown key 'fiel' in scans[0] (did you mean 'file'?)"));
  EXPECT_TRUE(has_issue(issues, file + ":3:5: scans[0]: missing 'file'"));
  EXPECT_TRUE(has_issue(
      issues,
      file +
          ":4:5: not a point cloud file (expected .ply, .xyz, .pcd, .bin, .las, .ptx, .pts, .obj or .stl): " +
          dir + "/notes.txt"));
  EXPECT_TRUE(
      has_issue(issues, file + ":5:5: scans[2]: expected a file path or {file, name, pose}, got a list"));
  EXPECT_TRUE(has_issue(issues, file + ":7:12: unknown key 'rotation' in scans[3].pose"));
  EXPECT_EQ(issues.size(), 5u);
}

// The default glob takes every point format but not meshes, which a folder may hold as references;
// a mesh named in a glob or listed is a scan like any other.
TEST(Project, DefaultGlobTakesPointFormatsNotMeshes) {
  const std::string dir = test::scratch_dir("config_glob_formats");
  touch(dir, {"scans/a.bin", "scans/b.las", "scans/c.ptx", "scans/d.pts", "scans/e.PCD", "scans/ref.obj",
              "scans/ref2.stl", "scans/f.laz"});
  auto names = [&](const std::string& scans_yaml) {
    const std::string file = write(dir + "/p.yaml", "name: demo\nscans:\n" + scans_yaml);
    std::vector<std::string> out;
    for (const auto& s : load_project(file, schemas()).scans) out.push_back(s.name);
    return out;
  };
  using V = std::vector<std::string>;
  EXPECT_EQ(names("  directory: scans\n"), (V{"a", "b", "c", "d", "e"}));
  EXPECT_EQ(names("  directory: scans\n  glob: \"*.obj\"\n"), (V{"ref"}));
  EXPECT_EQ(names("  - scans/ref2.stl\n  - scans/a.bin\n"), (V{"ref2", "a"}));
}

TEST(Project, DirectoryAndGlobAreSortedByName) {
  const std::string dir = test::scratch_dir("config_glob");
  touch(dir, {"scans/s10.ply", "scans/s02.ply", "scans/s01.xyz", "scans/readme.txt", "scans/.hidden.ply"});
  fs::create_directories(dir + "/scans/folder.ply");  // a folder is never a scan
  auto names = [&](const std::string& scans_yaml) {
    const std::string file = write(dir + "/p.yaml", "name: demo\nscans:\n" + scans_yaml);
    std::vector<std::string> out;
    for (const auto& s : load_project(file, schemas()).scans) out.push_back(s.name);
    return out;
  };
  using V = std::vector<std::string>;
  EXPECT_EQ(names("  directory: scans\n  glob: \"*.ply\"\n"), (V{"s02", "s10"}));
  EXPECT_EQ(names("  directory: scans\n"), (V{"s01", "s02", "s10"}));  // every point cloud file
  EXPECT_EQ(names("  directory: scans\n  glob: s?2.*\n"), (V{"s02"}));
  EXPECT_EQ(names("  directory: scans\n  glob: \"*\"\n"), (V{"readme", "s01", "s02", "s10"}));
  EXPECT_EQ(names("  directory: scans\n  glob: \".*\"\n"), (V{".hidden"}));
  EXPECT_EQ(load_project(dir + "/p.yaml", schemas()).scans[0].path, dir + "/scans/.hidden.ply");

  const std::string file =
      write(dir + "/p.yaml", "name: demo\nscans:\n  directory: scans\n  glob: \"*.pcd\"\n");
  EXPECT_EQ(issues_of(file), (V{file + ":4:9: no file in " + dir + "/scans matches '*.pcd'"}));
  write(file, "name: demo\nscans:\n  directory: nowhere\n  globb: x\n");
  EXPECT_EQ(issues_of(file), (V{file + ":3:14: scan directory not found: " + dir + "/nowhere",
                                file + ":4:3: unknown key 'globb' in scans (did you mean 'glob'?)"}));
}

TEST(Project, EnvironmentVariablesInPaths) {
  const std::string dir = test::scratch_dir("config_env");
  touch(dir, {"data/a.ply", "sub/b.ply"});
  ::setenv("S2M_TEST_DATA", (dir + "/data").c_str(), 1);
  ::unsetenv("S2M_TEST_UNSET");
  ::setenv("S2M_TEST_EMPTY", "", 1);
  const std::string file = write(dir + "/p.yaml",
                                 "name: demo\n"
                                 "workspace: ${S2M_TEST_UNSET:-ws}/x\n"
                                 "scans:\n"
                                 "  - ${S2M_TEST_DATA}/a.ply\n"
                                 "  - ${S2M_TEST_EMPTY:-sub}/b.ply\n");
  const Project p = load_project(file, schemas());
  EXPECT_EQ(p.workspace, dir + "/ws/x");
  ASSERT_EQ(p.scans.size(), 2u);
  EXPECT_EQ(p.scans[0].path, dir + "/data/a.ply");
  EXPECT_EQ(p.scans[1].path, dir + "/sub/b.ply");

  write(file, "name: demo\nscans:\n  - ${S2M_TEST_UNSET}/a.ply\n");
  EXPECT_EQ(
      issues_of(file),
      (std::vector<std::string>{file + ":3:5: scans[0]: environment variable 'S2M_TEST_UNSET' is not set "
                                       "(write ${S2M_TEST_UNSET:-default} to give a default)"}));
  ::unsetenv("S2M_TEST_DATA");
  ::unsetenv("S2M_TEST_EMPTY");
}

TEST(ExpandEnv, Forms) {
  ::setenv("S2M_TEST_A", "alpha", 1);
  ::setenv("S2M_TEST_EMPTY", "", 1);
  ::unsetenv("S2M_TEST_UNSET");
  std::string out, missing;
  ASSERT_TRUE(expand_env("/x/${S2M_TEST_A}/y${S2M_TEST_A}", &out, &missing));
  EXPECT_EQ(out, "/x/alpha/yalpha");
  ASSERT_TRUE(expand_env("${S2M_TEST_UNSET:-d/e}/f", &out, &missing));
  EXPECT_EQ(out, "d/e/f");
  ASSERT_TRUE(expand_env("${S2M_TEST_A:-d}", &out, &missing));
  EXPECT_EQ(out, "alpha");
  ASSERT_TRUE(expand_env("${S2M_TEST_EMPTY:-d}|${S2M_TEST_EMPTY}|", &out, &missing));
  EXPECT_EQ(out, "d||");
  ASSERT_TRUE(expand_env("${S2M_TEST_UNSET:-${S2M_TEST_A}-2}", &out, &missing));  // nested default
  EXPECT_EQ(out, "alpha-2");
  ASSERT_TRUE(expand_env("${S2M_TEST_UNSET:-}", &out, &missing));
  EXPECT_EQ(out, "");
  // Not references: kept as written.
  ASSERT_TRUE(expand_env("$HOME/${a b}/${}", &out, &missing));
  EXPECT_EQ(out, "$HOME/${a b}/${}");
  // A '${' that never closes is an error (it would otherwise become part of a folder name).
  missing = "x";
  EXPECT_FALSE(expand_env("work/${S2M_TEST_A", &out, &missing));
  EXPECT_EQ(missing, "");
  EXPECT_FALSE(expand_env("a/${S2M_TEST_UNSET}/b", &out, &missing));
  EXPECT_EQ(missing, "S2M_TEST_UNSET");
  missing.clear();
  EXPECT_FALSE(expand_env("${S2M_TEST_UNSET:-${S2M_TEST_UNSET}}", &out, &missing));
  EXPECT_EQ(missing, "S2M_TEST_UNSET");
  ::unsetenv("S2M_TEST_A");
  ::unsetenv("S2M_TEST_EMPTY");
}

TEST(Project, PoseFormsGiveTheHandComputedMatrix) {
  const std::string dir = test::scratch_dir("config_poses");
  touch(dir, {"a.ply", "b.ply", "c.ply", "d.ply"});
  // 90 degrees about z: R(q) = [0 -1 0; 1 0 0; 0 0 1], and a .conf pose means R(q)^T p + t.
  const std::string file = write(dir + "/p.yaml",
                                 "name: demo\n"
                                 "scans:\n"
                                 "  - file: a.ply\n"
                                 "    pose:\n"
                                 "      translation: [1, 2, 3]\n"
                                 "      quaternion: [0, 0, 0.7071067811865476, 0.7071067811865476]\n"
                                 "  - file: b.ply\n"
                                 "    pose: {matrix: [0, 1, 0, 1,  -1, 0, 0, 2,  0, 0, 1, 3,  0, 0, 0, 1]}\n"
                                 "  - file: c.ply\n"
                                 "    pose: {translation: [0.5, 0, 0]}\n"
                                 "  - file: d.ply\n"
                                 "    pose: {quaternion: [1, 0, 0, 0]}\n");  // 180 degrees about x
  const Project p = load_project(file, schemas());
  ASSERT_EQ(p.scans.size(), 4u);
  const Eigen::Matrix4d expected = rows({0, 1, 0, 1, -1, 0, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1});
  ASSERT_TRUE(p.scans[0].initial_pose && p.scans[1].initial_pose);
  EXPECT_LT((p.scans[0].initial_pose->matrix() - expected).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_EQ(p.scans[1].initial_pose->matrix(), expected);
  EXPECT_LT(((*p.scans[0].initial_pose) * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(1, 1, 3)).norm(), 1e-15);
  EXPECT_EQ(p.scans[2].initial_pose->matrix(), rows({1, 0, 0, 0.5, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}));
  EXPECT_EQ(p.scans[3].initial_pose->matrix(), rows({1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1}));
}

TEST(Project, NonRigidPosesAreRejected) {
  const std::string dir = test::scratch_dir("config_nonrigid");
  touch(dir, {"a.ply", "b.ply", "c.ply", "d.ply", "e.ply"});
  const std::string file =
      write(dir + "/p.yaml",
            "name: demo\n"
            "scans:\n"
            "  - file: a.ply\n"
            "    pose: {matrix: [2, 0, 0, 0,  0, 2, 0, 0,  0, 0, 2, 0,  0, 0, 0, 1]}\n"  // 4:20
            "  - file: b.ply\n"
            "    pose: {matrix: [1, 0, 0, 0,  0, 1, 0, 0,  0, 0, -1, 0,  0, 0, 0, 1]}\n"
            "  - file: c.ply\n"
            "    pose: {matrix: [1, 0, 0, 0,  0, 1, 0, 0,  0, 0, 1, 0,  0, 0, 1, 1]}\n"
            "  - file: d.ply\n"
            "    pose: {matrix: [1, 0, 0], translation: [0, 0, 0]}\n"
            "  - file: e.ply\n"
            "    pose: {quaternion: [0, 0, 0, 2], translation: [1, 2]}\n");  // 12
  const auto issues = issues_of(file);
  EXPECT_EQ(issues.size(), 6u);
  EXPECT_TRUE(
      has_issue(issues, file + ":4:20: scans[0].pose.matrix: not a rigid transform: its rotation part is "
                               "not orthonormal (max |R^T R - I| = 3)"));
  EXPECT_TRUE(
      has_issue(issues, file + ":6:20: scans[1].pose.matrix: not a rigid transform: its rotation part has "
                               "determinant -1 (a reflection)"));
  EXPECT_TRUE(
      has_issue(issues, file + ":8:20: scans[2].pose.matrix: not a rigid transform: the last row must be "
                               "0 0 0 1"));
  EXPECT_TRUE(
      has_issue(issues, file + ":10:11: scans[3].pose: give either 'matrix' or 'translation'/'quaternion', "
                               "not both"));
  EXPECT_TRUE(
      has_issue(issues, file + ":12:24: scans[4].pose.quaternion: must have unit length, got norm 2"));
  EXPECT_TRUE(has_issue(
      issues, file + ":12:51: scans[4].pose.translation: expected a list of 3 numbers, got a list"));
}

TEST(Project, InitialPosesFromConfMatchedByFileName) {
  const std::string dir = test::scratch_dir("config_initial");
  touch(dir, {"a.ply", "b.ply", "c.ply"});
  write(dir + "/poses.conf",
        "camera 0 0 0 0 0 0 1\n"
        "bmesh a.ply 1 0 0 0 0 0 1\n"
        "bmesh b 0 2 0 0 0 0 1\n"                // without extension
        "bmesh elsewhere.ply 0 0 3 0 0 0 1\n");  // not in this project: ignored
  const std::string file = write(dir + "/p.yaml",
                                 "name: demo\n"
                                 "initial_poses: poses.conf\n"
                                 "scans:\n"
                                 "  - file: a.ply\n"
                                 "    pose: {translation: [5, 0, 0]}\n"  // wins over the conf
                                 "  - b.ply\n"
                                 "  - c.ply\n");
  const Project p = load_project(file, schemas());
  EXPECT_EQ(p.initial_poses_file, dir + "/poses.conf");
  ASSERT_EQ(p.scans.size(), 3u);
  ASSERT_TRUE(p.scans[0].initial_pose && p.scans[1].initial_pose);
  EXPECT_EQ(p.scans[0].initial_pose->translation(), Eigen::Vector3d(5, 0, 0));
  EXPECT_EQ(p.scans[1].initial_pose->translation(), Eigen::Vector3d(0, 2, 0));
  EXPECT_TRUE(p.scans[1].initial_pose->linear().isIdentity(0.0));
  EXPECT_FALSE(p.scans[2].initial_pose.has_value());

  write(dir + "/other.conf", "bmesh x.ply 0 0 0 0 0 0 1\n");
  write(file, "name: demo\nscans: [a.ply]\ninitial_poses: other.conf\nground_truth: gt.conf\n");
  EXPECT_EQ(issues_of(file),
            (std::vector<std::string>{
                file + ":3:16: initial_poses: " + dir + "/other.conf names no scan of this project",
                file + ":4:15: ground truth file not found: " + dir + "/gt.conf"}));
  write(dir + "/bad.conf", "bmesh a.ply 0 0 0\n");
  write(file, "name: demo\nscans: [a.ply]\ninitial_poses: bad.conf\n");
  const auto issues = issues_of(file);
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0].rfind(file + ":3:16: initial_poses: " + dir + "/bad.conf:1: ", 0), 0u) << issues[0];
}

TEST(Project, LengthFormsInAStageSection) {
  const std::string dir = test::scratch_dir("config_lengths");
  touch(dir, {"a.ply"});
  auto decode = [&](const std::string& stage_yaml) {
    const std::string file =
        write(dir + "/p.yaml", "name: demo\nscans: [a.ply]\nstages:\n  test:\n" + stage_yaml);
    const Project p = load_project(file, schemas());
    return test_schema().decode_or_throw(p.stage_section("test"), p.file);
  };
  TestOptions o = decode("    radius: auto\n    step: auto\n");
  EXPECT_EQ(o.radius, Length::Auto(2.0));  // the option's default multiple
  EXPECT_EQ(o.step, Length::Auto(1.0));
  o = decode("    radius: auto*2\n    step: auto*3\n");
  EXPECT_EQ(o.radius, Length::Auto(2.0));
  EXPECT_DOUBLE_EQ(o.step.resolve(0.001), 0.003);
  o = decode("    radius: 0.5\n");
  EXPECT_EQ(o.radius, Length::Absolute(0.5));
  EXPECT_DOUBLE_EQ(o.radius.resolve(0.001), 0.5);
  EXPECT_EQ(o.step, Length::Absolute(0.01));
}

TEST(Project, CanonicalTextDependsOnMeaningOnly) {
  const std::string dir = test::scratch_dir("config_canonical");
  touch(dir, {"a.ply"});
  auto canonical = [&](const std::string& stages_yaml) {
    const std::string file = write(dir + "/p.yaml", "name: demo\nscans: [a.ply]\nstages:\n" + stages_yaml);
    const Project p = load_project(file, schemas());
    return test_schema().canonical(p.stage_section("test")) + "--\n" +
           other_schema().canonical(p.stage_section("other"));
  };
  const std::string a = canonical("  test:\n    mode: accurate\n    radius: 0.5\n");
  const std::string b = canonical(
      "  # the other stage first\n"
      "  other:\n    weight: 1.50   # the default, spelled out\n"
      "  test:\n    radius: 5e-1\n    iterations: 30\n    mode: accurate  # slower\n    step: 0.010\n");
  EXPECT_EQ(a, b);
  EXPECT_NE(a, canonical("  test:\n    mode: accurate\n    radius: 0.6\n"));
  EXPECT_NE(a, canonical("  test:\n    mode: accurate\n    radius: 0.5\n  other:\n    enabled: false\n"));
}

TEST(Project, TemplateLoadsAndDecodesToDefaults) {
  const std::string dir = test::scratch_dir("config_template");
  touch(dir, {"scans/s1.ply", "scans/s2.ply", "scans/s3.xyz"});
  write(dir + "/scans/s.conf", "bmesh s2.ply 0 0 1 0 0 0 1\n");
  auto check = [&](const std::string& text, size_t expected_scans) {
    const std::string file = write(dir + "/project.yaml", text);
    const Project p = load_project(file, schemas());
    EXPECT_EQ(p.name, "my bunny: v2");
    EXPECT_EQ(p.workspace, dir + "/work");
    EXPECT_EQ(p.units, "m");
    EXPECT_EQ(p.threads, 0);
    EXPECT_EQ(p.seed, 1u);
    EXPECT_EQ(p.scans.size(), expected_scans);
    for (const SectionSchema* s : schemas()) {
      const YAML::Node section = p.stage_section(s->section());
      EXPECT_TRUE(section.IsMap()) << s->section();
      EXPECT_EQ(s->canonical(section), s->canonical(YAML::Node())) << s->section();
    }
    return p;
  };
  // Files listed (as `init` finds them), relative to the scan folder, which is relative here.
  const std::string listed = project_template("my bunny: v2", "scans", {"s1.ply", "s3.xyz"}, "", schemas());
  const Project p1 = check(listed, 2);
  EXPECT_EQ(p1.scans[1].path, dir + "/scans/s3.xyz");
  EXPECT_EQ(listed.find("initial_poses:"), std::string::npos);
  // The directory form, with initial poses.
  const std::string by_dir = project_template("my bunny: v2", dir + "/scans", {}, "scans/s.conf", schemas());
  const Project p2 = check(by_dir, 3);
  EXPECT_EQ(p2.scans[1].initial_pose->translation(), Eigen::Vector3d(0, 0, 1));

  // Every option is spelled out, lengths with an automatic default as `auto`, each with its doc.
  EXPECT_NE(listed.find("    # search radius (scan units | auto, > 0)\n    radius: auto\n"),
            std::string::npos);
  EXPECT_NE(listed.find("    step: 0.01\n"), std::string::npos);
  EXPECT_NE(listed.find("    # iteration cap ([1, 100])\n    iterations: 30\n"), std::string::npos);
  EXPECT_NE(listed.find("    # speed or accuracy (fast | accurate)\n    mode: fast\n"), std::string::npos);
  EXPECT_NE(listed.find("    label: \"\"\n"), std::string::npos);
  EXPECT_NE(listed.find("    up: [0, 0, 1]\n"), std::string::npos);
  EXPECT_NE(listed.find("  # second stage for tests\n  other:\n"), std::string::npos);
  EXPECT_EQ(listed.rfind("# ", 0), 0u);  // starts with the header comment
}

TEST(Project, ConfigReferenceMarkdownHasTopLevelAndStageTables) {
  const std::string md = config_reference_markdown(schemas());
  EXPECT_EQ(md.rfind("# Project file reference\n", 0), 0u);
  for (const char* key : {"name", "workspace", "units", "threads", "seed", "scans", "initial_poses",
                          "ground_truth", "reference_mesh", "stages"}) {
    EXPECT_NE(md.find("| `" + std::string(key) + "` |"), std::string::npos) << key;
  }
  EXPECT_NE(md.find("| `name` | string | required |"), std::string::npos);
  EXPECT_NE(md.find("| `workspace` | path | `work` |"), std::string::npos);
  EXPECT_NE(
      md.find(
          "### `stages.test`\n\nfirst stage for tests\n\n| option | type | default | unit | range | doc |"),
      std::string::npos);
  EXPECT_NE(md.find("| `iterations` | integer | `30` |  | [1, 100] | iteration cap |\n"), std::string::npos);
  EXPECT_NE(md.find("| `radius` | length | `auto*2` | scan units \\| auto | > 0 | search radius |\n"),
            std::string::npos);
  EXPECT_NE(md.find("| `mode` | choice | `fast` |  | fast \\| accurate | speed or accuracy |\n"),
            std::string::npos);
  EXPECT_NE(md.find("| `label` | string | `\"\"` |"), std::string::npos);
  EXPECT_LT(md.find("stages.test"), md.find("stages.other"));  // pipeline order
}

// YAML syntax errors are project issues like any other: FILE:LINE:COL, one each.
TEST(Project, SyntaxErrorsAreLocatedIssues) {
  const std::string dir = test::scratch_dir("config_syntax");
  const std::string file = dir + "/p.yaml";
  write(file, "name: demo\nscans: [a.ply\nstages: {}\n");
  const auto bracket = issues_of(file);
  ASSERT_EQ(bracket.size(), 1u);
  EXPECT_EQ(bracket[0].rfind(file + ":3:7: invalid YAML: end of sequence flow not found", 0), 0u) << bracket[0];
  write(file, "name: demo\nscans:\n\t- a.ply\n");
  EXPECT_EQ(issues_of(file), (std::vector<std::string>{
                                 file + ":3:2: invalid YAML: illegal block entry (a tab in the indentation: "
                                        "YAML indents with spaces)"}));
  write(file, std::string("name: de\0mo\n", 12));
  EXPECT_EQ(issues_of(file),
            (std::vector<std::string>{file + ":1:9: invalid YAML: a NUL byte (is this a binary file?)"}));
  // An unclosed quote would swallow the rest of the file and report its keys as missing.
  write(file, "name: 'demo\nscans: [a.ply]\n");
  EXPECT_EQ(issues_of(file), (std::vector<std::string>{
                                 file + ":1:7: invalid YAML: this single-quoted string has no closing quote (it "
                                        "runs to the end of the file)"}));
  write(file, "name: 'it''s'\nlabel: \"say \\\"hi\\\"\"\n");  // escapes are not the closing quote
  for (const auto& issue : issues_of(file)) EXPECT_EQ(issue.find("closing quote"), std::string::npos) << issue;
  write(file, "name: demo\nscans: " + std::string(100000, '['));
  const auto deep = issues_of(file);
  ASSERT_EQ(deep.size(), 1u);
  EXPECT_NE(deep[0].find(": invalid YAML: nested too deeply"), std::string::npos) << deep[0];
}

TEST(Project, UnreadableProjectFiles) {
  const std::string dir = test::scratch_dir("config_unreadable");
  try {
    load_project(dir + "/none.yaml", schemas());
    FAIL() << "no IoError";
  } catch (const IoError& e) {
    EXPECT_EQ(e.file(), dir + "/none.yaml");
    EXPECT_EQ(e.reason(), "no such file");
  }
  const std::string file = write(dir + "/p.yaml", "");
  EXPECT_EQ(
      issues_of(file),
      (std::vector<std::string>{file + ": the project file is empty; it needs at least 'name' and 'scans'"}));
  write(file, "- name\n- scans\n");
  EXPECT_EQ(issues_of(file),
            (std::vector<std::string>{file + ":1:1: expected a mapping of project keys (name, "
                                             "scans, stages, ...), got a list"}));
  write(file, "name: demo\nname: again\nscans: []\n");
  EXPECT_EQ(issues_of(file), (std::vector<std::string>{
                                 file + ":2:1: duplicate key 'name' in the project file (also at line 1)",
                                 file + ":3:8: scans: the list is empty"}));
}

}  // namespace
}  // namespace s2m
