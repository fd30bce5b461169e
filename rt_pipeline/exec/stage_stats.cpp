#include "rt_pipeline/exec/stage_stats.hpp"

#include <algorithm>
#include <cmath>

namespace rt::exec {

uint32_t TimeHistogram::bucketOf(int64_t ns) {
  const int64_t us = ns > 0 ? ns / 1000 : 0;
  if (us < kFineUs) return static_cast<uint32_t>(us);
  if (us < kMidUs) return kFineUs + static_cast<uint32_t>((us - kFineUs) / 16);
  if (us < kCoarseUs) return kFineUs + (kMidUs - kFineUs) / 16 + static_cast<uint32_t>((us - kMidUs) / 256);
  return kBuckets - 1;
}

int64_t TimeHistogram::bucketLowNs(uint32_t b) {
  constexpr uint32_t kMidStart = kFineUs;
  constexpr uint32_t kCoarseStart = kFineUs + (kMidUs - kFineUs) / 16;
  int64_t us;
  if (b < kMidStart) us = b;
  else if (b < kCoarseStart) us = kFineUs + int64_t{b - kMidStart} * 16;
  else if (b < kBuckets - 1) us = kMidUs + int64_t{b - kCoarseStart} * 256;
  else us = kCoarseUs;
  return us * 1000;
}

void TimeHistogram::add(int64_t ns) {
  if (ns < 0) ns = 0;
  ++buckets_[bucketOf(ns)];
  if (count_ == 0 || ns < min_ns_) min_ns_ = ns;
  if (count_ == 0 || ns > max_ns_) max_ns_ = ns;
  sum_ns_ += ns;
  ++count_;
}

void TimeHistogram::reset() {
  buckets_.fill(0);
  count_ = 0;
  min_ns_ = max_ns_ = sum_ns_ = 0;
}

int64_t TimeHistogram::quantileNs(double q) const {
  if (count_ == 0) return 0;
  q = std::clamp(q, 0.0, 1.0);
  const uint64_t rank = std::max<uint64_t>(1, static_cast<uint64_t>(std::ceil(q * static_cast<double>(count_))));
  uint64_t seen = 0;
  for (uint32_t b = 0; b < kBuckets; ++b) {
    seen += buckets_[b];
    if (seen >= rank) return std::clamp(bucketLowNs(b), min_ns_, max_ns_);
  }
  return max_ns_;
}

}  // namespace rt::exec
