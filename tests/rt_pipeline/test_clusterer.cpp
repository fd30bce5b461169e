// rt::Clusterer (step 7): clusters are the chains of neighbour links no longer than the tolerance, over the
// inliers; labels are deterministic (clusters numbered by their smallest point index); clusters below the
// minimum size are counted, not reported; sizes, centroids, min_z and in_volume follow from the members.
// The neighbour lists are computed here by brute force, so the test does not depend on the voxel search.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "rt_pipeline/clusterer.hpp"

namespace {

using rt::Clusterer;
using rt::Point;

//! Exact k nearest neighbours (the point itself excluded), as the voxel search hands them over. Fixed
//! storage: the clouds here are small.
struct BruteKnn {
  static constexpr uint32_t kMaxN = 32, kMaxK = 4;
  std::array<uint32_t, kMaxN * kMaxK> idx{};
  std::array<float, kMaxN * kMaxK> d2{};
  rt::NeighbourView view;
  BruteKnn(const std::vector<Point>& pts, uint32_t k) {
    const uint32_t n = static_cast<uint32_t>(pts.size());
    EXPECT_TRUE(n <= kMaxN && k <= kMaxK && k < n);
    for (uint32_t i = 0; i < n && n <= kMaxN && k <= kMaxK; ++i) {
      auto dist2 = [&](uint32_t j) {
        const float dx = pts[i].x - pts[j].x, dy = pts[i].y - pts[j].y, dz = pts[i].z - pts[j].z;
        return dx * dx + dy * dy + dz * dz;
      };
      std::array<uint32_t, kMaxN> order{};
      uint32_t m = 0;
      for (uint32_t j = 0; j < n; ++j)
        if (j != i) order[m++] = j;
      std::stable_sort(order.begin(), order.begin() + m, [&](uint32_t x, uint32_t y) { return dist2(x) < dist2(y); });
      for (uint32_t j = 0; j < k; ++j) {
        idx[i * k + j] = order[j];
        d2[i * k + j] = dist2(order[j]);
      }
    }
    view = {n, k, idx.data(), d2.data()};
  }
};

//! Points [at, at + count) of `pts` (sized already): 1 cm apart along x from `start`.
void setLine(std::vector<Point>& pts, uint32_t at, Point start, uint32_t count) {
  for (uint32_t i = 0; i < count; ++i) pts.at(at + i) = {start.x + 0.01f * static_cast<float>(i), start.y, start.z};
}

rt::Volume everywhere() {
  rt::Volume v;
  v.min = {-10, -10, -10};
  v.max = {10, 10, 10};
  return v;
}

TEST(Clusterer, ReserveRefusesZeroAndAboveTheCeiling) {
  Clusterer c;
  EXPECT_EQ(c.reserve(0), fw::Status::InvalidArg);
  EXPECT_EQ(c.reserve(cfg::kMaxFramePixels + 1), fw::Status::InvalidArg);
  EXPECT_EQ(c.reserve(100), fw::Status::Ok);
}

TEST(Clusterer, ChainsWithinTheToleranceAreOneClusterAndGapsSplitThem) {
  // Three lines along x: A (12 points at z 0.5), B (8 points, 10 cm beyond A's end), C (3 points, far).
  std::vector<Point> pts(23);
  setLine(pts, 0, {0.0f, 0.0f, 0.5f}, 12);
  setLine(pts, 12, {0.21f, 0.0f, 0.4f}, 8);
  setLine(pts, 20, {1.0f, 1.0f, 1.0f}, 3);
  BruteKnn knn(pts, 4);
  Clusterer c;
  ASSERT_EQ(c.reserve(static_cast<uint32_t>(pts.size())), fw::Status::Ok);
  c.run(pts, knn.view, nullptr, 0.015f, 5, everywhere(), hal::Pose{});
  ASSERT_EQ(c.clusters().size(), 2u);  // C (3 points) is below min_points 5
  EXPECT_EQ(c.smallClusters(), 1u);
  EXPECT_EQ(c.clusters()[0].points, 12u);  // numbered by smallest member index: A first
  EXPECT_EQ(c.clusters()[1].points, 8u);
  for (uint32_t i = 0; i < 12; ++i) EXPECT_EQ(c.label(i), 0u) << i;
  for (uint32_t i = 12; i < 20; ++i) EXPECT_EQ(c.label(i), 1u) << i;
  for (uint32_t i = 20; i < 23; ++i) EXPECT_EQ(c.label(i), Clusterer::kNone) << i;
  // Centroid: the members' mean; min_z; every member inside the volume.
  EXPECT_NEAR(c.clusters()[0].centroid.x, 0.055f, 1e-6f);
  EXPECT_NEAR(c.clusters()[0].centroid.z, 0.5f, 1e-6f);
  EXPECT_NEAR(c.clusters()[0].centroid_range_m, std::hypot(0.055f, 0.5f), 1e-6f);
  EXPECT_FLOAT_EQ(c.clusters()[1].min_z, 0.4f);
  EXPECT_EQ(c.clusters()[0].in_volume, 12u);
  EXPECT_EQ(c.overflow(), 0u);

  // A tolerance below the spacing links nothing: every point is its own (too small) set.
  c.run(pts, knn.view, nullptr, 0.009f, 1, everywhere(), hal::Pose{});
  EXPECT_EQ(c.clusters().size(), pts.size());
}

TEST(Clusterer, AnOutlierInTheMiddleOfAChainSplitsIt) {
  std::vector<Point> pts(21);
  setLine(pts, 0, {0.0f, 0.0f, 0.5f}, 21);
  BruteKnn knn(pts, 2);  // inside the chain: the points 1 cm either side
  std::array<uint8_t, 21> inlier;
  inlier.fill(1);
  inlier[10] = 0;
  Clusterer c;
  ASSERT_EQ(c.reserve(static_cast<uint32_t>(pts.size())), fw::Status::Ok);
  c.run(pts, knn.view, inlier.data(), 0.015f, 1, everywhere(), hal::Pose{});
  ASSERT_EQ(c.clusters().size(), 2u);
  EXPECT_EQ(c.clusters()[0].points, 10u);
  EXPECT_EQ(c.clusters()[1].points, 10u);
  EXPECT_EQ(c.label(10), Clusterer::kNone);  // the outlier belongs to no cluster
  EXPECT_EQ(c.label(9), 0u);
  EXPECT_EQ(c.label(11), 1u);
  // Without the mask the chain is whole again.
  c.run(pts, knn.view, nullptr, 0.015f, 1, everywhere(), hal::Pose{});
  ASSERT_EQ(c.clusters().size(), 1u);
  EXPECT_EQ(c.clusters()[0].points, 21u);
}

TEST(Clusterer, LabelsDoNotDependOnTheOrderOfTheLinks) {
  // The same two groups, the points listed in two interleavings: each point's cluster is the same set, and
  // the cluster holding the smallest index is numbered 0 in both.
  std::vector<Point> a(20), b(20);
  setLine(a, 0, {0.0f, 0.0f, 0.5f}, 10);
  setLine(a, 10, {0.5f, 0.0f, 0.5f}, 10);
  for (uint32_t i = 0; i < 10; ++i) {
    b.at(2 * i) = a.at(10 + i);
    b.at(2 * i + 1) = a.at(i);
  }
  BruteKnn ka(a, 3), kb(b, 3);
  Clusterer ca, cb;
  ASSERT_EQ(ca.reserve(20), fw::Status::Ok);
  ASSERT_EQ(cb.reserve(20), fw::Status::Ok);
  ca.run(a, ka.view, nullptr, 0.015f, 1, everywhere(), hal::Pose{});
  cb.run(b, kb.view, nullptr, 0.015f, 1, everywhere(), hal::Pose{});
  ASSERT_EQ(ca.clusters().size(), 2u);
  ASSERT_EQ(cb.clusters().size(), 2u);
  for (uint32_t i = 0; i < 10; ++i) {
    EXPECT_EQ(ca.label(i), 0u);
    EXPECT_EQ(ca.label(10 + i), 1u);
    EXPECT_EQ(cb.label(2 * i), 0u);  // b[0] is a[10]: its group is cluster 0 in b
    EXPECT_EQ(cb.label(2 * i + 1), 1u);
  }
}

TEST(Clusterer, InVolumeCountsMembersInsideTheVolumeInDisplayCoordinates) {
  std::vector<Point> pts(10);
  setLine(pts, 0, {0.0f, 0.0f, 0.5f}, 10);  // x 0.00 .. 0.09
  BruteKnn knn(pts, 2);
  rt::Volume v;
  v.min = {-1.0f, -1.0f, -1.0f};
  v.max = {1.045f, 1.0f, 1.0f};  // after the shift below: x 1.00 .. 1.09, five inside
  hal::Pose shift;
  shift.t = {1.0f, 0.0f, 0.0f};
  Clusterer c;
  ASSERT_EQ(c.reserve(10), fw::Status::Ok);
  c.run(pts, knn.view, nullptr, 0.015f, 1, v, shift);
  ASSERT_EQ(c.clusters().size(), 1u);
  EXPECT_EQ(c.clusters()[0].in_volume, 5u);
  EXPECT_EQ(c.clusters()[0].points, 10u);
}

}  // namespace
