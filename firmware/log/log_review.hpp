// The maintainer's review of deadline-miss logs (`backreach log`): misses per hour, blame per stage, time
// histograms and the worst frames, over one or more scanned log files (a log and its rotated siblings).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "firmware/log/miss_log.hpp"

namespace fw::log {

//! Histogram edges (milliseconds) used for frame and stage times: [0,1) [1,2) ... [90,inf).
inline constexpr std::array<double, 9> kHistEdgesMs = {0, 1, 2, 5, 10, 20, 45, 90, 1e300};

struct StageReview {
  std::string name;
  uint32_t budget_us = 0;
  uint64_t blamed = 0;         //!< records that blame this stage (largest overrun)
  uint64_t blamed_misses = 0;  //!< ... of which the frame missed its deadline
  uint64_t over_budget = 0;    //!< records where this stage exceeded its budget
  uint64_t faulted = 0;        //!< records where this stage was the first to return a fault
  uint32_t max_us = 0;
  uint32_t median_us = 0;  //!< over the recorded frames
  std::array<uint64_t, kHistEdgesMs.size() - 1> hist{};
};

struct Review {
  uint64_t files = 0;
  uint64_t records = 0, misses = 0, overruns_only = 0, no_frame = 0;
  uint64_t fault_records = 0;  //!< records of frames where a stage returned a fault
  uint64_t dropped = 0;        //!< records the RT ring dropped (from dropped_before)
  uint64_t skipped_periods = 0;
  uint64_t bad_records = 0, skipped_bytes = 0, trailing_bytes = 0;
  uint64_t impossible_records = 0;  //!< whole records with impossible values (LogScan), not reviewed
  std::vector<std::string> problems;
  int64_t first_wall_ns = 0, last_wall_ns = 0;
  int64_t period_ns = 0;
  std::vector<std::pair<int64_t, uint64_t>> misses_per_hour;  //!< (UTC hour start, misses), ascending
  std::vector<StageReview> stages;
  uint64_t unblamed = 0;  //!< misses with no stage over budget (slack eaten by wake-up, preemption)
  std::array<uint64_t, kHistEdgesMs.size() - 1> frame_hist{};
  uint32_t frame_median_us = 0, frame_max_us = 0;
  std::vector<MissRecord> worst;  //!< slowest first
  std::vector<MissRecord> all;    //!< every record, in file order (for CSV)
};

//! `scans` in chronological order (oldest rotated file first). `worst_n` frames kept in `worst`.
Review review(const std::vector<LogScan>& scans, uint32_t worst_n);

}  // namespace fw::log
