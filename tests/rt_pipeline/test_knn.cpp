// The voxel-grid neighbour search against brute force: the same k nearest (ties aside).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <memory>
#include <random>
#include <vector>

#include "firmware/io/depth_image.hpp"
#include "firmware/io/pcd.hpp"
#include "firmware/io/pgm.hpp"
#include "rt_pipeline/outlier_filter.hpp"
#include "rt_pipeline/voxel_knn.hpp"

namespace {

using rt::Point;

float d2(Point a, Point b) {
  const float dx = b.x - a.x, dy = b.y - a.y, dz = b.z - a.z;
  return dx * dx + dy * dy + dz * dz;
}

// Checks every point's list against a brute-force sort: the k-th distances agree exactly, and the sets
// agree except for points tied with the k-th distance.
void expectExact(const std::vector<Point>& pts, uint32_t k, float points_per_cell = 0) {
  auto knn = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK), fw::Status::Ok);
  if (points_per_cell > 0) knn->setPointsPerCell(points_per_cell);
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

// The same check for every stride-th query only (large real clouds; brute force is O(n) per query).
void expectExactSampled(const std::vector<Point>& pts, uint32_t k, uint32_t stride) {
  auto knn = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK), fw::Status::Ok);
  ASSERT_EQ(knn->build(pts, k), fw::Status::Ok);
  const uint32_t n = static_cast<uint32_t>(pts.size());
  ASSERT_EQ(knn->k(), std::min<uint32_t>(k, n - 1));
  std::vector<float> all;
  for (uint32_t i = 0; i < n; i += stride) {
    all.clear();
    for (uint32_t j = 0; j < n; ++j)
      if (j != i) all.push_back(d2(pts[i], pts[j]));
    std::nth_element(all.begin(), all.begin() + (knn->k() - 1), all.end());
    const float kth = all[knn->k() - 1];
    const auto nb = knn->neighbours(i);
    const auto dd = knn->sqDistances(i);
    float worst = 0;
    for (uint32_t j = 0; j < knn->k(); ++j) {
      ASSERT_NE(nb[j], i);
      ASSERT_EQ(dd[j], d2(pts[i], pts[nb[j]]));
      worst = std::max(worst, dd[j]);
    }
    // Every listed neighbour is within the true k-th distance and none is listed twice: the same set,
    // ties aside.
    ASSERT_EQ(worst, kth) << "point " << i;
    std::vector<uint32_t> ids(nb.begin(), nb.end());
    std::sort(ids.begin(), ids.end());
    ASSERT_TRUE(std::adjacent_find(ids.begin(), ids.end()) == ids.end()) << "point " << i;
  }
}

bool exists(const std::string& p) {
  FILE* f = std::fopen(p.c_str(), "rb");
  if (f) std::fclose(f);
  return f != nullptr;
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
  expectExact(
      {
          {0, 0, 1},
          {0, 0, 2}
  },
      30);  // k capped at n - 1
  expectExact(
      {
          {0, 0, 1},
          {0, 0, 2},
          {5, 5, 5}
  },
      2);
}
TEST(VoxelKnn, FarApartClustersNeedWideRings) {
  // Two tight blobs 2 m apart: queries in the small blob must reach across the empty grid.
  auto p = randomCloud(200, 5);
  for (int i = 0; i < 10; ++i) p.push_back({2.0f + 0.001f * float(i), 2.0f, 2.0f});
  expectExact(p, 30);
}
// ---- Adversarial clouds: the block search must stay exact where the cell size fits nobody ----------
TEST(VoxelKnn, ExactOnDenseClumpsInASparseVolume) {
  // Tight clumps (a few hundred points within 2 mm) inside a sparse volume: the cell size is set by the
  // clumps, so queries in the sparse part climb several levels.
  std::mt19937 rng(11);
  std::normal_distribution<float> clump(0.0f, 0.002f);
  std::uniform_real_distribution<float> u(-0.4f, 0.4f);
  std::vector<Point> p;
  for (int c = 0; c < 4; ++c) {
    const Point centre{u(rng), u(rng), 1.0f + u(rng)};
    for (int i = 0; i < 400; ++i) p.push_back({centre.x + clump(rng), centre.y + clump(rng), centre.z + clump(rng)});
  }
  for (int i = 0; i < 600; ++i) p.push_back({u(rng), u(rng), 1.0f + u(rng)});
  expectExact(p, 30);
}
TEST(VoxelKnn, ExactForFarIsolatedPoints) {
  // A surface with specks up to metres away, alone or in pairs: their k nearest lie across the grid.
  auto p = surfaceCloud(50, 12);
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  for (int i = 0; i < 30; ++i) {
    const Point q{u(rng), u(rng), 2.0f + u(rng)};
    p.push_back(q);
    if (i % 3 == 0) p.push_back({q.x + 1e-4f, q.y, q.z});
  }
  expectExact(p, 30);
}
TEST(VoxelKnn, ExactOnManyDuplicates) {
  // Several stacks of identical points (a saturated sensor repeats pixels): distance ties everywhere.
  std::vector<Point> p;
  for (int s = 0; s < 6; ++s)
    for (int i = 0; i < 45; ++i) p.push_back({0.01f * float(s), 0.0f, 0.5f});
  for (int i = 0; i < 100; ++i) p.push_back({0.002f * float(i), 0.003f, 0.5f});
  expectExact(p, 30);
  expectExact(p, 50);
}
TEST(VoxelKnn, ExactOnAxisAlignedAndTiltedPlanes) {
  // A regular grid on a plane (exact ties at the k-th distance) and the same plane tilted.
  std::vector<Point> flat, tilted;
  for (int v = 0; v < 60; ++v)
    for (int w = 0; w < 60; ++w) {
      const float x = 0.005f * float(w), y = 0.005f * float(v);
      flat.push_back({x, y, 0.6f});
      tilted.push_back({x, y, 0.6f + 0.7f * x + 0.2f * y});
    }
  expectExact(flat, 30);
  expectExact(tilted, 30);
}
TEST(VoxelKnn, ExactOnVeryUnevenDensity) {
  // A near surface sampled densely and a far one 60 times more sparsely (a ToF sees a hand at 0.3 m and
  // a wall at 2 m), plus a line of points (a cable): one cell size cannot suit all three.
  std::mt19937 rng(13);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Point> p;
  for (int i = 0; i < 3000; ++i) p.push_back({0.1f * u(rng), 0.1f * u(rng), 0.3f + 0.002f * u(rng)});
  for (int i = 0; i < 800; ++i) p.push_back({-1.0f + 2.0f * u(rng), -1.0f + 2.0f * u(rng), 2.0f});
  for (int i = 0; i < 200; ++i) p.push_back({0.5f, -0.5f + 0.005f * float(i), 1.0f});
  expectExact(p, 30);
}
TEST(VoxelKnn, ExactWhateverTheCellSize) {
  // The cell size is a tuning knob only: far too small or far too large cells give the same answer.
  const auto p = surfaceCloud(45, 14);
  for (float ppc : {0.5f, 3.0f, 200.0f, 5000.0f}) expectExact(p, 30, ppc);
}
TEST(VoxelKnn, ExactOnAThinCurvedShell) {
  // A half cylinder (a forearm) at camera range, sampled like a depth image.
  std::vector<Point> p;
  for (int a = 0; a < 90; ++a)
    for (int b = 0; b < 40; ++b) {
      const float t = 3.14159f * float(a) / 90.0f, z = 0.004f * float(b);
      p.push_back({0.04f * std::cos(t), 0.04f * std::sin(t), 0.35f + z});
    }
  expectExact(p, 30);
}

// ---- Real clouds (shared/data): PCL's bun0 scan and an SR305 depth frame of a hand before a body -------
TEST(VoxelKnn, ExactOnBun0) {
  const std::string path = std::string(BACKREACH_DATA_DIR) + "/pcl/bun0.pcd";
  if (!exists(path)) GTEST_SKIP() << "shared data missing: " << path;
  fw::io::PointCloud pc;
  fw::ErrorText err;
  ASSERT_EQ(fw::io::readPcd(path.c_str(), &pc, &err), fw::Status::Ok) << err.text;
  expectExact(pc.points, 30);
  expectExact(pc.points, 50);
}
TEST(VoxelKnn, ExactOnARealDepthFrame) {
  const std::string path = std::string(BACKREACH_DATA_DIR) + "/sr305-hands/20210326-230536/110.pgm";
  if (!exists(path)) GTEST_SKIP() << "shared data missing: " << path;
  fw::io::Image16 img;
  fw::ErrorText err;
  ASSERT_EQ(fw::io::readPgm(path.c_str(), &img, &err), fw::Status::Ok) << err.text;
  fw::io::DepthPlanes planes;
  // shared/data/sr305-hands/intrinsics.json: whole millimetres.
  ASSERT_EQ(fw::io::backProjectDepth(img, {476.007f, 476.007f, 313.683f, 242.755f}, 1.0f, &planes, &err),
            fw::Status::Ok);
  // Every second pixel each way: hand, forearm, body and their flying pixels, about 20,000 points.
  std::vector<Point> p;
  for (uint32_t v = 0; v < planes.height; v += 2)
    for (uint32_t u = 0; u < planes.width; u += 2) {
      const size_t i = size_t{v} * planes.width + u;
      if (planes.z[i] > 0 && p.size() < cfg::kTofPixels) p.push_back({planes.x[i], planes.y[i], planes.z[i]});
    }
  ASSERT_GT(p.size(), 5000u);
  expectExactSampled(p, 30, 61);
}

// ---- The outlier filter's sorted ranks against a plain per-point sort ------------------------------------
TEST(OutlierFilter, NetworkRanksMatchASort) {
  for (uint32_t k : {30u, 64u, 7u}) {
    const auto p = surfaceCloud(30, 15 + k);
    auto knn = std::make_unique<rt::VoxelKnn>();
    ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK), fw::Status::Ok);
    ASSERT_EQ(knn->build(p, k), fw::Status::Ok);
    const uint32_t k0 = k / 3;
    auto sor = std::make_unique<rt::OutlierFilter>();
    ASSERT_EQ(sor->reserve(cfg::kTofPixels), fw::Status::Ok);
    ASSERT_EQ(sor->run(knn->view(), k0, 0.1f), fw::Status::Ok);
    uint32_t kept = 0;
    for (uint32_t i = 0; i < knn->size(); ++i) {
      std::vector<float> d(knn->sqDistances(i).begin(), knn->sqDistances(i).end());
      std::sort(d.begin(), d.end());
      double s = 0;
      for (uint32_t j = k0; j < k; ++j) s += std::sqrt(double(d[j]));
      // The same conversions, square roots, order of additions and scale: equal bit for bit (k 30 and 7 also
      // cover the network without its padding, and the lists loaded eight ranks at a time and one by one).
      ASSERT_EQ(sor->meanDistance(i), float(s * (1.0 / double(k - k0)))) << "point " << i << " k " << k;
      kept += sor->inlier(i);
    }
    EXPECT_EQ(kept, sor->stats().kept);
    EXPECT_GT(kept, 0u);
    EXPECT_LT(kept, knn->size());
  }
}

TEST(VoxelKnn, DeterministicAcrossBuildsAndObjects) {
  // The same cloud gives bit-identical lists, in the same order, whatever was built before.
  const auto p = surfaceCloud(40, 16);
  auto a = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(a->reserve(cfg::kTofPixels, cfg::kMaxK), fw::Status::Ok);
  auto b = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(b->reserve(cfg::kTofPixels, cfg::kMaxK), fw::Status::Ok);
  ASSERT_EQ(a->build(p, 30), fw::Status::Ok);
  ASSERT_EQ(b->build(randomCloud(500, 17), 12), fw::Status::Ok);  // different history
  ASSERT_EQ(b->build(p, 30), fw::Status::Ok);
  for (uint32_t i = 0; i < a->size(); ++i) {
    ASSERT_TRUE(std::equal(a->neighbours(i).begin(), a->neighbours(i).end(), b->neighbours(i).begin()));
    ASSERT_TRUE(std::equal(a->sqDistances(i).begin(), a->sqDistances(i).end(), b->sqDistances(i).begin()));
  }
}
TEST(VoxelKnn, RejectsBadInput) {
  auto knn = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK), fw::Status::Ok);
  std::vector<Point> p = randomCloud(100, 6);
  EXPECT_EQ(knn->build(p, 0), fw::Status::InvalidArg);
  EXPECT_EQ(knn->build(p, cfg::kMaxK + 1), fw::Status::InvalidArg);
  p[7].y = NAN;
  EXPECT_EQ(knn->build(p, 10), fw::Status::InvalidArg);
  p[7].y = 3e38f;  // finite, but the span (and squared distances) would overflow
  p[8].y = -3e38f;
  EXPECT_EQ(knn->build(p, 10), fw::Status::InvalidArg);
  p[8].y = 0.0f;
  p[7].y = 2e6f;
  EXPECT_EQ(knn->build(p, 10), fw::Status::InvalidArg);
  p[7].y = 9e5f;  // a far speck within the span limit is fine
  EXPECT_EQ(knn->build(p, 10), fw::Status::Ok);
  std::vector<Point> big(cfg::kTofPixels + 1, Point{0, 0, 1});
  EXPECT_EQ(knn->build(big, 10), fw::Status::NoSpace);
  EXPECT_EQ(knn->build({}, 10), fw::Status::Ok);
  EXPECT_EQ(knn->size(), 0u);
}

}  // namespace
