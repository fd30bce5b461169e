#include "rt_pipeline/exec/executive.hpp"

namespace rt::exec {

Executive::Executive(const ExecutiveConfig& config, hal::Clock& clock) : config_(config), clock_(clock) {
  if (config_.period_ns <= 0) config_.period_ns = cfg::kFramePeriodNs;
}

uint8_t Executive::addStage(const char* name, int64_t budget_ns, StageFn fn, void* ctx) {
  if (!fn || !name || budget_ns < 0 || stage_count_ >= kMaxStages) return kNoStage;
  stages_[stage_count_] = Stage{name, budget_ns, fn, ctx};
  return static_cast<uint8_t>(stage_count_++);
}

uint8_t Executive::addReportedStage(const char* name, int64_t budget_ns) {
  // A reported slot belongs to the executive-run stage before it.
  if (!name || budget_ns < 0 || stage_count_ == 0 || stage_count_ >= kMaxStages) return kNoStage;
  stages_[stage_count_] = Stage{name, budget_ns, nullptr, nullptr};
  return static_cast<uint8_t>(stage_count_++);
}

fw::Status Executive::injectStall(const StageStall& s) {
  if (s.slot >= stage_count_ || s.duration_ns < 0 || s.repeat == 0 || (s.every != 0 && s.every < s.repeat))
    return fw::Status::InvalidArg;
  if (stall_count_ >= stalls_.size()) return fw::Status::NoSpace;
  stalls_[stall_count_++] = s;
  return fw::Status::Ok;
}

int64_t Executive::applyStalls(uint8_t slot, uint64_t frame) {
  int64_t total = 0;
  for (uint32_t i = 0; i < stall_count_; ++i) {
    const StageStall& s = stalls_[i];
    if (s.slot != slot || frame < s.frame) continue;
    if (s.every ? (frame - s.frame) % s.every < s.repeat : frame < s.frame + s.repeat) total += s.duration_ns;
  }
  if (total > 0) clock_.sleepUntilNs(clock_.nowNs() + total);
  return total;
}

void Executive::resetStats() {
  for (auto& s : stats_) s.reset();
  frame_time_.reset();
  wake_latency_.reset();
  latency_.reset();
  counters_ = ExecutiveCounters{};
}

const FrameRecord& Executive::runFrame(int64_t t_release_ns) {
  FrameContext fc;
  fc.frame = next_frame_++;
  fc.t_release_ns = t_release_ns;
  FrameRecord& r = last_;
  r = FrameRecord{};
  r.frame = fc.frame;
  r.t_release_ns = t_release_ns;
  r.t_deadline_ns = t_release_ns + config_.period_ns;
  r.stage_count = static_cast<uint8_t>(stage_count_);
  r.t_start_ns = clock_.nowNs();

  // Run the table. Each executive-run stage's own slot gets its measured time minus what it reported for
  // the reported slots that follow it.
  uint32_t i = 0;
  uint32_t frame_faults = 0;
  while (i < stage_count_) {
    const Stage& st = stages_[i];
    uint32_t end = i + 1;
    while (end < stage_count_ && !stages_[end].fn) ++end;
    const int64_t t0 = clock_.nowNs();
    const fw::Status status = st.fn(st.ctx, fc);
    if (status != fw::Status::Ok) {
      ++stats_[i].faults;
      stats_[i].last_fault = status;
      ++counters_.stage_faults;
      if (frame_faults++ == 0) r.faulted = static_cast<uint8_t>(i);
    }
    (void)applyStalls(static_cast<uint8_t>(i), fc.frame);
    for (uint32_t j = i + 1; j < end; ++j)
      fc.report(static_cast<uint8_t>(j), applyStalls(static_cast<uint8_t>(j), fc.frame));
    const int64_t measured = clock_.nowNs() - t0;
    int64_t reported = 0;
    for (uint32_t j = i + 1; j < end; ++j) {
      r.stage_ns[j] = fc.reported_ns[j];
      reported += fc.reported_ns[j];
    }
    r.stage_ns[i] = measured > reported ? measured - reported : 0;
    i = end;
  }
  r.t_end_ns = clock_.nowNs();
  if (frame_faults) {
    ++counters_.fault_frames;
    r.flags |= FrameRecord::kFault;
  }

  // Figures and blame.
  int64_t worst_over = 0;
  for (uint32_t s = 0; s < stage_count_; ++s) {
    stats_[s].time.add(r.stage_ns[s]);
    const int64_t over = r.stage_ns[s] - stages_[s].budget_ns;
    if (over > 0) {
      ++stats_[s].overruns;
      r.flags |= FrameRecord::kOverrun;
      if (over > worst_over) {
        worst_over = over;
        r.blamed = static_cast<uint8_t>(s);
      }
    }
  }
  if (r.t_end_ns > r.t_deadline_ns) r.flags |= FrameRecord::kMissed;
  r.t_capture_ns = fc.have_frame ? fc.t_capture_ns : 0;
  r.point_budget = fc.point_budget;
  r.sensor_age_ns = fc.have_frame ? fc.sensor_age_ns : 0;
  if (!fc.have_frame) {
    r.flags |= FrameRecord::kNoFrame;
    ++counters_.no_frame;
  }
  if (fc.have_frame && fc.t_publish_ns > 0) {
    r.latency_ns = fc.t_publish_ns - fc.t_capture_ns;
    latency_.add(r.latency_ns);
  }
  frame_time_.add(r.t_end_ns - r.t_release_ns);
  wake_latency_.add(r.t_start_ns - r.t_release_ns);
  ++counters_.frames;
  if (r.flags & FrameRecord::kMissed) ++counters_.misses;
  if (r.flags & FrameRecord::kOverrun) ++counters_.overrun_frames;
  return r;
}

void Executive::run(uint64_t frames, int64_t first_release_ns) {
  stop_.store(false, std::memory_order_relaxed);
  int64_t release = first_release_ns >= 0 ? first_release_ns : clock_.nowNs();
  for (uint64_t n = 0; frames == 0 || n < frames; ++n) {
    if (stop_.load(std::memory_order_relaxed)) break;
    if (config_.paced) {
      clock_.sleepUntilNs(release);
    } else {
      if (source_ && !source_(source_ctx_, next_frame_)) break;
      release = clock_.nowNs();
    }
    FrameRecord& r = last_;
    runFrame(release);
    // Next release: one period on; after a miss, the first boundary of the grid still ahead (no burst).
    int64_t next = release + config_.period_ns;
    if (config_.paced) {
      const int64_t now = clock_.nowNs();
      if (now > next) {
        const int64_t behind = (now - next) / config_.period_ns + 1;
        next += behind * config_.period_ns;
        r.skipped_periods = static_cast<uint32_t>(behind);
        counters_.skipped_periods += static_cast<uint64_t>(behind);
      }
    }
    if (sink_ && (r.flags & (FrameRecord::kMissed | FrameRecord::kOverrun))) {
      ++counters_.records;
      r.dropped_before = pending_drops_;
      if (sink_->push(r)) {
        pending_drops_ = 0;
      } else {
        ++counters_.records_dropped;
        ++pending_drops_;
      }
    }
    release = next;
  }
}

}  // namespace rt::exec
