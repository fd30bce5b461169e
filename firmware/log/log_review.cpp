#include "firmware/log/log_review.hpp"

#include <algorithm>
#include <cstdio>
#include <map>

namespace fw::log {
namespace {

uint32_t median(std::vector<uint32_t>& v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

template <typename H>
void addHist(H& h, double ms) {
  for (size_t b = 0; b + 1 < kHistEdgesMs.size(); ++b)
    if (ms >= kHistEdgesMs[b] && ms < kHistEdgesMs[b + 1]) {
      ++h[b];
      return;
    }
}

}  // namespace

Review review(const std::vector<LogScan>& scans, uint32_t worst_n) {
  Review rv;
  rv.files = scans.size();
  // Stage names from the first valid header; records from files without one get generic names.
  uint32_t stage_count = 0;
  const LogHeader* hdr = nullptr;
  for (const LogScan& s : scans) {
    if (s.header_ok && !hdr) hdr = &s.header;
    for (const MissRecord& r : s.records) stage_count = std::max<uint32_t>(stage_count, r.stage_count);
    rv.bad_records += s.bad_records;
    rv.skipped_bytes += s.skipped_bytes;
    rv.trailing_bytes += s.trailing_bytes;
    rv.impossible_records += s.impossible_records;
    rv.problems.insert(rv.problems.end(), s.problems.begin(), s.problems.end());
  }
  if (hdr) {
    stage_count = std::max<uint32_t>(stage_count, hdr->stage_count);
    rv.period_ns = hdr->period_ns;
  }
  rv.stages.resize(stage_count);
  for (uint32_t i = 0; i < stage_count; ++i) {
    char name[32];
    if (hdr && i < hdr->stage_count) {
      rv.stages[i].name = hdr->names[i].data();
      rv.stages[i].budget_us = hdr->budget_us[i];
    } else {
      std::snprintf(name, sizeof name, "stage%u", i);
      rv.stages[i].name = name;
    }
  }

  std::map<int64_t, uint64_t> per_hour;
  std::vector<std::vector<uint32_t>> stage_times(stage_count);
  std::vector<uint32_t> frame_times;
  for (const LogScan& s : scans) {
    for (const MissRecord& r : s.records) {
      rv.all.push_back(r);
      ++rv.records;
      if (rv.first_wall_ns == 0 || r.t_wall_ns < rv.first_wall_ns) rv.first_wall_ns = r.t_wall_ns;
      rv.last_wall_ns = std::max(rv.last_wall_ns, r.t_wall_ns);
      const bool missed = r.flags & MissRecord::kMissed;
      if (missed) {
        ++rv.misses;
        ++per_hour[r.t_wall_ns / 3'600'000'000'000 * 3'600'000'000'000];
      } else {
        ++rv.overruns_only;
      }
      if (r.flags & MissRecord::kNoFrame) ++rv.no_frame;
      if (r.flags & MissRecord::kFault) ++rv.fault_records;
      if (r.faulted < stage_count) ++rv.stages[r.faulted].faulted;
      rv.dropped += r.dropped_before;
      rv.skipped_periods += r.skipped_periods;
      if (r.blamed < stage_count) {
        ++rv.stages[r.blamed].blamed;
        if (missed) ++rv.stages[r.blamed].blamed_misses;
      } else if (missed) {
        ++rv.unblamed;
      }
      for (uint32_t i = 0; i < r.stage_count && i < stage_count; ++i) {
        StageReview& st = rv.stages[i];
        const uint32_t us = r.stage_us[i];
        stage_times[i].push_back(us);
        st.max_us = std::max(st.max_us, us);
        if (st.budget_us && us > st.budget_us) ++st.over_budget;
        addHist(st.hist, us / 1000.0);
      }
      const int64_t ft = r.frameTimeUs();
      // Saturated: a plausible frame can last longer than uint32 microseconds (71 minutes).
      const uint32_t ftu = ft <= 0 ? 0u : ft >= int64_t{UINT32_MAX} ? UINT32_MAX : static_cast<uint32_t>(ft);
      frame_times.push_back(ftu);
      rv.frame_max_us = std::max(rv.frame_max_us, ftu);
      addHist(rv.frame_hist, ftu / 1000.0);
    }
  }
  for (uint32_t i = 0; i < stage_count; ++i) rv.stages[i].median_us = median(stage_times[i]);
  rv.frame_median_us = median(frame_times);
  rv.misses_per_hour.assign(per_hour.begin(), per_hour.end());
  rv.worst = rv.all;
  std::stable_sort(rv.worst.begin(), rv.worst.end(),
                   [](const MissRecord& a, const MissRecord& b) { return a.frameTimeUs() > b.frameTimeUs(); });
  if (rv.worst.size() > worst_n) rv.worst.resize(worst_n);
  return rv;
}

}  // namespace fw::log
