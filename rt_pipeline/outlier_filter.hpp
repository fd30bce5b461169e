// Statistical outlier removal over the neighbour lists (step 6 of the method).
//
// D_i is the mean distance from p_i to its neighbours k0 .. k-1 (the nearest k0 are ignored), and p_i is
// kept iff D_i <= mean(D) + alpha * std(D). With k0 = 0 this is PCL's StatisticalOutlierRemoval exactly
// (its arithmetic is reproduced: per-point mean in double stored as float, D_i^2 formed in float, sums
// in double, sample standard deviation), checked against PCL's own asserted result on bun0.
#pragma once

#include <array>
#include <cstdint>

#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "rt_pipeline/voxel_knn.hpp"

namespace rt {

class OutlierFilter {
 public:
  struct Stats {
    double mean = 0, stddev = 0, threshold = 0;
    uint32_t kept = 0;
  };
  //! Marks inliers. InvalidArg when k0 >= the neighbour count.
  fw::Status run(const NeighbourView& knn, uint32_t k0, float alpha);
  //! Keeps every point (step disabled).
  void keepAll(uint32_t n);
  bool inlier(uint32_t i) const { return keep_[i] != 0; }
  const uint8_t* mask() const { return keep_.data(); }
  float meanDistance(uint32_t i) const { return dist_[i]; }
  const Stats& stats() const { return stats_; }

 private:
  std::array<float, cfg::kMaxPoints> dist_{};
  std::array<uint8_t, cfg::kMaxPoints> keep_{};
  Stats stats_{};
};

}  // namespace rt
