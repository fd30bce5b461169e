// The voxel-grid neighbour search against brute force: the same k nearest (ties aside).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "rt_pipeline/voxel_knn.hpp"

namespace {

using rt::Point;

float d2(Point a, Point b) {
  const float dx = b.x - a.x, dy = b.y - a.y, dz = b.z - a.z;
  return dx * dx + dy * dy + dz * dz;
}

// Checks every point's list against a brute-force sort: the k-th distances agree exactly, and the sets
// agree except for points tied with the k-th distance.
void expectExact(const std::vector<Point>& pts, uint32_t k) {
  auto knn = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(knn->build(pts, k), fw::Status::Ok);
  const uint32_t n = static_cast<uint32_t>(pts.size());
  const uint32_t keff = std::min<uint32_t>(k, n - 1);
  ASSERT_EQ(knn->k(), keff);
  std::vector<std::pair<float, uint32_t>> all;
  uint32_t mismatches = 0;
  for (uint32_t i = 0; i < n; ++i) {
    all.clear();
    for (uint32_t j = 0; j < n; ++j)
      if (j != i) all.emplace_back(d2(pts[i], pts[j]), j);
    std::partial_sort(all.begin(), all.begin() + keff, all.end());
    const auto nb = knn->neighbours(i);
    std::vector<float> dd(knn->sqDistances(i).begin(), knn->sqDistances(i).end());
    for (uint32_t j = 0; j < keff; ++j) {
      ASSERT_EQ(dd[j], d2(pts[i], pts[nb[j]]));
      ASSERT_NE(nb[j], i);
    }
    std::sort(dd.begin(), dd.end());
    const float kth = all[keff - 1].first;
    ASSERT_EQ(dd[keff - 1], kth) << "point " << i;
    for (uint32_t j = 0; j < keff; ++j) {
      ASSERT_EQ(dd[j], all[j].first) << "point " << i << " rank " << j;
      if (all[j].first < kth) {
        const bool found = std::find(nb.begin(), nb.end(), all[j].second) != nb.end();
        mismatches += !found;
      }
    }
  }
  EXPECT_EQ(mismatches, 0u);
}

std::vector<Point> randomCloud(uint32_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-0.2f, 0.2f);
  std::vector<Point> p(n);
  for (auto& q : p) q = {u(rng), u(rng), 0.5f + u(rng)};
  return p;
}

// A depth-camera-like surface: a bumpy sheet, with clumps and isolated specks.
std::vector<Point> surfaceCloud(uint32_t side, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.002f);
  std::uniform_real_distribution<float> u(-0.3f, 0.3f);
  std::vector<Point> p;
  for (uint32_t v = 0; v < side; ++v)
    for (uint32_t w = 0; w < side; ++w) {
      const float x = -0.15f + 0.3f * float(w) / float(side), y = -0.15f + 0.3f * float(v) / float(side);
      p.push_back({x, y, 0.4f + 0.05f * std::sin(20 * x) * std::cos(15 * y) + noise(rng)});
    }
  for (int i = 0; i < 40; ++i) p.push_back({u(rng), u(rng), 0.4f + u(rng)});
  return p;
}

TEST(VoxelKnn, MatchesBruteForceOnUniformVolume) { expectExact(randomCloud(3000, 1), 30); }
TEST(VoxelKnn, MatchesBruteForceOnNoisySurface) { expectExact(surfaceCloud(70, 2), 30); }
TEST(VoxelKnn, MatchesBruteForceForSmallAndLargeK) {
  expectExact(surfaceCloud(40, 3), 1);
  expectExact(surfaceCloud(40, 4), 64);
}
TEST(VoxelKnn, HandlesDuplicatesAndTinyClouds) {
  std::vector<Point> p(50, Point{0.1f, 0.2f, 0.3f});
  for (int i = 0; i < 10; ++i) p.push_back({0.1f + 0.01f * float(i), 0.2f, 0.3f});
  expectExact(p, 30);
  expectExact({{0, 0, 1}, {0, 0, 2}}, 30);  // k capped at n - 1
  expectExact({{0, 0, 1}, {0, 0, 2}, {5, 5, 5}}, 2);
}
TEST(VoxelKnn, FarApartClustersNeedWideRings) {
  // Two tight blobs 2 m apart: queries in the small blob must reach across the empty grid.
  auto p = randomCloud(200, 5);
  for (int i = 0; i < 10; ++i) p.push_back({2.0f + 0.001f * float(i), 2.0f, 2.0f});
  expectExact(p, 30);
}
TEST(VoxelKnn, RejectsBadInput) {
  auto knn = std::make_unique<rt::VoxelKnn>();
  std::vector<Point> p = randomCloud(100, 6);
  EXPECT_EQ(knn->build(p, 0), fw::Status::InvalidArg);
  EXPECT_EQ(knn->build(p, cfg::kMaxK + 1), fw::Status::InvalidArg);
  p[7].y = NAN;
  EXPECT_EQ(knn->build(p, 10), fw::Status::InvalidArg);
  std::vector<Point> big(cfg::kMaxPoints + 1, Point{0, 0, 1});
  EXPECT_EQ(knn->build(big, 10), fw::Status::NoSpace);
  EXPECT_EQ(knn->build({}, 10), fw::Status::Ok);
  EXPECT_EQ(knn->size(), 0u);
}

}  // namespace
