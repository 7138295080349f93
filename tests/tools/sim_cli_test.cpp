// Tests of the scan2mesh-sim command: exit codes (0 ok, 1 I/O error, 2 bad arguments), one-line
// errors on stderr, and the project it writes.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tests/test_support.h"

namespace {

struct Result {
  int code = -1;
  std::string out, err;
};

Result run_sim(const std::string& args, const std::string& scratch) {
  const std::string exe = std::string(S2M_BINARY_DIR) + "/tools/simulator/scan2mesh-sim";
  const std::string out = scratch + "/stdout.txt", err = scratch + "/stderr.txt";
  const int status = std::system((exe + " " + args + " >" + out + " 2>" + err).c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto slurp = [](const std::string& path) {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

int lines(const std::string& text) { return static_cast<int>(std::count(text.begin(), text.end(), '\n')); }

TEST(SimCliTest, WritesAProjectAndOneLinePerScan) {
  const std::string dir = s2m::test::scratch_dir("sim_cli_ok");
  const Result r = run_sim("--shape torus --size 2 --views 4 --top --rows 30 --cols 40 --noise 0.001 -o " +
                               dir + "/proj --name tor",
                           dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(lines(r.out), 5 + 1);  // 5 scans + the summary
  EXPECT_NE(r.out.find("view_04"), std::string::npos);
  for (const char* f :
       {"project.yaml", "ground_truth.conf", "reference.ply", "scans/view_00.ply", "scans/view_04.ply"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/proj/" + f)) << f;
  }
}

TEST(SimCliTest, BadArgumentsExitTwoWithOneLine) {
  const std::string dir = s2m::test::scratch_dir("sim_cli_bad");
  for (const std::string& args : {std::string("--shape cube -o ") + dir + "/x",  // unknown shape
                                  std::string("--shape sphere"),                 // no output
                                  std::string("-o ") + dir + "/x",               // no shape or mesh
                                  std::string("--shape sphere --mesh a.ply -o ") + dir + "/x",
                                  std::string("--shape sphere --rows 0 -o ") + dir + "/x",
                                  std::string("--shape sphere --dropout 1.5 -o ") + dir + "/x"}) {
    const Result r = run_sim(args, dir);
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_EQ(lines(r.err), 1) << args << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir + "/x")) << args;
  }
}

TEST(SimCliTest, MissingMeshExitsOneNamingTheFile) {
  const std::string dir = s2m::test::scratch_dir("sim_cli_io");
  const Result r = run_sim("--mesh " + dir + "/nothing.ply -o " + dir + "/x", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("nothing.ply"), std::string::npos) << r.err;
}

TEST(SimCliTest, ScansAMeshFile) {
  const std::string dir = s2m::test::scratch_dir("sim_cli_mesh");
  {
    std::ofstream off(dir + "/tet.off");
    off << "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  }
  const Result r = run_sim("--mesh " + dir + "/tet.off --views 3 --rows 20 --cols 20 -o " + dir + "/p", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("of tet"), std::string::npos) << r.out;
  EXPECT_TRUE(std::filesystem::exists(dir + "/p/scans/view_02.ply"));
}

TEST(SimCliTest, LidarSubcommandWritesASequenceWithOdometry) {
  const std::string dir = s2m::test::scratch_dir("sim_cli_lidar");
  const Result r =
      run_sim("lidar --scene corridor --frames 4 --beams 8 --azimuth 90 --noise 0.02 --odometry 0.02,1 -o " +
                  dir + "/l",
              dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(lines(r.out), 4 + 1);                                   // 4 frames + the summary
  EXPECT_NE(r.out.find("720 points"), std::string::npos) << r.out;  // 8 x 90, no-returns as zeros
  for (const char* f : {"project.yaml", "ground_truth.conf", "odometry.conf", "reference.ply",
                        "scans/frame_000.ply", "scans/frame_003.ply"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/l/" + f)) << f;
  }
  std::ifstream in(dir + "/l/project.yaml");
  std::stringstream yaml;
  yaml << in.rdbuf();
  EXPECT_NE(yaml.str().find("initial_poses: odometry.conf"), std::string::npos) << yaml.str();
  EXPECT_NE(yaml.str().find("name: lidar_corridor"), std::string::npos) << yaml.str();
}

// A longer street holds a longer sequence, and its first frames do not depend on how many follow.
TEST(SimCliTest, LengthMakesRoomForLongSequencesAndKeepsTheFirstFrames) {
  const std::string dir = s2m::test::scratch_dir("sim_cli_length");
  const std::string common = "lidar --scene street --length 160 --beams 4 --azimuth 60 --no-reference";
  EXPECT_EQ(run_sim("lidar --scene street --frames 70 --beams 4 --azimuth 60 -o " + dir + "/short", dir).code,
            2);
  const Result longer = run_sim(common + " --frames 70 -o " + dir + "/long", dir);
  ASSERT_EQ(longer.code, 0) << longer.err;
  EXPECT_EQ(lines(longer.out), 70 + 1);
  ASSERT_EQ(run_sim(common + " --frames 3 -o " + dir + "/three", dir).code, 0);
  const auto bytes = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  for (const char* f : {"scans/frame_000.ply", "scans/frame_002.ply"})
    EXPECT_EQ(bytes(dir + "/three/" + f), bytes(dir + "/long/" + f)) << f;
  EXPECT_EQ(run_sim("lidar --scene street --length -5 -o " + dir + "/neg", dir).code, 2);
}

TEST(SimCliTest, DepthSubcommandWritesASequence) {
  const std::string dir = s2m::test::scratch_dir("sim_cli_depth");
  const Result r =
      run_sim("depth --scene room --frames 3 --rows 30 --cols 40 --no-reference -o " + dir + "/d", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(lines(r.out), 3 + 1);
  EXPECT_TRUE(std::filesystem::exists(dir + "/d/scans/frame_002.ply"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/d/reference.ply"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/d/odometry.conf"));
}

TEST(SimCliTest, BadSequenceArgumentsExitTwoWithOneLine) {
  const std::string dir = s2m::test::scratch_dir("sim_cli_seq_bad");
  const std::string out = " -o " + dir + "/x";
  for (const std::string& args :
       {"lidar --beams 0" + out, "lidar --scene forest" + out, "lidar --odometry 0.02" + out,
        "lidar --frames 100" + out,  // runs past the corridor's end
        "lidar --vfov 10,-10" + out, "lidar --odometry 0.02,-1" + out, "depth --max-depth 0.1" + out,
        std::string("lidar --frames 3")}) {
    const Result r = run_sim(args, dir);
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_EQ(lines(r.err), 1) << args << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir + "/x")) << args;
  }
}

}  // namespace
