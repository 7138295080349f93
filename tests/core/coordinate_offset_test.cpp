// Tests of the coordinate offset helpers (pipeline/core/coordinate_offset.h) and of the mesh
// writers' offset: hand-computed offsets, pose conjugation against points, double-precision files.
#include "pipeline/core/coordinate_offset.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/mesh_io.h"
#include "pipeline/core/ply.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

TEST(AutoCoordinateOffset, RoundedBoxCentreOnTheLargeAxesOnly) {
  PointCloud c;
  c.points = {{558312.2f, 5210040.0f, 300.0f}, {558391.0f, 5209990.0f, 310.0f}, {0, 0, 0}};
  c.points.emplace_back(std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f);  // ignored, as (0, 0, 0)
  // Box centre (558351.6, 5210015, 305): x and y above 1e4 -> rounded to 100; z (305) stays.
  EXPECT_EQ(auto_coordinate_offset(c), Eigen::Vector3d(558400, 5210000, 0));
  PointCloud small;
  small.points = {{-9999.0f, 12.0f, 0.5f}, {9999.0f, 40.0f, 1.5f}};
  EXPECT_EQ(auto_coordinate_offset(small), Eigen::Vector3d::Zero());  // nothing beyond 1e4
  PointCloud negative;
  negative.points = {{-20049.0f, 1.0f, 1.0f}, {-20051.0f, 2.0f, 2.0f}};
  EXPECT_EQ(auto_coordinate_offset(negative), Eigen::Vector3d(-20100, 0, 0));  // -200.5 rounds away from 0
  EXPECT_EQ(auto_coordinate_offset(PointCloud{}), Eigen::Vector3d::Zero());
}

TEST(PoseOffset, ConjugatedPosesMoveLocalPointsAsTheFilePoseMovesFilePoints) {
  const Eigen::Vector3d o(558300, 5210000, 0);
  Eigen::Isometry3d file_pose = Eigen::Isometry3d::Identity();
  file_pose.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  file_pose.translation() = Eigen::Vector3d(-4, 7, 1.5);
  const Eigen::Isometry3d local_pose = pose_to_local(file_pose, o);
  for (const Eigen::Vector3d& p_local : {Eigen::Vector3d(12.2, -3, 300), Eigen::Vector3d(0, 0, 0)}) {
    const Eigen::Vector3d p_file = p_local + o;
    EXPECT_LT(((local_pose * p_local) - (file_pose * p_file - o)).norm(), 1e-8);
  }
  EXPECT_LT((pose_to_file_frame(local_pose, o).matrix() - file_pose.matrix()).cwiseAbs().maxCoeff(), 1e-8);
  // The identity (pre-registered scans) stays the identity; a zero offset changes nothing.
  EXPECT_TRUE(pose_to_local(Eigen::Isometry3d::Identity(), o).isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_EQ(pose_to_file_frame(file_pose, Eigen::Vector3d::Zero()).matrix(), file_pose.matrix());
}

TEST(MeshOffset, WritersAddTheOffsetInDoubleAndStlRefuses) {
  const std::string dir = test::scratch_dir("mesh_offset");
  TriangleMesh m;
  m.vertices = {{12.218, 0.001, 300.0005}, {13, 0, 300}, {12, 1, 301}};
  m.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
  m.faces = {{0, 1, 2}};
  MeshWriteOptions w;
  w.offset = Eigen::Vector3d(558300, 5210000, 0);
  const Eigen::Vector3d first = m.vertices[0] + w.offset;  // 558312.218, 5210000.001, 300.0005
  for (bool binary : {true, false}) {
    w.binary = binary;
    write_mesh(dir + "/m.ply", m, w);
    const PlyData ply = read_ply(dir + "/m.ply");
    const PlyElement& v = *ply.find("vertex");
    EXPECT_EQ(v.find("x")->type, PlyType::kFloat64);
    EXPECT_EQ(Eigen::Vector3d(v.find("x")->values[0], v.find("y")->values[0], v.find("z")->values[0]), first);
    EXPECT_EQ(v.find("nz")->values[0], 1.0);
    EXPECT_EQ(ply.find("face")->find("vertex_indices")->values, (std::vector<double>{0, 1, 2}));
  }
  write_mesh(dir + "/m.obj", m, w);
  write_mesh(dir + "/m.off", m, w);
  const std::string obj = read_text_file(dir + "/m.obj");
  const std::string off = read_text_file(dir + "/m.off");
  EXPECT_EQ(obj.substr(0, obj.find('\n')), "v 558312.218 5210000.001 300.0005");
  EXPECT_NE(obj.find("\nvn 0 0 1\n"), std::string::npos);
  EXPECT_NE(obj.find("\nf 1//1 2//2 3//3\n"), std::string::npos);
  EXPECT_EQ(off.substr(0, off.find('\n', off.find('\n') + 1) + 1), "NOFF\n3 1 0\n");
  EXPECT_NE(off.find("\n558312.218 5210000.001 300.0005 0 0 1\n"), std::string::npos);
  EXPECT_NE(off.find("\n3 0 1 2\n"), std::string::npos);
  // OpenMesh reads them back (as float: these readers are for the pipeline's local meshes).
  EXPECT_EQ(read_mesh(dir + "/m.obj").face_count(), 1u);
  EXPECT_EQ(read_mesh(dir + "/m.off").face_count(), 1u);
  EXPECT_THROW(write_mesh(dir + "/m.stl", m, w), IoError);
}

}  // namespace
}  // namespace s2m
