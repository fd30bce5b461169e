// Statistical outlier removal over the neighbour lists (step 6 of the method).
//
// D_i is the mean distance from p_i to its neighbours k0 .. k-1 (the nearest k0 are ignored), and p_i is
// kept iff D_i <= mean(D) + alpha * std(D). With k0 = 0 this is PCL's StatisticalOutlierRemoval exactly
// (its arithmetic is reproduced: per-point mean in double stored as float, D_i^2 formed in float, sums
// in double, sample standard deviation), checked against PCL's own asserted result on bun0. With k0 > 0
// the unordered lists are sorted by a branch-free sorting network, eight lists side by side, and the
// distances of ranks k0 .. k-1 averaged.
#pragma once

#include <array>
#include <cstdint>

#include "firmware/base/reserved_array.hpp"
#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "rt_pipeline/voxel_knn.hpp"
#include "rt_pipeline/worker_pool.hpp"

namespace rt {

class OutlierFilter {
 public:
  static constexpr uint32_t kMaxNetwork = 543;  //!< compare-exchanges of the 64-element sorting network
  struct Stats {
    double mean = 0, stddev = 0, threshold = 0;
    uint32_t kept = 0;
  };
  //! Start-up only: buffers for up to `max_points` points. InvalidArg for 0 or above the ceiling.
  fw::Status reserve(uint32_t max_points);
  //! Marks inliers. InvalidArg when k0 >= the neighbour count, NoSpace above the reserved points.
  fw::Status run(const NeighbourView& knn, uint32_t k0, float alpha);
  //! Keeps every point (step disabled).
  void keepAll(uint32_t n);
  bool inlier(uint32_t i) const { return keep_[i] != 0; }
  const uint8_t* mask() const { return keep_.data(); }
  float meanDistance(uint32_t i) const { return dist_[i]; }
  const Stats& stats() const { return stats_; }
  //! Start-up only: the per-point statistics split over `pool` (null: this thread only), each run waiting
  //! at most `timeout_ns` for the workers (run() then returns Timeout, the stage fault). The results are
  //! bit-identical whatever the pool's size.
  void setPool(WorkerPool* pool, int64_t timeout_ns) {
    pool_ = pool;
    pool_timeout_ns_ = timeout_ns;
  }

 private:
  void distances(const NeighbourView& knn, uint32_t k0, uint32_t begin, uint32_t end);
  static void distanceJob(void* ctx, uint32_t begin, uint32_t end);
  WorkerPool* pool_ = nullptr;
  int64_t pool_timeout_ns_ = 0;
  fw::ReservedArray<float> dist_;
  fw::ReservedArray<uint8_t> keep_;
  Stats stats_{};
  //! Sorting network for lists of net_k_ entries (over the next power of two, its padding left out).
  std::array<std::array<uint8_t, 2>, kMaxNetwork> net_{};
  uint32_t net_size_ = 0;
  uint32_t net_k_ = 0;
};

}  // namespace rt
