#include "rt_pipeline/clusterer.hpp"

#include <algorithm>
#include <cmath>

namespace rt {

uint32_t Clusterer::find(uint32_t i) {
  // Path halving: bounded by the tree height, which union-by-index keeps small in practice.
  while (parent_[i] != i) {
    parent_[i] = parent_[parent_[i]];
    i = parent_[i];
  }
  return i;
}

fw::Status Clusterer::reserve(uint32_t max_points) {
  if (max_points == 0 || max_points > cfg::kMaxFramePixels) return fw::Status::InvalidArg;
  FW_TRY(parent_.reserve(max_points));
  FW_TRY(label_.reserve(max_points));
  return size_.reserve(max_points);
}

void Clusterer::run(std::span<const Point> points, const NeighbourView& knn, const uint8_t* inlier, float tolerance_m,
                    uint32_t min_points, const Volume& volume, const hal::Pose& to_display) {
  const uint32_t n = static_cast<uint32_t>(points.size());
  FW_ASSERT(n <= parent_.size());  // the owner reserved for its largest cloud
  clusters_.clear();
  small_ = 0;
  for (uint32_t i = 0; i < n; ++i) parent_[i] = i;
  const float tol2 = tolerance_m * tolerance_m;
  const uint32_t k = knn.k;
  for (uint32_t i = 0; i < n; ++i) {
    if (inlier && !inlier[i]) continue;
    const auto nb = knn.neighbours(i);
    const auto d2 = knn.sqDistances(i);
    uint32_t a = find(i);  // the root of i's set, kept current across its links
    for (uint32_t j = 0; j < k; ++j) {
      const uint32_t o = nb[j];
      if (d2[j] > tol2 || parent_[o] == a || (inlier && !inlier[o])) continue;  // a is a root: o is linked
      const uint32_t b = find(o);
      if (a == b) continue;
      const uint32_t lo = std::min(a, b);
      parent_[std::max(a, b)] = lo;
      a = lo;
    }
  }
  for (uint32_t i = 0; i < n; ++i) size_[i] = 0;
  for (uint32_t i = 0; i < n; ++i)
    if (!inlier || inlier[i]) ++size_[find(i)];
  // Roots in index order get labels in order: deterministic. label_ of a root holds its cluster index.
  for (uint32_t i = 0; i < n; ++i) {
    label_[i] = kNone;
    if (parent_[i] != i || size_[i] == 0 || (inlier && !inlier[i])) continue;
    if (size_[i] < min_points) {
      ++small_;
      continue;
    }
    if (clusters_.push(ClusterInfo{})) label_[i] = static_cast<uint32_t>(clusters_.size() - 1);
  }
  const uint32_t m = static_cast<uint32_t>(clusters_.size());
  std::fill(sums_.begin(), sums_.begin() + m * 3, 0.0);
  for (uint32_t c = 0; c < m; ++c) {
    clusters_[c].min_z = INFINITY;
    clusters_[c].lo = {INFINITY, INFINITY, INFINITY};
    clusters_[c].hi = {-INFINITY, -INFINITY, -INFINITY};
  }
  for (uint32_t i = 0; i < n; ++i) {
    if (inlier && !inlier[i]) continue;
    const uint32_t root = find(i);
    const uint32_t c = label_[root];
    if (root != i) label_[i] = c;
    if (c == kNone) continue;
    const Point& p = points[i];
    ClusterInfo& ci = clusters_[c];
    ++ci.points;
    sums_[c * 3] += p.x;
    sums_[c * 3 + 1] += p.y;
    sums_[c * 3 + 2] += p.z;
    ci.min_z = std::min(ci.min_z, p.z);
    ci.lo = {std::min(ci.lo.x, p.x), std::min(ci.lo.y, p.y), std::min(ci.lo.z, p.z)};
    ci.hi = {std::max(ci.hi.x, p.x), std::max(ci.hi.y, p.y), std::max(ci.hi.z, p.z)};
    ci.in_volume += volume.contains(to_display.apply(p)) ? 1u : 0u;
  }
  for (uint32_t c = 0; c < m; ++c) {
    ClusterInfo& ci = clusters_[c];
    const double inv = 1.0 / ci.points;
    ci.centroid = {float(sums_[c * 3] * inv), float(sums_[c * 3 + 1] * inv), float(sums_[c * 3 + 2] * inv)};
    ci.centroid_range_m = hal::norm(ci.centroid);
  }
}

}  // namespace rt
