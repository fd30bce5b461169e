// Clustering by mutual distance over the neighbour lists (step 7 of the method).
//
// Two inliers belong to one cluster when a chain of neighbour-list links no longer than the tolerance
// joins them. The neighbour lists of step 5 are reused, so no second spatial search is needed.
// Union-find with the smaller index as root keeps labels deterministic.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "firmware/base/fixed_vector.hpp"
#include "firmware/base/reserved_array.hpp"
#include "firmware/config/capacities.hpp"
#include "rt_pipeline/voxel_knn.hpp"

namespace rt {

struct ClusterInfo {
  uint32_t points = 0;
  Point centroid{};
  float centroid_range_m = 0;  //!< |centroid| from the camera
  float min_z = 0;
  uint32_t in_volume = 0;  //!< points inside the interaction volume (display coordinates)
  Point lo{}, hi{};        //!< the cluster's bounding box (camera coordinates)
  //! Its physical size: the bounding box's diagonal in metres, the same at any down-sampling stride.
  float sizeM() const { return hal::norm(hi - lo); }
};

class Clusterer {
 public:
  static constexpr uint32_t kNone = 0xFFFFFFFFu;
  //! Start-up only: buffers for up to `max_points` points. InvalidArg for 0 or above the ceiling.
  fw::Status reserve(uint32_t max_points);
  //! `inlier` may be null (all points); at most the reserved points (asserted). `volume`/`to_display` feed ClusterInfo::in_volume.
  void run(std::span<const Point> points, const NeighbourView& knn, const uint8_t* inlier, float tolerance_m,
           uint32_t min_points, const Volume& volume, const hal::Pose& to_display);
  std::span<const ClusterInfo> clusters() const { return clusters_.view(); }
  //! Cluster index of point i, or kNone (outlier, or in a cluster below min_points).
  uint32_t label(uint32_t i) const { return label_[i]; }
  const uint32_t* labels() const { return label_.data(); }
  uint32_t smallClusters() const { return small_; }
  uint32_t overflow() const { return clusters_.dropped(); }

 private:
  uint32_t find(uint32_t i);
  fw::ReservedArray<uint32_t> parent_;
  fw::ReservedArray<uint32_t> label_;
  fw::ReservedArray<uint32_t> size_;
  fw::FixedVector<ClusterInfo, cfg::kMaxClusters> clusters_;
  std::array<double, cfg::kMaxClusters * 3> sums_{};
  uint32_t small_ = 0;
};

}  // namespace rt
