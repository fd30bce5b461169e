// Per-stage timing statistics with fixed memory: count, min, max, mean, overruns, and quantiles (median,
// p99) read from a log-linear histogram: 1 us resolution below 4.096 ms, 16 us below 65.5 ms, 256 us
// below 1.05 s, then one overflow bucket. Quantiles are the lower edge of their bucket, so they are
// exact below 4 ms and within 0.4% above; min and max are exact.
#pragma once

#include <array>
#include <cstdint>

#include "firmware/base/status.hpp"

namespace rt::exec {

class TimeHistogram {
 public:
  static constexpr uint32_t kFineUs = 4096;
  static constexpr uint32_t kMidUs = 65536;
  static constexpr uint32_t kCoarseUs = 1u << 20;
  static constexpr uint32_t kBuckets = kFineUs + (kMidUs - kFineUs) / 16 + (kCoarseUs - kMidUs) / 256 + 1;

  void add(int64_t ns);
  void reset();
  uint64_t count() const { return count_; }
  int64_t minNs() const { return count_ ? min_ns_ : 0; }
  int64_t maxNs() const { return count_ ? max_ns_ : 0; }
  double meanNs() const { return count_ ? static_cast<double>(sum_ns_) / static_cast<double>(count_) : 0.0; }
  //! The q-quantile (0 < q <= 1) in nanoseconds: the smallest bucket edge with at least q of the samples at
  //! or below it; 0 with no samples.
  int64_t quantileNs(double q) const;
  //! Bucket index of a value, and the lower edge of a bucket (for histograms in reports).
  static uint32_t bucketOf(int64_t ns);
  static int64_t bucketLowNs(uint32_t b);

 private:
  std::array<uint32_t, kBuckets> buckets_{};
  uint64_t count_ = 0;
  int64_t min_ns_ = 0, max_ns_ = 0;
  int64_t sum_ns_ = 0;
};

//! One stage's figures: its histogram and how often it ran over its budget.
struct StageStats {
  TimeHistogram time;
  uint64_t overruns = 0;
  uint64_t faults = 0;  //!< runs that returned a status other than Ok
  fw::Status last_fault = fw::Status::Ok;
  void reset() {
    time.reset();
    overruns = 0;
    faults = 0;
    last_fault = fw::Status::Ok;
  }
};

}  // namespace rt::exec
