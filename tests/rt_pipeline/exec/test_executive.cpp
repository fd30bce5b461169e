// The executive on a fake clock: stage timing, budgets and blame, deadline misses, re-anchoring without a
// burst, injected stalls, the record sink, unpaced runs, and the statistics' histogram.
#include <gtest/gtest.h>

#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "rt_pipeline/exec/executive.hpp"
#include "rt_pipeline/exec/rt_thread.hpp"

#include <cerrno>
#include <string>

namespace {

using rt::exec::Executive;
using rt::exec::FrameContext;
using rt::exec::FrameRecord;
constexpr int64_t kMs = 1'000'000;

// A stage that takes `cost` ms on the manual clock (more on frames listed in `slow`).
struct Work {
  drv::ManualClock* clock;
  int64_t cost_ns;
  int64_t slow_frame = -1;
  int64_t slow_ns = 0;
  // For a stage that reports a sub-stage: the slot and the part of the cost it reports.
  uint8_t sub_slot = rt::exec::kNoStage;
  int64_t sub_ns = 0;
  // Frames on which the stage returns a fault (every `fail_every` frames from `fail_from`; 0: never).
  uint64_t fail_from = 0, fail_every = 0;
  static fw::Status run(void* ctx, FrameContext& fc) {
    auto* w = static_cast<Work*>(ctx);
    int64_t c = w->cost_ns;
    if (static_cast<int64_t>(fc.frame) == w->slow_frame) c += w->slow_ns;
    w->clock->advanceNs(c);
    if (w->sub_slot != rt::exec::kNoStage) w->clock->advanceNs(w->sub_ns), fc.report(w->sub_slot, w->sub_ns);
    fc.have_frame = true;
    fc.t_capture_ns = fc.t_release_ns - 2 * kMs;
    fc.sensor_age_ns = 2 * kMs;
    if (w->fail_every && fc.frame >= w->fail_from && (fc.frame - w->fail_from) % w->fail_every == 0)
      return fw::Status::BadData;
    return fw::Status::Ok;
  }
};

struct Publish {
  drv::ManualClock* clock;
  static fw::Status run(void* ctx, FrameContext& fc) {
    auto* p = static_cast<Publish*>(ctx);
    p->clock->advanceNs(kMs / 2);
    fc.t_publish_ns = p->clock->nowNs();
    return fw::Status::Ok;
  }
};

struct Sink final : rt::exec::RecordSink {
  std::vector<FrameRecord> got;
  size_t capacity = 1000;
  bool push(const FrameRecord& r) override {
    if (got.size() >= capacity) return false;
    got.push_back(r);
    return true;
  }
};

// A last stage that notes each frame's release time.
struct ReleaseProbe {
  std::vector<int64_t> releases;
  static fw::Status run(void* ctx, FrameContext& fc) {
    static_cast<ReleaseProbe*>(ctx)->releases.push_back(fc.t_release_ns);
    return fw::Status::Ok;
  }
};

// acquire (1 ms, budget 2) -> detect (own 1 ms, budget 2; reports knn 5 ms, budget 10) -> publish (0.5, budget 1)
struct Fixture {
  drv::ManualClock clock{1'000 * kMs};
  Work acquire{&clock, 1 * kMs};
  Work detect{&clock, 1 * kMs};
  Publish publish{&clock};
  Sink sink;
  Executive exec{rt::exec::ExecutiveConfig{}, clock};
  uint8_t s_acq, s_det, s_knn, s_pub;
  Fixture() {
    s_acq = exec.addStage("acquire", 2 * kMs, &Work::run, &acquire);
    s_det = exec.addStage("detect", 2 * kMs, &Work::run, &detect);
    s_knn = exec.addReportedStage("knn", 10 * kMs);
    s_pub = exec.addStage("publish", 1 * kMs, &Publish::run, &publish);
    detect.sub_slot = s_knn;
    detect.sub_ns = 5 * kMs;
    exec.setSink(&sink);
  }
};

TEST(Executive, TimesEveryStageAndReportsSubStages) {
  Fixture f;
  ASSERT_EQ(f.exec.stageCount(), 4u);
  f.exec.run(10);
  EXPECT_EQ(f.exec.counters().frames, 10u);
  EXPECT_EQ(f.exec.counters().misses, 0u);
  EXPECT_EQ(f.exec.counters().overrun_frames, 0u);
  EXPECT_TRUE(f.sink.got.empty());
  EXPECT_EQ(f.exec.stageStats(f.s_acq).time.quantileNs(0.5), 1 * kMs);
  EXPECT_EQ(f.exec.stageStats(f.s_det).time.quantileNs(0.5), 1 * kMs);  // its own part only
  EXPECT_EQ(f.exec.stageStats(f.s_knn).time.quantileNs(0.5), 5 * kMs);
  EXPECT_EQ(f.exec.stageStats(f.s_pub).time.maxNs(), kMs / 2);
  EXPECT_EQ(f.exec.frameTime().quantileNs(0.5), 7 * kMs + kMs / 2);
  // capture is 2 ms before release; publish at 7.5 ms after it
  EXPECT_EQ(f.exec.latency().quantileNs(0.5), 9 * kMs + kMs / 2);
}

TEST(Executive, EachStagesFaultsAreCountedAndTheFrameGoesOn) {
  Fixture f;
  f.detect.fail_from = 3;
  f.detect.fail_every = 4;  // frames 3, 7, 11, 15, 19 of 20
  f.exec.run(20);
  EXPECT_EQ(f.exec.counters().frames, 20u);
  EXPECT_EQ(f.exec.stageStats(f.s_det).faults, 5u);
  EXPECT_EQ(f.exec.stageStats(f.s_det).last_fault, fw::Status::BadData);
  EXPECT_EQ(f.exec.stageStats(f.s_acq).faults, 0u);
  EXPECT_EQ(f.exec.stageStats(f.s_pub).faults, 0u);
  EXPECT_EQ(f.exec.counters().stage_faults, 5u);
  EXPECT_EQ(f.exec.counters().fault_frames, 5u);
  // The stage after the faulty one still ran every frame.
  EXPECT_EQ(f.exec.stageStats(f.s_pub).time.count(), 20u);
  f.exec.resetStats();
  EXPECT_EQ(f.exec.stageStats(f.s_det).faults, 0u);
  EXPECT_EQ(f.exec.counters().stage_faults, 0u);
}

TEST(Executive, PacedFramesAreReleasedOnTheGrid) {
  Fixture f;
  const int64_t t0 = f.clock.nowNs();
  ReleaseProbe probe;
  ASSERT_NE(f.exec.addStage("probe", kMs, &ReleaseProbe::run, &probe), rt::exec::kNoStage);
  const std::vector<int64_t>& releases = probe.releases;
  f.exec.run(5);
  ASSERT_EQ(releases.size(), 5u);
  for (size_t i = 0; i < releases.size(); ++i) EXPECT_EQ(releases[i], t0 + static_cast<int64_t>(i) * 45 * kMs);
}

TEST(Executive, OverrunIsBlamedOnTheStageThatRanOver) {
  Fixture f;
  f.acquire.slow_frame = 3;
  f.acquire.slow_ns = 4 * kMs;  // 5 ms against a 2 ms budget: an overrun, not a miss
  f.exec.run(6);
  ASSERT_EQ(f.sink.got.size(), 1u);
  const FrameRecord& r = f.sink.got[0];
  EXPECT_EQ(r.frame, 3u);
  EXPECT_EQ(r.blamed, f.s_acq);
  EXPECT_EQ(r.flags & FrameRecord::kOverrun, FrameRecord::kOverrun);
  EXPECT_EQ(r.flags & FrameRecord::kMissed, 0);
  EXPECT_EQ(r.stage_ns[f.s_acq], 5 * kMs);
  EXPECT_EQ(r.stage_ns[f.s_knn], 5 * kMs);
  EXPECT_EQ(f.exec.stageStats(f.s_acq).overruns, 1u);
  EXPECT_EQ(f.exec.counters().misses, 0u);
}

TEST(Executive, MissReanchorsOnTheGridWithoutBurst) {
  Fixture f;
  const int64_t t0 = f.clock.nowNs();
  f.detect.slow_frame = 2;
  f.detect.slow_ns = 100 * kMs;  // frame 2 runs ~107.5 ms: it ends after releases 3 and 4 would have come
  ReleaseProbe probe;
  ASSERT_NE(f.exec.addStage("probe", kMs, &ReleaseProbe::run, &probe), rt::exec::kNoStage);
  const std::vector<int64_t>& releases = probe.releases;
  f.exec.run(6);
  ASSERT_EQ(releases.size(), 6u);
  // Frame 2 released at t0+90 ms ends at t0+197.5 ms: the boundaries at 135 and 180 ms are skipped, frame 3
  // is released at 225 ms (on the original grid), and later frames follow one period apart.
  const std::vector<int64_t> want = {0, 45, 90, 225, 270, 315};
  for (size_t i = 0; i < want.size(); ++i) EXPECT_EQ(releases[i] - t0, want[i] * kMs) << "frame " << i;
  EXPECT_EQ(f.exec.counters().misses, 1u);
  EXPECT_EQ(f.exec.counters().skipped_periods, 2u);
  ASSERT_EQ(f.sink.got.size(), 1u);
  EXPECT_EQ(f.sink.got[0].frame, 2u);
  EXPECT_EQ(f.sink.got[0].flags & FrameRecord::kMissed, FrameRecord::kMissed);
  EXPECT_EQ(f.sink.got[0].blamed, f.s_det);
  EXPECT_EQ(f.sink.got[0].skipped_periods, 2u);
}

TEST(Executive, InjectedStallOnAReportedStageIsBlamedOnIt) {
  Fixture f;
  ASSERT_EQ(f.exec.injectStall({f.s_knn, 4, 40 * kMs, 2}), fw::Status::Ok);
  f.exec.run(8);
  ASSERT_EQ(f.sink.got.size(), 2u);  // frames 4 and 5, nothing else
  for (int i = 0; i < 2; ++i) {
    const FrameRecord& r = f.sink.got[static_cast<size_t>(i)];
    EXPECT_EQ(r.frame, 4u + static_cast<uint64_t>(i));
    EXPECT_EQ(r.blamed, f.s_knn);
    EXPECT_EQ(r.stage_ns[f.s_knn], 45 * kMs);
    EXPECT_EQ(r.stage_ns[f.s_det], 1 * kMs);                          // the caller's own time is unchanged
    EXPECT_EQ(r.flags & FrameRecord::kMissed, FrameRecord::kMissed);  // 52.5 ms > 45 ms
  }
  EXPECT_EQ(f.exec.stageStats(f.s_knn).overruns, 2u);
  EXPECT_EQ(f.exec.stageStats(f.s_det).overruns, 0u);
}

TEST(Executive, BadStagesAndStallsAreRefused) {
  drv::ManualClock clock;
  Executive e{rt::exec::ExecutiveConfig{}, clock};
  EXPECT_EQ(e.addReportedStage("orphan", kMs), rt::exec::kNoStage);  // nothing before it to report it
  EXPECT_EQ(e.addStage("null", kMs, nullptr, nullptr), rt::exec::kNoStage);
  Work w{&clock, kMs};
  EXPECT_EQ(e.addStage("neg", -1, &Work::run, &w), rt::exec::kNoStage);
  EXPECT_EQ(e.injectStall({0, 0, kMs, 1}), fw::Status::InvalidArg);  // no such stage yet
  for (uint32_t i = 0; i < rt::exec::kMaxStages; ++i)
    EXPECT_NE(e.addStage("s", kMs, &Work::run, &w), rt::exec::kNoStage);
  EXPECT_EQ(e.addStage("one too many", kMs, &Work::run, &w), rt::exec::kNoStage);
  EXPECT_EQ(e.injectStall({0, 0, -5, 1}), fw::Status::InvalidArg);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(e.injectStall({0, 0, kMs, 1}), fw::Status::Ok);
  EXPECT_EQ(e.injectStall({0, 0, kMs, 1}), fw::Status::NoSpace);
}

TEST(Executive, AFullSinkCountsDropsAndNeverBlocks) {
  Fixture f;
  f.sink.capacity = 2;
  ASSERT_EQ(f.exec.injectStall({f.s_pub, 0, 2 * kMs, 5}), fw::Status::Ok);
  f.exec.run(6);
  EXPECT_EQ(f.exec.counters().records, 5u);
  EXPECT_EQ(f.exec.counters().records_dropped, 3u);
  EXPECT_EQ(f.sink.got.size(), 2u);
  // The next record the sink takes says how many were lost before it.
  f.sink.capacity = 10;
  ASSERT_EQ(f.exec.injectStall({f.s_pub, 6, 2 * kMs, 1}), fw::Status::Ok);
  f.exec.run(1);
  ASSERT_EQ(f.sink.got.size(), 3u);
  EXPECT_EQ(f.sink.got[2].frame, 6u);
  EXPECT_EQ(f.sink.got[2].dropped_before, 3u);
  EXPECT_EQ(f.sink.got[1].dropped_before, 0u);
}

TEST(Executive, UnpacedRunGivesTheSameStageResultsAndStopsWithItsSource) {
  Fixture paced, unpaced;
  rt::exec::ExecutiveConfig cu;
  cu.paced = false;
  Executive e{cu, unpaced.clock};
  const uint8_t a = e.addStage("acquire", 2 * kMs, &Work::run, &unpaced.acquire);
  const uint8_t d = e.addStage("detect", 2 * kMs, &Work::run, &unpaced.detect);
  const uint8_t k = e.addReportedStage("knn", 10 * kMs);
  unpaced.detect.sub_slot = k;
  unpaced.detect.sub_ns = 5 * kMs;
  paced.acquire.slow_frame = unpaced.acquire.slow_frame = 7;
  paced.acquire.slow_ns = unpaced.acquire.slow_ns = 3 * kMs;
  struct Src {
    uint64_t limit;
    uint64_t calls = 0;
    static bool next(void* ctx, uint64_t frame) {
      auto* s = static_cast<Src*>(ctx);
      ++s->calls;
      return frame < s->limit;
    }
  } src{12};
  e.setFrameSource(&Src::next, &src);
  e.run(0);  // until the source runs dry
  EXPECT_EQ(e.counters().frames, 12u);
  EXPECT_EQ(src.calls, 13u);
  paced.exec.run(12);
  EXPECT_EQ(e.stageStats(a).time.maxNs(), paced.exec.stageStats(paced.s_acq).time.maxNs());
  EXPECT_EQ(e.stageStats(a).overruns, paced.exec.stageStats(paced.s_acq).overruns);
  EXPECT_EQ(e.stageStats(d).time.quantileNs(0.5), paced.exec.stageStats(paced.s_det).time.quantileNs(0.5));
  EXPECT_EQ(e.stageStats(k).time.quantileNs(0.99), paced.exec.stageStats(paced.s_knn).time.quantileNs(0.99));
  // Unpaced, each frame starts as soon as the previous one ends: 12 frames of 7 ms (+3 ms once).
  EXPECT_EQ(unpaced.clock.nowNs() - 1'000 * kMs, 12 * 7 * kMs + 3 * kMs);
}

TEST(TimeHistogram, QuantilesMinMaxAndBuckets) {
  rt::exec::TimeHistogram h;
  EXPECT_EQ(h.quantileNs(0.5), 0);
  for (int i = 1; i <= 100; ++i) h.add(int64_t{i} * 1000);  // 1..100 us
  EXPECT_EQ(h.count(), 100u);
  EXPECT_EQ(h.minNs(), 1000);
  EXPECT_EQ(h.maxNs(), 100'000);
  EXPECT_EQ(h.quantileNs(0.5), 50'000);
  EXPECT_EQ(h.quantileNs(0.99), 99'000);
  EXPECT_EQ(h.quantileNs(1.0), 100'000);
  h.add(30 * kMs);     // 16 us buckets
  h.add(500 * kMs);    // 256 us buckets
  h.add(5'000 * kMs);  // overflow
  EXPECT_EQ(h.maxNs(), 5'000 * kMs);
  EXPECT_EQ(rt::exec::TimeHistogram::bucketLowNs(rt::exec::TimeHistogram::bucketOf(30 * kMs)), 30 * kMs - 16'000 * 0);
  EXPECT_LE(rt::exec::TimeHistogram::bucketLowNs(rt::exec::TimeHistogram::bucketOf(30'007'000)), 30'007'000);
  EXPECT_GT(rt::exec::TimeHistogram::bucketLowNs(rt::exec::TimeHistogram::bucketOf(30'007'000)), 30'007'000 - 16'000);
  for (uint32_t b = 1; b < rt::exec::TimeHistogram::kBuckets; ++b)
    ASSERT_GT(rt::exec::TimeHistogram::bucketLowNs(b), rt::exec::TimeHistogram::bucketLowNs(b - 1));
  for (uint32_t b = 0; b + 1 < rt::exec::TimeHistogram::kBuckets; ++b)
    ASSERT_EQ(rt::exec::TimeHistogram::bucketOf(rt::exec::TimeHistogram::bucketLowNs(b)), b);
}

TEST(Realtime, RefusalIsAClearWarningWithTheFix) {
  rt::exec::RealtimeOutcome o;
  o.sched_errno = EPERM;
  o.lock_errno = ENOMEM;
  char buf[256];
  rt::exec::describe(o, buf, sizeof buf);
  const std::string d = buf;
  EXPECT_NE(d.find("WARNING SCHED_FIFO refused"), std::string::npos) << d;
  EXPECT_NE(d.find("CAP_SYS_NICE"), std::string::npos) << d;
  EXPECT_NE(d.find("normal priority"), std::string::npos) << d;
  EXPECT_NE(d.find("WARNING mlockall refused"), std::string::npos) << d;
  o = rt::exec::RealtimeOutcome{};
  o.fifo = true;
  o.priority = 50;
  o.memory_locked = true;
  rt::exec::describe(o, buf, sizeof buf);
  EXPECT_STREQ(buf, "SCHED_FIFO priority 50, memory locked");
  // Not asking for real time leaves the thread as it was.
  const rt::exec::RealtimeOutcome none = rt::exec::becomeRealtime(0, false);
  EXPECT_FALSE(none.fifo);
  EXPECT_EQ(none.sched_errno, 0);
  EXPECT_FALSE(none.memory_locked);
}

}  // namespace
