// Tests of the KD-tree, median_spacing and surface_spacing against brute force on random points, and that
// results do not depend on the thread count.
#include "pipeline/core/kdtree.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

namespace s2m {
namespace {

std::vector<Eigen::Vector3f> random_points(size_t n, unsigned seed, float scale = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-scale, scale);
  std::vector<Eigen::Vector3f> p(n);
  for (auto& v : p) v = Eigen::Vector3f(u(rng), u(rng), u(rng));
  return p;
}

// Indices of all points sorted by distance to q (ties by index).
std::vector<int> brute_order(const std::vector<Eigen::Vector3f>& pts, const Eigen::Vector3f& q) {
  std::vector<int> order(pts.size());
  std::iota(order.begin(), order.end(), 0);
  auto d = [&](int i) { return (pts[i].cast<double>() - q.cast<double>()).squaredNorm(); };
  std::sort(order.begin(), order.end(), [&](int a, int b) { return d(a) < d(b) || (d(a) == d(b) && a < b); });
  return order;
}

TEST(KdTree, KnnMatchesBruteForce) {
  const auto pts = random_points(3000, 1);
  const auto queries = random_points(200, 2, 1.2f);
  const KdTree tree(pts);
  EXPECT_EQ(tree.size(), 3000u);
  const int k = 6;
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn(queries.data(), queries.size(), k, &idx, &d2, 1);
  ASSERT_EQ(idx.size(), queries.size() * k);
  for (size_t q = 0; q < queries.size(); ++q) {
    const std::vector<int> order = brute_order(pts, queries[q]);
    for (int j = 0; j < k; ++j) {
      EXPECT_EQ(idx[q * k + j], order[j]) << "query " << q << " rank " << j;
      const double want = (pts[order[j]].cast<double>() - queries[q].cast<double>()).squaredNorm();
      EXPECT_NEAR(d2[q * k + j], want, 1e-6 * (1 + want));
    }
  }
}

TEST(KdTree, ResultIndependentOfThreadCount) {
  const auto pts = random_points(20000, 3);
  const auto queries = random_points(5000, 4);
  const KdTree tree(pts);
  std::vector<int> i1, i2;
  std::vector<float> d1, d2;
  tree.knn(queries.data(), queries.size(), 8, &i1, &d1, 1);
  tree.knn(queries.data(), queries.size(), 8, &i2, &d2, 2);
  EXPECT_EQ(i1, i2);
  EXPECT_EQ(d1, d2);
  EXPECT_EQ(median_spacing(pts, 0, 1), median_spacing(pts, 0, 2));
}

// knn_within is knn with every neighbour beyond the bound dropped (-1 / +inf), for queries near
// the cloud and far from it; 1 and 2 threads agree.
TEST(KdTree, KnnWithinIsKnnCutAtTheBound) {
  const auto pts = random_points(5000, 5);
  auto queries = random_points(1500, 6, 1.5f);
  for (auto& q : random_points(500, 7)) queries.push_back(q + Eigen::Vector3f(4, 0, 0));  // far away
  const KdTree tree(pts);
  const int k = 3;
  const float bound = 0.08f;
  std::vector<int> all_i, in_i, in_i2;
  std::vector<float> all_d, in_d, in_d2;
  tree.knn(queries.data(), queries.size(), k, &all_i, &all_d, 1);
  tree.knn_within(queries.data(), queries.size(), k, bound, &in_i, &in_d, 1);
  tree.knn_within(queries.data(), queries.size(), k, bound, &in_i2, &in_d2, 2);
  ASSERT_EQ(in_i.size(), queries.size() * k);
  EXPECT_EQ(in_i, in_i2);
  EXPECT_EQ(in_d, in_d2);
  size_t kept = 0, dropped = 0;
  for (size_t j = 0; j < all_i.size(); ++j) {
    if (all_d[j] <= bound * bound) {
      EXPECT_EQ(in_i[j], all_i[j]) << j;
      EXPECT_EQ(in_d[j], all_d[j]) << j;
      ++kept;
    } else {
      EXPECT_EQ(in_i[j], -1) << j;
      EXPECT_TRUE(std::isinf(in_d[j])) << j;
      ++dropped;
    }
  }
  EXPECT_GT(kept, 100u);  // both cases occur
  EXPECT_GT(dropped, 500u);
}

// The bound is inclusive: a point at exactly the bound is found, one just beyond it is not.
TEST(KdTree, KnnWithinBoundIsInclusive) {
  const std::vector<Eigen::Vector3f> pts{{0.5f, 0, 0}, {0, 0.75f, 0}};
  const KdTree tree(pts);
  const Eigen::Vector3f q(0, 0, 0);
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn_within(&q, 1, 2, 0.5f, &idx, &d2, 1);
  EXPECT_EQ(idx, (std::vector<int>{0, -1}));
  EXPECT_EQ(d2[0], 0.25f);
  tree.knn_within(&q, 1, 2, std::nextafter(0.5f, 0.0f), &idx, &d2, 1);
  EXPECT_EQ(idx, (std::vector<int>{-1, -1}));
  tree.knn_within(&q, 1, 2, 0.75f, &idx, &d2, 1);
  EXPECT_EQ(idx, (std::vector<int>{0, 1}));
}

TEST(KdTree, NearestAndRadiusMatchBruteForce) {
  const auto pts = random_points(1500, 5);
  const KdTree tree(pts);
  const auto queries = random_points(50, 6);
  for (const Eigen::Vector3f& q : queries) {
    const std::vector<int> order = brute_order(pts, q);
    float d = -1;
    EXPECT_EQ(tree.nearest(q, &d), order[0]);
    EXPECT_NEAR(d, (pts[order[0]] - q).squaredNorm(), 1e-6);
    const float r = 0.3f;
    std::vector<int> idx;
    std::vector<float> d2;
    tree.radius(q, r, &idx, &d2);
    std::vector<int> want;
    for (int i : order) {
      if ((pts[i] - q).squaredNorm() < r * r) want.push_back(i);
    }
    EXPECT_EQ(idx, want);
    EXPECT_TRUE(std::is_sorted(d2.begin(), d2.end()));
  }
}

TEST(KdTree, MoreNeighboursThanPointsAndEmptyTree) {
  const std::vector<Eigen::Vector3f> pts = {{0, 0, 0}, {1, 0, 0}};
  const KdTree tree(pts);
  const Eigen::Vector3f q(0.9f, 0, 0);
  std::vector<int> idx;
  std::vector<float> d2;
  tree.knn(&q, 1, 4, &idx, &d2);
  EXPECT_EQ(idx, (std::vector<int>{1, 0, -1, -1}));
  EXPECT_NEAR(d2[0], 0.01f, 1e-6);
  EXPECT_NEAR(d2[1], 0.81f, 1e-6);
  EXPECT_EQ(d2[2], std::numeric_limits<float>::infinity());

  const std::vector<Eigen::Vector3f> none;
  const KdTree empty(none);
  tree.knn(&q, 1, 2, &idx, &d2);
  empty.knn(&q, 1, 2, &idx, &d2);
  EXPECT_EQ(idx, (std::vector<int>{-1, -1}));
}

TEST(MedianSpacing, MatchesBruteForce) {
  const auto pts = random_points(2000, 7, 0.05f);
  std::vector<double> nn(pts.size(), std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < pts.size(); ++i) {
    for (size_t j = 0; j < pts.size(); ++j) {
      if (i != j) nn[i] = std::min(nn[i], (pts[i] - pts[j]).cast<double>().norm());
    }
  }
  std::vector<double> sorted = nn;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  EXPECT_NEAR(median_spacing(pts, 0, 1), sorted[sorted.size() / 2], 1e-7);

  // Sampling every other point: the median over those points' spacings.
  std::vector<double> half;
  for (size_t i = 0; i < 1000; ++i) half.push_back(nn[(i * pts.size()) / 1000]);
  std::nth_element(half.begin(), half.begin() + 500, half.end());
  EXPECT_NEAR(median_spacing(pts, 1000, 2), half[500], 1e-7);
}

TEST(MedianSpacing, RegularGridAndDegenerateInput) {
  std::vector<Eigen::Vector3f> grid;
  for (int x = 0; x < 20; ++x)
    for (int y = 0; y < 20; ++y) grid.emplace_back(0.002f * x, 0.002f * y, 0.0f);
  EXPECT_NEAR(median_spacing(grid), 0.002, 1e-7);
  EXPECT_EQ(median_spacing({}), 0.0);
  EXPECT_EQ(median_spacing({Eigen::Vector3f(1, 2, 3)}), 0.0);
}

// surface_spacing's rule applied to every point's full neighbour order (brute force): the first
// neighbour gives `along` and the line; the first of the next kSpacingNeighbors - 1 that lies more
// than 45 degrees off it gives `across`.
SurfaceSpacing brute_surface_spacing(const std::vector<Eigen::Vector3f>& pts) {
  std::vector<double> along, across;
  for (size_t i = 0; i < pts.size(); ++i) {
    const std::vector<int> order = brute_order(pts, pts[i]);  // order[0] is the point itself
    along.push_back((pts[order[1]] - pts[i]).cast<double>().norm());
    Eigen::Vector3d u = Eigen::Vector3d::Zero();
    for (int j = 1; j <= kSpacingNeighbors && j < static_cast<int>(order.size()); ++j) {
      const Eigen::Vector3d v = (pts[order[j]] - pts[i]).cast<double>();
      if (u.isZero()) {
        u = v.normalized();
      } else if (std::fabs(u.dot(v) / v.norm()) < 0.7071067811865476) {
        across.push_back(v.norm());
        break;
      }
    }
  }
  const auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  return SurfaceSpacing{median(along), median(across)};
}

// Isotropic points (the across neighbour is among the first few) and scan lines 20 x their point
// spacing apart (it lies beyond the first 40 neighbours, so the wide search decides it).
TEST(SurfaceSpacing, MatchesBruteForceOnIsotropicPointsAndScanLines) {
  const auto random = random_points(1500, 11, 0.05f);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> jitter(-1e-5f, 1e-5f);
  std::vector<Eigen::Vector3f> lines;
  for (int l = 0; l < 12; ++l)
    for (int k = 0; k < 120; ++k)
      lines.emplace_back(0.001f * k + jitter(rng), 0.02f * l + jitter(rng), jitter(rng));
  const std::vector<const std::vector<Eigen::Vector3f>*> sets = {&random, &lines};
  for (const auto* pts : sets) {
    const SurfaceSpacing expected = brute_surface_spacing(*pts);
    for (const int threads : {1, 2}) {
      const SurfaceSpacing got = surface_spacing(*pts, 0, threads);
      EXPECT_NEAR(got.along, expected.along, 1e-9);
      EXPECT_NEAR(got.across, expected.across, 1e-9);
    }
  }
  EXPECT_GT(brute_surface_spacing(lines).across, 15 * brute_surface_spacing(lines).along);
}

}  // namespace
}  // namespace s2m
