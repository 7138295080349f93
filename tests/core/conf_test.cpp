// Tests of the Stanford .conf reader/writer and its pose convention p_world = R(q)^T p + t, checked
// by hand-computed rotations and on the real bunny scans.
#include "pipeline/core/conf.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/scan_io.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// The rotation matrix of the unit quaternion (x, y, z, w), written out so the test does not lean
// on the code under test.
Eigen::Matrix3d rotation(double x, double y, double z, double w) {
  const double n = std::sqrt(x * x + y * y + z * z + w * w);
  x /= n, y /= n, z /= n, w /= n;
  Eigen::Matrix3d r;
  r << 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),  //
      2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),   //
      2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y);
  return r;
}

void expect_pose_near(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double tol) {
  EXPECT_LE((a.matrix() - b.matrix()).cwiseAbs().maxCoeff(), tol) << a.matrix() << "\nvs\n" << b.matrix();
}

void expect_read_error(const std::string& path, const std::string& what, long line) {
  try {
    read_conf(path);
    ADD_FAILURE() << "no error reading " << path;
  } catch (const IoError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
    EXPECT_EQ(e.line(), line) << m;
  }
}

TEST(Conf, QuarterTurnAboutZ) {
  const double h = std::sqrt(0.5);
  const Eigen::Isometry3d pose = pose_from_conf(Eigen::Vector3d(1, 2, 3), Eigen::Quaterniond(h, 0, 0, h));
  // R(q) turns +x to +y; the convention applies its transpose, which turns +x to -y.
  const Eigen::Vector3d p = pose * Eigen::Vector3d(1, 0, 0);
  EXPECT_NEAR(p.x(), 1, 1e-15);
  EXPECT_NEAR(p.y(), 1, 1e-15);
  EXPECT_NEAR(p.z(), 3, 1e-15);
  const Eigen::Vector3d q = pose * Eigen::Vector3d(0, 1, 0);
  EXPECT_NEAR(q.x(), 2, 1e-15);
  EXPECT_NEAR(q.y(), 2, 1e-15);
  EXPECT_NEAR(q.z(), 3, 1e-15);
}

TEST(Conf, PoseToConfInvertsPoseFromConf) {
  const Eigen::Quaterniond q0 = Eigen::Quaterniond(0.3, -0.5, 0.2, 0.7).normalized();
  const Eigen::Isometry3d pose = pose_from_conf(Eigen::Vector3d(-0.1, 0.2, 0.03), q0);
  Eigen::Vector3d t;
  Eigen::Quaterniond q;
  pose_to_conf(pose, &t, &q);
  EXPECT_EQ(t, Eigen::Vector3d(-0.1, 0.2, 0.03));
  EXPECT_NEAR(std::abs(q.dot(q0)), 1.0, 1e-14);  // same rotation (q and -q are equal)
  EXPECT_GE(q.w(), 0.0);
}

TEST(Conf, ReadsByTheDefinition) {
  const std::string dir = test::scratch_dir("conf_read");
  write_file(dir + "/a.conf",
             "# poses\r\n"
             "\r\n"
             "camera -0.0172 -0.0936 -0.734  -0.0461723 0.970603 -0.235889 0.0124573\r\n"
             "bmesh a.ply 0 0 0 0 0 0 1\r\n"
             "   bmesh b.ply 0.1 -0.2 0.3 0.2 0.4 -0.4 0.8\r\n"
             "bmesh c.ply 1 2 3 0 0 2 2\n");  // not unit: normalised on read
  const ConfFile conf = read_conf(dir + "/a.conf");
  ASSERT_TRUE(conf.camera.has_value());
  ASSERT_EQ(conf.entries.size(), 3u);
  EXPECT_EQ(conf.entries[0].file, "a.ply");
  EXPECT_EQ(conf.entries[1].file, "b.ply");
  expect_pose_near(conf.entries[0].pose, Eigen::Isometry3d::Identity(), 0);

  const Eigen::Vector3d p(0.5, -1.5, 2.0);
  const Eigen::Vector3d want_b =
      rotation(0.2, 0.4, -0.4, 0.8).transpose() * p + Eigen::Vector3d(0.1, -0.2, 0.3);
  EXPECT_LT((conf.entries[1].pose * p - want_b).norm(), 1e-14);
  const Eigen::Vector3d want_c = rotation(0, 0, 2, 2).transpose() * p + Eigen::Vector3d(1, 2, 3);
  EXPECT_LT((conf.entries[2].pose * p - want_c).norm(), 1e-14);
  const Eigen::Vector3d want_cam = rotation(-0.0461723, 0.970603, -0.235889, 0.0124573).transpose() * p +
                                   Eigen::Vector3d(-0.0172, -0.0936, -0.734);
  EXPECT_LT((*conf.camera * p - want_cam).norm(), 1e-14);
}

TEST(Conf, RoundTripIsExact) {
  const std::string dir = test::scratch_dir("conf_rt");
  ConfFile conf;
  conf.camera = pose_from_conf(Eigen::Vector3d(0.1, 0.2, 0.3), Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2));
  for (int i = 0; i < 5; ++i) {
    const double a = 0.7 * i + 0.1;
    const Eigen::Quaterniond q(std::cos(a), std::sin(a) * 0.6, -std::sin(a) * 0.8, 0.0);
    conf.entries.push_back(
        {"scan" + std::to_string(i) + ".ply",
         pose_from_conf(Eigen::Vector3d(1.0 / 3.0 * i, -1e-5 * i, 123.456789012345 + i), q)});
  }
  write_conf(dir + "/p.conf", conf);
  const ConfFile back = read_conf(dir + "/p.conf");
  ASSERT_TRUE(back.camera.has_value());
  expect_pose_near(*back.camera, *conf.camera, 1e-12);
  ASSERT_EQ(back.entries.size(), conf.entries.size());
  for (size_t i = 0; i < conf.entries.size(); ++i) {
    EXPECT_EQ(back.entries[i].file, conf.entries[i].file);
    expect_pose_near(back.entries[i].pose, conf.entries[i].pose, 1e-12);
    EXPECT_EQ(back.entries[i].pose.translation(), conf.entries[i].pose.translation());  // printed exactly
  }
  // Written and read again, nothing drifts (the quaternion is recomputed from the matrix, so the
  // text may differ in the last digit, the poses do not beyond rounding).
  write_conf(dir + "/q.conf", back);
  const ConfFile again = read_conf(dir + "/q.conf");
  for (size_t i = 0; i < conf.entries.size(); ++i)
    expect_pose_near(again.entries[i].pose, conf.entries[i].pose, 1e-12);
  EXPECT_EQ(read_text_file(dir + "/p.conf").find("-0 "), std::string::npos);  // no negative zeros
  // The text holds the parts the definition reads back.
  ConfFile one;
  one.entries.push_back(
      {"x.ply", pose_from_conf(Eigen::Vector3d(0.5, 0, -2), Eigen::Quaterniond::Identity())});
  write_conf(dir + "/one.conf", one);
  EXPECT_EQ(read_text_file(dir + "/one.conf"), "bmesh x.ply 0.5 0 -2 0 0 0 1\n");
}

TEST(Conf, MatchesPosesToScansByFileNameStemOrScanName) {
  ConfFile conf;
  const auto pose = [](double x) { return Eigen::Isometry3d(Eigen::Translation3d(x, 0, 0)); };
  conf.entries = {{"bun000.ply", pose(1)}, {"sub/top2.ply", pose(2)}, {"ear_back", pose(3)}, {"other.ply", pose(4)}};
  const auto poses = match_conf_poses(conf, {"/d/bun000.ply", "/d/top2.xyz", "/d/scan_7.pcd", "/d/missing.ply"},
                                      {"bun000", "top2", "ear_back", "missing"});
  ASSERT_EQ(poses.size(), 4u);
  ASSERT_TRUE(poses[0] && poses[1] && poses[2]);
  EXPECT_EQ(poses[0]->translation().x(), 1);  // same file name
  EXPECT_EQ(poses[1]->translation().x(), 2);  // same name without extension, folder ignored
  EXPECT_EQ(poses[2]->translation().x(), 3);  // entry names the scan
  EXPECT_FALSE(poses[3].has_value());
}

TEST(Conf, MalformedLines) {
  const std::string dir = test::scratch_dir("conf_bad");
  write_file(dir + "/a.conf", "bmesh a.ply 0 0 0 0 0 0 1\nbmesh b.ply 0 0 0 0 0 1\n");
  expect_read_error(dir + "/a.conf", "expected \"bmesh FILE tx ty tz qx qy qz qw\"", 2);
  write_file(dir + "/b.conf", "# x\nbmesh a.ply 0 0 zero 0 0 0 1\n");
  expect_read_error(dir + "/b.conf", "bad number 'zero'", 2);
  write_file(dir + "/c.conf", "\n\nmesh a.ply 0 0 0 0 0 0 1\n");
  expect_read_error(dir + "/c.conf", "unknown keyword 'mesh'", 3);
  write_file(dir + "/d.conf", "bmesh a.ply 0 0 0 0 0 0 0\n");
  expect_read_error(dir + "/d.conf", "quaternion has zero length", 1);
  write_file(dir + "/e.conf", "camera 0 0 0 0 0 1\n");
  expect_read_error(dir + "/e.conf", "expected \"camera", 1);
  write_file(dir + "/f.conf", "bmesh a.ply 0 0 0 0 0 0 nan\n");
  expect_read_error(dir + "/f.conf", "bad number 'nan'", 1);
  try {
    read_conf(dir + "/none.conf");
    ADD_FAILURE();
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("none.conf: no such file"), std::string::npos) << e.what();
  }
}

// Median nearest-neighbour distance from `moving` to `fixed` and the share within 1 mm, both
// mapped into the world frame by their poses.
std::pair<double, double> overlap(const PointCloud& fixed, const Eigen::Isometry3d& fixed_pose,
                                  const PointCloud& moving, const Eigen::Isometry3d& moving_pose) {
  auto map = [](const PointCloud& c, const Eigen::Isometry3d& pose) {
    std::vector<Eigen::Vector3f> out;
    out.reserve(c.size());
    for (const Eigen::Vector3f& p : c.points) out.push_back((pose * p.cast<double>()).cast<float>());
    return out;
  };
  const std::vector<Eigen::Vector3f> target = map(fixed, fixed_pose);
  const std::vector<Eigen::Vector3f> source = map(moving, moving_pose);
  const KdTree tree(target);
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn(source.data(), source.size(), 1, &idx, &d2, 2);
  std::vector<double> d(d2.begin(), d2.end());
  for (double& v : d) v = std::sqrt(v);
  const double within =
      static_cast<double>(std::count_if(d.begin(), d.end(), [](double v) { return v < 1e-3; })) /
      static_cast<double>(d.size());
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return {d[d.size() / 2], within};
}

TEST(ConfBunny, ConventionAlignsTheScans) {
  const std::string bunny = test::bunny_dir();
  if (bunny.empty()) GTEST_SKIP() << "Stanford bunny data not found";
  const ConfFile conf = read_conf(bunny + "/bun.conf");
  ASSERT_EQ(conf.entries.size(), 10u);
  ASSERT_TRUE(conf.camera.has_value());
  auto pose_of = [&](const std::string& file) {
    for (const ConfEntry& e : conf.entries) {
      if (e.file == file) return e.pose;
    }
    ADD_FAILURE() << file << " not in bun.conf";
    return Eigen::Isometry3d::Identity();
  };
  const PointCloud bun000 = read_point_cloud(bunny + "/bun000.ply");
  const PointCloud bun045 = read_point_cloud(bunny + "/bun045.ply");
  const Eigen::Isometry3d p000 = pose_of("bun000.ply");
  const Eigen::Isometry3d p045 = pose_of("bun045.ply");
  const auto [median, within] = overlap(bun000, p000, bun045, p045);
  EXPECT_GT(median, 0.1e-3);
  EXPECT_LT(median, 0.5e-3);  // field notes: 0.31 mm
  EXPECT_GT(within, 0.8);     // field notes: 91 %
  RecordProperty("median_nn_mm", std::to_string(median * 1e3));

  // The opposite reading, R(q) instead of R(q)^T, leaves the scans apart.
  auto opposite = [](const Eigen::Isometry3d& pose) {
    Eigen::Isometry3d o = pose;
    o.linear() = pose.linear().transpose();
    return o;
  };
  const auto [median_wrong, within_wrong] = overlap(bun000, opposite(p000), bun045, opposite(p045));
  EXPECT_GT(median_wrong, 5 * median);
  EXPECT_LT(within_wrong, 0.5 * within);
  std::printf(
      "bun045 -> bun000: median %.3f mm, %.1f %% within 1 mm; opposite convention: %.3f mm, %.1f %%\n",
      median * 1e3, within * 100, median_wrong * 1e3, within_wrong * 100);
}

}  // namespace
}  // namespace s2m
