// The real-time executive: runs the frame's stage table once per period (45 ms) against absolute deadlines
// on the monotonic clock, keeps per-stage statistics, and hands a record of every deadline miss or stage
// overrun to a sink (the deadline-miss log's lock-free ring) without ever blocking.
//
// Timing model. Frame k is released at R_k; its deadline is D_k = R_k + period. Paced, the executive sleeps
// until R_k (hal::Clock::sleepUntilNs: clock_nanosleep TIMER_ABSTIME on the kiosk); unpaced (replays, tests)
// it runs the next frame at once and R_k is the time it starts, so the same input gives the same results
// either way. A frame that ends after D_k is a miss. After a miss the next release is re-anchored to the
// first period boundary of the original grid that is still ahead (so the cadence keeps its phase with the
// sensor) and the skipped periods are counted; the executive never runs frames back to back to catch up.
//
// Stages. A stage is a function with a name and a budget (firmware/config/capacities.hpp). The executive
// times each one; a stage may also report the times of sub-stages it runs itself (the detection pipeline
// times its own five steps): those are "reported" slots, and the calling stage's own slot keeps the rest.
// A stage ran over when its time exceeds its budget; the record blames the stage with the largest overrun.
//
// Memory: everything is inside the object (about 0.9 MB of histograms): construct it at start-up on the heap
// or in static storage. run()/runFrame() make no heap allocation.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "hal/clock.hpp"
#include "rt_pipeline/exec/stage_stats.hpp"

namespace rt::exec {

inline constexpr uint32_t kMaxStages = cfg::kMaxExecStages;
inline constexpr uint8_t kNoStage = 0xff;

//! What the stages of one frame share.
struct FrameContext {
  uint64_t frame = 0;
  int64_t t_release_ns = 0;
  //! Set by the acquire stage: the sensor capture time of the frame being processed (executive clock),
  //! and the frame's age when it was taken. have_frame false: no new sensor frame this period.
  bool have_frame = false;
  int64_t t_capture_ns = 0;
  int64_t sensor_age_ns = 0;
  //! Set by the publish stage: when the scene was published.
  int64_t t_publish_ns = 0;
  //! Set by a detection stage: the point budget the frame ran under (0: none).
  uint32_t point_budget = 0;
  //! A stage reports a sub-stage's time here (see Executive::addReportedStage).
  void report(uint8_t slot, int64_t ns) {
    if (slot < kMaxStages) reported_ns[slot] += ns;
  }
  std::array<int64_t, kMaxStages> reported_ns{};
};

//! A stage of the table. Its status is counted: anything but Ok is a fault of that stage (StageStats::
//! faults, ExecutiveCounters::stage_faults, the frame's record), and the frame goes on with the next stage
//! (each stage copes with what the one before left).
using StageFn = fw::Status (*)(void* ctx, FrameContext& fc);
//! Unpaced runs only: produces the next input before a frame is released (a replay reads its next frame,
//! the simulated board renders it), outside the frame's timing. False: the input is exhausted; run() ends.
using FrameSourceFn = bool (*)(void* ctx, uint64_t frame);

//! The executive's account of one frame; a copy of each missed or overrun frame goes to the sink.
struct FrameRecord {
  static constexpr uint8_t kMissed = 0x01;   //!< ended after its deadline
  static constexpr uint8_t kOverrun = 0x02;  //!< some stage exceeded its budget
  static constexpr uint8_t kNoFrame = 0x04;  //!< no new sensor frame was available
  static constexpr uint8_t kFault = 0x08;    //!< some stage returned a fault (see `faulted`)
  uint64_t frame = 0;
  int64_t t_release_ns = 0;
  int64_t t_start_ns = 0;
  int64_t t_end_ns = 0;
  int64_t t_deadline_ns = 0;
  int64_t t_capture_ns = 0;
  int64_t sensor_age_ns = 0;
  int64_t latency_ns = -1;       //!< capture -> publish; -1 without a frame or a publish
  uint32_t skipped_periods = 0;  //!< periods skipped after this frame by re-anchoring
  uint32_t dropped_before = 0;   //!< records the sink refused since the last one it took
  uint8_t flags = 0;
  uint8_t blamed = kNoStage;
  uint8_t faulted = kNoStage;  //!< the first stage that returned a fault this frame
  uint8_t stage_count = 0;
  uint32_t point_budget = 0;  //!< FrameContext::point_budget
  std::array<int64_t, kMaxStages> stage_ns{};
};

//! Receives records from the RT thread. push() must not block or allocate; false = dropped.
class RecordSink {
 public:
  virtual ~RecordSink() = default;
  virtual bool push(const FrameRecord& r) = 0;
};

//! One-shot faults the executive applies itself (tests and maintainers).
struct StageStall {
  uint8_t slot = kNoStage;  //!< the stage that stalls (a reported slot stalls inside its caller)
  uint64_t frame = 0;       //!< at this frame ...
  int64_t duration_ns = 0;  //!< ... for this long (the clock's sleep, counted in that stage's time)
  uint32_t repeat = 1;      //!< on this many consecutive frames
  uint64_t every = 0;       //!< and again every this many frames (0: once); at least `repeat`
};

struct ExecutiveConfig {
  int64_t period_ns = cfg::kFramePeriodNs;
  bool paced = true;  //!< false: as fast as possible (replays, tests); same results
};

struct ExecutiveCounters {
  uint64_t frames = 0;
  uint64_t misses = 0;
  uint64_t overrun_frames = 0;   //!< frames where some stage exceeded its budget
  uint64_t skipped_periods = 0;  //!< periods skipped by re-anchoring after misses
  uint64_t no_frame = 0;         //!< frames without a new sensor frame
  uint64_t records = 0;          //!< records handed to the sink
  uint64_t records_dropped = 0;  //!< records the sink refused (ring full)
  uint64_t stage_faults = 0;     //!< stage runs that returned a status other than Ok
  uint64_t fault_frames = 0;     //!< frames where some stage returned a fault
};

class Executive {
 public:
  //! `clock` paces and times the frames (PosixClock on the kiosk, ManualClock in tests).
  Executive(const ExecutiveConfig& config, hal::Clock& clock);

  //! Adds a stage run by the executive, in table order. Returns its slot, or kNoStage when the table is full
  //! or the arguments are bad (null fn, negative budget).
  uint8_t addStage(const char* name, int64_t budget_ns, StageFn fn, void* ctx);
  //! Adds a slot whose time the preceding executive-run stage reports through FrameContext::report().
  uint8_t addReportedStage(const char* name, int64_t budget_ns);
  void setSink(RecordSink* sink) { sink_ = sink; }
  //! The input of unpaced runs (see FrameSourceFn); not called when paced.
  void setFrameSource(FrameSourceFn fn, void* ctx) {
    source_ = fn;
    source_ctx_ = ctx;
  }
  //! Schedules a stall (up to 8 pending). InvalidArg for an unknown slot or a negative duration.
  fw::Status injectStall(const StageStall& s);

  //! Runs `frames` frames (0: until stop()). Returns when done or stopped. Paced, the first frame is
  //! released at `first_release_ns` (default: now), the next ones on its grid.
  void run(uint64_t frames, int64_t first_release_ns = -1);
  //! Asks run() to return after the current frame (any thread).
  void stop() { stop_.store(true, std::memory_order_relaxed); }
  //! Runs exactly one frame now, as if released at `t_release_ns` (tests, and run()'s body).
  const FrameRecord& runFrame(int64_t t_release_ns);

  uint32_t stageCount() const { return stage_count_; }
  const char* stageName(uint8_t slot) const { return slot < stage_count_ ? stages_[slot].name : "none"; }
  int64_t stageBudgetNs(uint8_t slot) const { return slot < stage_count_ ? stages_[slot].budget_ns : 0; }
  const StageStats& stageStats(uint8_t slot) const { return stats_[slot < kMaxStages ? slot : 0]; }
  const TimeHistogram& frameTime() const { return frame_time_; }      //!< release -> end
  const TimeHistogram& wakeLatency() const { return wake_latency_; }  //!< release -> start (paced)
  const TimeHistogram& latency() const { return latency_; }           //!< capture -> publish
  const ExecutiveCounters& counters() const { return counters_; }
  const FrameRecord& lastRecord() const { return last_; }
  const ExecutiveConfig& config() const { return config_; }
  void resetStats();

 private:
  struct Stage {
    const char* name = "";
    int64_t budget_ns = 0;
    StageFn fn = nullptr;  // null: a reported slot
    void* ctx = nullptr;
  };
  int64_t applyStalls(uint8_t slot, uint64_t frame);

  ExecutiveConfig config_;
  hal::Clock& clock_;
  std::array<Stage, kMaxStages> stages_{};
  uint32_t stage_count_ = 0;
  std::array<StageStats, kMaxStages> stats_{};
  TimeHistogram frame_time_, wake_latency_, latency_;
  ExecutiveCounters counters_{};
  std::array<StageStall, 8> stalls_{};
  uint32_t stall_count_ = 0;
  RecordSink* sink_ = nullptr;
  FrameSourceFn source_ = nullptr;
  void* source_ctx_ = nullptr;
  FrameRecord last_{};
  uint64_t next_frame_ = 0;
  uint32_t pending_drops_ = 0;
  std::atomic<bool> stop_{false};
};

}  // namespace rt::exec
