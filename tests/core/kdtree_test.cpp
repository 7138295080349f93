// Tests of the KD-tree and median_spacing against brute force on random points, and that results
// do not depend on the thread count.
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

}  // namespace
}  // namespace s2m
