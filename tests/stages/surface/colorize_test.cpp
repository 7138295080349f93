// Vertex colours from the merged points, with known answers: a linear colour ramp is reproduced at
// the vertices; scans of different exposure are balanced to one (the gains found exactly, a
// textured overlap included) or, unbalanced, meet in their mean where they overlap; intensity
// becomes grey levels over its 1-99 % range, and the merge keeps colours only when every scan has
// them.
#include "stages/surface/colorize.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "stages/surface/merge.h"
#include "tests/mesh_support.h"

namespace s2m::surface {
namespace {

using Color = Eigen::Matrix<uint8_t, 3, 1>;

// Points every 0.25 over [x0, x1] x [0, 10] of scan `scan`, colour from `rgb(x)`.
template <class F>
void add_points(MergedCloud* c, double x0, double x1, uint16_t scan, F rgb) {
  for (double y = 0; y <= 10.0001; y += 0.25) {
    for (double x = x0; x <= x1 + 1e-9; x += 0.25) {
      c->points.emplace_back(static_cast<float>(x), static_cast<float>(y), 0.0f);
      c->normals.emplace_back(0.0f, 0.0f, 1.0f);
      c->scan.push_back(scan);
      c->colors.push_back(rgb(x));
    }
  }
}

TEST(ColorVertices, ALinearRampIsReproducedAtTheVertices) {
  MergedCloud c;
  add_points(&c, 0, 10, 0, [](double x) { return Color(static_cast<uint8_t>(std::lround(20 * x)), 50, 200); });
  TriangleMesh m = test::grid_sheet(10);
  const ColorReport r = color_vertices(m, c, 0.5, 2);
  ASSERT_TRUE(r.colored);
  EXPECT_FALSE(r.from_intensity);
  EXPECT_EQ(r.unsupported, 0u);
  ASSERT_TRUE(m.has_colors());
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const double x = m.vertices[v].x(), y = m.vertices[v].y();
    if (x < 1 || x > 9 || y < 1 || y > 9) continue;  // symmetric neighbourhoods only
    EXPECT_NEAR(m.colors[v][0], 20 * x, 1.0) << m.vertices[v].transpose();
    EXPECT_EQ(m.colors[v][1], 50);
    EXPECT_EQ(m.colors[v][2], 200);
  }
}

TEST(ColorVertices, UnbalancedTwoExposuresMeetInTheirMeanWhereTheScansOverlap) {
  MergedCloud c;
  add_points(&c, 0, 6, 0, [](double) { return Color(100, 100, 100); });
  add_points(&c, 4, 10, 1, [](double) { return Color(140, 140, 140); });
  TriangleMesh m = test::grid_sheet(10);
  const ColorReport r = color_vertices(m, c, 0.5, 1, nullptr, /*balance=*/false);
  EXPECT_TRUE(r.gains.empty());
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const double x = m.vertices[v].x();
    const int g = m.colors[v][0];
    if (x <= 3) EXPECT_EQ(g, 100);
    if (x == 5) EXPECT_NEAR(g, 120, 1);  // both scans, equally dense (coincident points tie in the k-NN)
    if (x >= 7) EXPECT_EQ(g, 140);
  }
  // Far from every point: the nearest point's colour, counted.
  TriangleMesh far;
  far.vertices = {{20, 5, 0}, {21, 5, 0}, {20, 6, 0}};
  far.faces = {{0, 1, 2}};
  const ColorReport f = color_vertices(far, c, 0.5, 1, nullptr, false);
  EXPECT_EQ(f.unsupported, 3u);
  EXPECT_EQ(far.colors[0], Color(140, 140, 140));
}

// Balanced, the same two exposures become one: gains 100 / sqrt(100 * 140) and 140 / sqrt(...),
// so the whole sheet is their geometric mean, 118.3, with no step where one scan ends.
TEST(ColorVertices, BalancedExposuresLeaveNoStep) {
  MergedCloud c;
  add_points(&c, 0, 6, 0, [](double) { return Color(100, 100, 100); });
  add_points(&c, 4, 10, 1, [](double) { return Color(140, 140, 140); });
  TriangleMesh m = test::grid_sheet(10);
  const ColorReport r = color_vertices(m, c, 0.5, 1);
  ASSERT_EQ(r.gains.size(), 2u);
  EXPECT_EQ(r.balanced_pairs, 1u);
  const double mean = std::sqrt(100.0 * 140.0);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(r.gains[0][k], 100.0 / mean, 1e-5);
    EXPECT_NEAR(r.gains[1][k], 140.0 / mean, 1e-5);
  }
  for (size_t v = 0; v < m.vertex_count(); ++v) EXPECT_NEAR(m.colors[v][1], mean, 0.51) << v;
}

// Three scans of a textured sheet (colour varying across it) with per-channel gains: the fitted
// gains are the true ones up to their common geometric mean, and the colours come back to the
// texture times that mean, in the regions only one scan saw as in the overlaps.
TEST(ColorVertices, GainsOfTexturedOverlapsAreRecovered) {
  const auto texture = [](double x) {
    return Eigen::Vector3d(120 + 60 * std::sin(x), 110 + 50 * std::cos(0.7 * x),
                           90 + 40 * std::sin(1.3 * x + 1));
  };
  const Eigen::Vector3d gain[3] = {{0.85, 0.9, 1.1}, {1.15, 1.0, 0.82}, {1.0, 1.2, 0.95}};
  const double range[3][2] = {{0, 4.5}, {3, 7.5}, {6, 10}};
  MergedCloud c;
  for (uint16_t s = 0; s < 3; ++s) {
    add_points(&c, range[s][0], range[s][1], s, [&](double x) {
      const Eigen::Vector3d v = (gain[s].array() * texture(x).array()).round();
      return Color(static_cast<uint8_t>(v[0]), static_cast<uint8_t>(v[1]), static_cast<uint8_t>(v[2]));
    });
  }
  // Scan 1's points sit 0.1 off the others' in x, so ratios compare neighbours, not twins.
  for (size_t i = 0; i < c.size(); ++i)
    if (c.scan[i] == 1) c.points[i].x() += 0.1f;
  TriangleMesh m = test::grid_sheet(10);
  const ColorReport r = color_vertices(m, c, 0.5, 2);
  ASSERT_EQ(r.gains.size(), 3u);
  EXPECT_EQ(r.balanced_pairs, 2u);  // 0-1 and 1-2 overlap; 0 and 2 do not
  for (int k = 0; k < 3; ++k) {
    const double geometric_mean = std::cbrt(gain[0][k] * gain[1][k] * gain[2][k]);
    for (int s = 0; s < 3; ++s)
      EXPECT_NEAR(r.gains[s][k], gain[s][k] / geometric_mean, 0.01) << s << " " << k;
    double worst = 0;
    for (size_t v = 0; v < m.vertex_count(); ++v) {
      const double x = m.vertices[v].x(), y = m.vertices[v].y();
      if (x < 1 || x > 9 || y < 1 || y > 9) continue;
      worst = std::max(worst, std::abs(m.colors[v][k] - geometric_mean * texture(x)[k]));
    }
    EXPECT_LT(worst, 4.0) << "channel " << k;  // the blur of a 0.5 radius on the texture, and rounding
  }
}

TEST(ColorVertices, IntensityBecomesGreyOverItsRobustRange) {
  MergedCloud c;
  add_points(&c, 0, 10, 0, [](double) { return Color(0, 0, 0); });
  c.colors.clear();
  for (const auto& p : c.points) c.intensity.push_back(1000.0f + 10.0f * p.x());
  TriangleMesh m = test::grid_sheet(10);
  const ColorReport r = color_vertices(m, c, 0.5, 1);
  ASSERT_TRUE(r.colored);
  EXPECT_TRUE(r.from_intensity);
  EXPECT_NEAR(r.intensity_low, 1000.0f, 1.0f);
  EXPECT_NEAR(r.intensity_high, 1100.0f, 1.0f);
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const double x = m.vertices[v].x(), y = m.vertices[v].y();
    EXPECT_EQ(m.colors[v][0], m.colors[v][1]);
    EXPECT_EQ(m.colors[v][1], m.colors[v][2]);
    if (x < 1 || x > 9 || y < 1 || y > 9) continue;
    const double expected = 255.0 * (10.0 * x - (r.intensity_low - 1000.0f)) / (r.intensity_high - r.intensity_low);
    EXPECT_NEAR(m.colors[v][0], expected, 1.5) << x;
  }
}

TEST(ColorVertices, WithoutColourOrIntensityTheMeshStaysUncoloured) {
  MergedCloud c;
  add_points(&c, 0, 10, 0, [](double) { return Color(1, 2, 3); });
  c.colors.clear();
  TriangleMesh m = test::grid_sheet(10);
  m.colors.assign(m.vertex_count(), Color(9, 9, 9));
  EXPECT_FALSE(color_vertices(m, c, 0.5, 1).colored);
  EXPECT_TRUE(m.colors.empty());
  EXPECT_THROW(color_vertices(m, c, 0.0, 1), std::invalid_argument);
}

TEST(MergeClouds, KeepsColoursAndIntensityOnlyWhenEveryPosedScanHasThem) {
  PointCloud a, b;
  for (int i = 0; i < 3; ++i) {
    a.points.emplace_back(i, 0, 0);
    a.normals.emplace_back(0, 0, 1);
    a.colors.emplace_back(10 * i, 0, 0);
    a.intensity.push_back(static_cast<float>(i));
    b.points.emplace_back(i, 1, 0);
    b.normals.emplace_back(0, 0, 1);
    b.colors.emplace_back(0, 10 * i, 0);
  }
  const std::vector<std::optional<Eigen::Isometry3d>> poses = {Eigen::Isometry3d::Identity(),
                                                              Eigen::Isometry3d::Identity()};
  const MergedCloud both = merge_clouds({a, b}, poses);
  ASSERT_EQ(both.colors.size(), 6u);
  EXPECT_EQ(both.colors[1], Color(10, 0, 0));
  EXPECT_EQ(both.colors[5], Color(0, 20, 0));
  EXPECT_TRUE(both.intensity.empty());  // b has none
  const MergedCloud only_a = merge_clouds({a, b}, {Eigen::Isometry3d::Identity(), std::nullopt});
  EXPECT_EQ(only_a.colors.size(), 3u);
  EXPECT_EQ(only_a.intensity.size(), 3u);
  b.colors.clear();
  EXPECT_TRUE(merge_clouds({a, b}, poses).colors.empty());
}

}  // namespace
}  // namespace s2m::surface
