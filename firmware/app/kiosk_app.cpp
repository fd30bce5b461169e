#include "firmware/app/kiosk_app.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <mutex>
#include <thread>
#include <vector>

#include <sys/stat.h>

#include "firmware/config/capacities.hpp"
#include "firmware/io/png.hpp"

namespace app {
namespace {

constexpr int64_t kUs = 1000;
//! The longest any start-up hand-over waits (the executive thread's set-up, the renderer's first frame,
//! which compiles the shaders: seconds on a loaded software renderer, more under emulation).
//! Unpaced runs with file outputs wait this long at most for the renderer to catch up before a frame.
constexpr int64_t kRenderCatchUpNs = 10'000'000'000;
//! At the end, the renderer gets this long to finish the last scene.
constexpr int64_t kRenderDrainNs = 2'000'000'000;
//! Consecutive failed frames after which the render thread stops beating: a display that shows nothing is
//! not healthy (the supervisor grades the thread late, then dead, and the kiosk is restarted).
constexpr uint64_t kRenderFailuresUnhealthy = 3;

void sleepNs(int64_t ns) {
  struct timespec ts {
    static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)
  };
  nanosleep(&ts, nullptr);
}

//! Waits (sleeping `step_ns` at a time) until `done()` or `limit_ns` passed; true when done.
template <class F>
bool waitBounded(hal::Clock& clock, int64_t limit_ns, int64_t step_ns, F done) {
  const int64_t end = clock.nowNs() + limit_ns;
  while (!done()) {
    if (clock.nowNs() >= end) return false;
    sleepNs(step_ns);
  }
  return true;
}

}  // namespace

KioskApp::~KioskApp() {
  requestStop();
  face_running_.store(false);
  if (face_thread_.joinable()) face_thread_.join();
  render_running_.store(false);
  if (render_thread_.joinable()) render_thread_.join();
  if (rt_thread_.joinable()) {
    abort_run_.store(true);
    if (exec_) exec_->stop();
    phase_.store(2);
    rt_thread_.join();
  }
  if (log_) log_->stop();
  if (recorder_) (void)recorder_->stop(&record_error_);
  if (bb_) (void)bb_->stop(&record_error_);
}

RenderFaults KioskApp::renderFaults() const {
  RenderFaults f;
  f.render_failures = render_failures_.load(std::memory_order_relaxed);
  f.render_timeouts = render_timeouts_.load(std::memory_order_relaxed);
  f.readback_failures = readback_failures_.load(std::memory_order_relaxed);
  f.video_failures = video_failures_.load(std::memory_order_relaxed);
  f.snapshot_failures = snapshot_failures_.load(std::memory_order_relaxed);
  f.consecutive_render_failures = consecutive_render_failures_.load(std::memory_order_relaxed);
  return f;
}

bool KioskApp::faceLost(uint64_t frame) const {
  for (uint32_t i = 0; i < config_.face_lost_count && i < kMaxFaceLost; ++i)
    if (config_.face_lost[i].covers(frame)) return true;
  return false;
}

fw::Status KioskApp::init(const AppConfig& config, fw::ErrorText* what) {
  config_ = config;
  if (what) what->clear();
  if (config_.release_offset_ns < 0 || config_.release_offset_ns >= cfg::kFramePeriodNs) {
    return fw::fail(what, fw::Status::InvalidArg, "release offset must lie within one frame period");
  }
  if (!config_.paced && !hal_.tof_trigger) {
    return fw::fail(what, fw::Status::InvalidArg, "this camera runs paced only");
  }
  if (config_.face_lost_count > kMaxFaceLost) {
    return fw::fail(what, fw::Status::InvalidArg, "too many face-lost faults (at most 8)");
  }
  if (hal_.tof_width == 0 || hal_.tof_height == 0) {
    return fw::fail(what, fw::Status::InvalidArg, "the board gave no ToF frame mode");
  }
  if (!(config_.display_width_m >= 0.05f && config_.display_width_m <= 3.0f && config_.display_height_m >= 0.05f &&
        config_.display_height_m <= 3.0f)) {
    return fw::fail(what, fw::Status::InvalidArg, "the display's width and height must lie in 0.05..3 m");
  }
  config_.render.screen = render::centredPanel(config_.display_width_m, config_.display_height_m);
  if (fileOutputs() && (!hal_.display || !hal_.display_readback)) {
    return fw::fail(what, fw::Status::InvalidArg,
                    "the KMS display has no readback: a video, snapshots or a contact sheet need the headless display");
  }
  if (rendering()) {
    if (render::validate(config_.render, what) != fw::Status::Ok) {
      if (what && what->empty()) (void)what->set(fw::Status::InvalidArg, "render settings out of range");
      return fw::Status::InvalidArg;
    }
  }
  if (config_.snapshot_every == 0) {
    return fw::fail(what, fw::Status::InvalidArg, "snapshot_every must be at least 1");
  }
  if (config_.contact_sheet_path) {
    sheet_ = std::make_unique<render::ContactSheet>();
    if (sheet_->init(config_.contact_sheet) != fw::Status::Ok) {
      return fw::fail(what, fw::Status::InvalidArg, "contact sheet: bad grid or tile size");
    }
  }
  if (hal_.webcam) {
    config_.face.calibration = config_.webcam;
    face_ = std::make_unique<rt::face::FaceService>(*hal_.webcam, clock_, eyes_);
    if (face_->init(config_.face) != fw::Status::Ok) {
      return fw::fail(what, fw::Status::InvalidArg, "face tracker: bad parameters or webcam calibration");
    }
  }
  config_.pipeline.camera_to_display = config_.tof_to_display;
  config_.pipeline.workers = config_.workers != 0 ? config_.workers
                                                  : rt::WorkerPool::defaultWorkers(std::thread::hardware_concurrency(),
                                                                                   cfg::kCoresForIoAndRender);
  const fw::Status v = rt::validate(config_.pipeline, what);
  if (v != fw::Status::Ok) return v;
  // The frame and the pipeline are reserved once, for the camera's mode.
  frame_ = std::make_unique<hal::TofFrame>();
  if (frame_->reserve(hal_.tof_width, hal_.tof_height) != fw::Status::Ok) {
    return fw::fail(what, fw::Status::NoSpace, "no memory for the ToF camera's frames");
  }
  scene_ = std::make_unique<fw::LatestSlot<rt::SceneSnapshot>>();
  pipeline_ = std::make_unique<rt::Pipeline>(config_.pipeline, clock_);
  if (pipeline_->reserveFor(hal_.tof_width, hal_.tof_height) != fw::Status::Ok) {
    return fw::fail(what, fw::Status::NoSpace, "no memory for the pipeline's buffers");
  }
  rt::PointBudgetParams bp = config_.point_budget;
  bp.max_points = config_.pipeline.point_budget;
  bp.min_points = std::min(bp.min_points, bp.max_points);
  bp.adaptive = bp.adaptive && config_.pipeline.downsample == rt::DownsampleMode::Adaptive;
  bp.stage_budget_ns = int64_t{cfg::kBudgetDetectionUs + cfg::kBudgetDetectOtherUs} * kUs;
  if (!budget_.configure(bp) || !(config_.detect_slowdown >= 1.0f && config_.detect_slowdown <= 64.0f)) {
    return fw::fail(what, fw::Status::InvalidArg, "point budget: min_points 1..point_budget; slowdown 1..64");
  }

  rt::exec::ExecutiveConfig ec;
  ec.paced = config_.paced;
  exec_ = std::make_unique<rt::exec::Executive>(ec, clock_);
  slots_.acquire = exec_->addStage("acquire", cfg::kBudgetAcquireUs * kUs, &KioskApp::acquireStage, this);
  slots_.detect = exec_->addStage("detect", cfg::kBudgetDetectOtherUs * kUs, &KioskApp::detectStage, this);
  slots_.pixels = exec_->addReportedStage("pixels", cfg::kBudgetPixelUs * kUs);
  slots_.knn = exec_->addReportedStage("knn", cfg::kBudgetKnnUs * kUs);
  slots_.outliers = exec_->addReportedStage("outliers", cfg::kBudgetOutlierUs * kUs);
  slots_.cluster = exec_->addReportedStage("cluster", cfg::kBudgetClusterUs * kUs);
  slots_.hand_box = exec_->addReportedStage("hand_box", cfg::kBudgetHandBoxUs * kUs);
  slots_.physics = rt::exec::kNoStage;
  if (config_.physics) {
    physics_ = std::make_unique<rt::phys::PhysicsStage>();
    const fw::Status ps = physics_->init(config_.physics_config, what);
    if (ps != fw::Status::Ok) {
      if (what && what->empty()) (void)what->set(ps, "physics: init failed");
      return ps;
    }
    slots_.physics = exec_->addStage("physics", cfg::kBudgetPhysicsUs * kUs, &KioskApp::physicsStage, this);
  }
  slots_.publish = exec_->addStage("publish", cfg::kBudgetPublishUs * kUs, &KioskApp::publishStage, this);
  slots_.health = exec_->addStage("health", cfg::kBudgetHealthUs * kUs, &KioskApp::healthStage, this);
  FW_TRY(initHealth(what));
  if (!config_.paced) exec_->setFrameSource(&KioskApp::unpacedSource, this);

  if (config_.log_path) {
    log_ = std::make_unique<fw::log::MissLogWriter>();
    fw::log::WriterConfig wc;
    wc.path = config_.log_path;
    wc.summary = config_.journal ? &journal_ : nullptr;
    wc.journal_interval_ns = config_.journal_interval_ns;
    wc.heartbeat = [](void* ctx) {
      auto* b = static_cast<KioskApp*>(ctx);
      b->health_->beat(b->hb_logger_, b->clock_.nowNs());
    };
    wc.heartbeat_ctx = this;
    wc.kiosk_serial = config_.kiosk_serial;
    wc.config_hash = config_.config_hash;
    wc.after_watchdog_reset = health_->previousBootWasWatchdogReset();
    wc.health = [](void* ctx, fw::log::HealthSample* out) {  // the logger thread: atomics only
      auto* b = static_cast<KioskApp*>(ctx);
      uint64_t lost = 0, back = 0;
      if (b->hal_.tof_link) b->hal_.tof_link(b->hal_.board, &lost, &back);
      out->frames = b->frames_done_.load(std::memory_order_relaxed);
      out->kicks_withheld = b->kicks_withheld_.load(std::memory_order_relaxed);
      out->camera_lost = lost;
      out->camera_back = back;
    };
    wc.health_ctx = this;
    const fw::Status s = log_->open(wc, *exec_);
    if (s != fw::Status::Ok) {
      return fw::fail(what, s, "cannot open the deadline log %s: %s", config_.log_path,
                      std::strerror(log_->lastErrno()));
    }
    exec_->setSink(log_.get());
  }
  return fw::Status::Ok;
}

fw::Status KioskApp::initHealth(fw::ErrorText* what) {
  health_ = std::make_unique<rt::health::Supervisor>();
  health_->setNotice(config_.status_notice);
  // health.min_fatal_ms raises every thread's fatal threshold (an emulated CPU is slow everywhere).
  const int64_t min_fatal_ns = int64_t{config_.min_fatal_ms} * rt::health::kMs;
  const auto reg = [&](const char* name, int64_t warn_ns, int64_t fatal_ns) {
    return health_->registerThread(name, warn_ns, std::max(fatal_ns, min_fatal_ns));
  };
  const auto regT = [&](const rt::health::ThreadThresholds& t) { return reg(t.name, t.warn_ns, t.fatal_ns); };
  const int64_t exec_fatal_ns = std::max(int64_t{config_.executive_fatal_ms} * rt::health::kMs, min_fatal_ns);
  const auto e = reg(rt::health::kExecutiveThread.name, rt::health::kExecutiveThread.warn_ns, exec_fatal_ns);
  const auto io = regT(rt::health::kTofIoThread);
  // The logger thread is supervised only when there is a log to write.
  const auto lg =
      config_.log_path ? regT(rt::health::kLoggerThread) : fw::Result<rt::health::ThreadId>(rt::health::ThreadId{0xff});
  if (!e.ok() || !io.ok() || !lg.ok()) {
    return fw::fail(what, fw::Status::NoSpace, "health supervisor: cannot register the threads");
  }
  hb_exec_ = e.value();
  hb_io_ = io.value();
  hb_logger_ = lg.value();
  if (rendering()) {
    const auto r = regT(rt::health::kRenderThread);
    if (!r.ok()) {
      return fw::fail(what, fw::Status::NoSpace, "health supervisor: cannot register the render thread");
    }
    hb_render_ = r.value();
  }
  if (hal_.webcam) {
    const auto c = regT(rt::health::kCamIoThread);
    if (!c.ok()) {
      return fw::fail(what, fw::Status::NoSpace, "health supervisor: cannot register the webcam thread");
    }
    hb_cam_ = c.value();
  }
  // The detection's pool workers (the executive is worker 0). The executive beats for them from its health
  // stage, so a worker's heartbeat is never fresher than the executive's frame: a slow frame ages both
  // alike, and a worker's thresholds are the executive's (health.executive_fatal_ms included), or a slow
  // frame that the executive's allowance accepts would grade every idle worker as hung.
  for (uint32_t w = 1; w < pipeline_->workers().workers(); ++w) {
    char name[24];  // "worker1".."worker7"
    std::snprintf(name, sizeof name, "%s%u", rt::health::kWorkerThread.name, w);
    const auto id =
        reg(name, rt::health::kWorkerThread.warn_ns, std::max(rt::health::kWorkerThread.fatal_ns, exec_fatal_ns));
    if (!id.ok()) {
      return fw::fail(what, fw::Status::NoSpace, "health supervisor: cannot register the detection's workers");
    }
    hb_workers_[w] = id.value();
  }
  if (hal_.service) FW_TRY(health_->setNotifier(*hal_.service));
  if (hal_.watchdog) FW_TRY(health_->addWatchdog(*hal_.watchdog, config_.watchdog_timeout_s));
  if (hal_.heartbeat_line) FW_TRY(health_->setHeartbeatLine(*hal_.heartbeat_line));
  if (hal_.status_led) FW_TRY(health_->setStatusLed(*hal_.status_led));
  int64_t max_fatal = 0;
  for (uint32_t t = 0; t < health_->threadCount(); ++t)
    max_fatal = std::max(max_fatal, health_->thread(static_cast<rt::health::ThreadId>(t)).fatal_ns);
  const int64_t window = health_->supervisionWindowNs();
  if (window > 0 && max_fatal + cfg::kFramePeriodNs >= window) {
    return fw::fail(what, fw::Status::InvalidArg,
                    "the watchdog period (WATCHDOG_USEC, or the hardware watchdog's timeout) must exceed the slowest "
                    "thread's fatal threshold plus one frame");
  }
  for (uint32_t i = 0; i < config_.hang_count && i < 4; ++i)
    if (!health_->findThread(config_.hangs[i].thread).ok()) {
      return fw::fail(what, fw::Status::InvalidArg,
                      "unknown thread in a hang fault (executive, tof_io, logger, worker1...)");
    }
  return fw::Status::Ok;
}

fw::Status KioskApp::healthStage(void* ctx, rt::exec::FrameContext& fc) {
  auto* b = static_cast<KioskApp*>(ctx);
  for (uint32_t i = 0; i < b->config_.hang_count && i < 4; ++i)
    if (b->config_.hangs[i].frame == fc.frame) {
      b->health_->hangThread(b->health_->findThread(b->config_.hangs[i].thread).value());
      b->hang_at_ns_ = b->clock_.nowNs();
    }
  // A pool worker is alive when it is idle again once the detection is over; one still on its range has
  // stalled (the stage that waited for it already reported Timeout) and gets no beat.
  const rt::WorkerPool& pool = b->pipeline_->workers();
  for (uint32_t w = 1; w < pool.workers(); ++w)
    if (pool.heartbeat(w).busy_since_ns == 0) b->health_->beat(b->hb_workers_[w], b->clock_.nowNs());
  // Unpaced there is no sensor thread: the frame source stands in for it.
  b->last_health_ = b->health_->check(b->clock_.nowNs());
  b->kicks_withheld_.store(b->health_->counters().kicks_withheld, std::memory_order_relaxed);
  b->frames_done_.fetch_add(1, std::memory_order_relaxed);  // the frame's last stage: progress for watchers
  return fw::Status::Ok;
}

fw::Status KioskApp::injectStall(const char* stage, uint64_t frame, int64_t duration_ns, uint32_t repeat,
                                 uint64_t every) {
  if (!exec_ || !stage) return fw::Status::InvalidArg;
  for (uint32_t s = 0; s < exec_->stageCount(); ++s)
    if (!std::strcmp(exec_->stageName(static_cast<uint8_t>(s)), stage))
      return exec_->injectStall({static_cast<uint8_t>(s), frame, duration_ns, repeat, every});
  return fw::Status::InvalidArg;
}

bool KioskApp::acceptable(const hal::TofFrame& f) {
  const hal::TofIntrinsics& k = f.intrinsics;
  const bool ok = f.width > 0 && f.height > 0 && f.width <= hal_.tof_width && f.height <= hal_.tof_height &&
                  std::isfinite(k.fx) && std::isfinite(k.fy) && k.fx > 0 && k.fy > 0 && std::isfinite(k.cx) &&
                  std::isfinite(k.cy) && f.t_capture_ns > last_accepted_capture_ns_;
  if (!ok) {
    rejected_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  last_accepted_capture_ns_ = f.t_capture_ns;
  return true;
}

bool KioskApp::unpacedSource(void* ctx, uint64_t frame) {
  auto* b = static_cast<KioskApp*>(ctx);
  if (b->stop_.load(std::memory_order_relaxed)) return false;
  b->health_->beat(b->hb_io_, b->clock_.nowNs());
  // Unpaced, every published scene is rendered before the next frame is produced (outside any frame), so a
  // video of a replay-speed run holds every frame; a display alone takes the latest scene. Bounded: a
  // renderer that does not catch up is left behind (its frames are then skipped, never waited for forever).
  if (b->fileOutputs())
    (void)waitBounded(b->clock_, kRenderCatchUpNs, 500'000, [b] {
      return !b->render_running_.load() ||
             b->rendered_.load(std::memory_order_acquire) >= b->published_.load(std::memory_order_acquire);
    });
  // The source stands in for the sensor and may wait (outside any frame) for the recorder to keep up, so
  // that a replay-speed recording holds every frame; paced, the recorder drops and counts instead.
  for (int spins = 0; spins < 2000; ++spins) {
    const bool rec_full = b->recorder_ && b->recorder_->queued() + 1 >= b->config_.recorder.slots;
    const bool bb_full = b->bb_ && b->bb_->queued() + 1 >= b->config_.blackbox.slots;
    if (!rec_full && !bb_full) break;
    sleepNs(1'000'000);
  }
  // The frame keeps the sensor's own timeline (capture i at i * 45 ms), so the tracker's filters see the
  // same times as in a paced run; the executive measures age and latency from the hand-over instead.
  int64_t handed_over = b->clock_.nowNs();
  (void)b->hal_.tof_trigger->trigger(frame, &handed_over);
  b->delivered_ns_ = handed_over;
  return true;
}

fw::Status KioskApp::acquireStage(void* ctx, rt::exec::FrameContext& fc) {
  auto* b = static_cast<KioskApp*>(ctx);
  b->health_->beat(b->hb_exec_, b->clock_.nowNs());
  // The previous frame missed its deadline: the black box keeps the frames around it (wait-free).
  if (b->bb_ && b->exec_->counters().misses != b->bb_misses_seen_) {
    b->bb_misses_seen_ = b->exec_->counters().misses;
    (void)b->bb_->trigger(fw::rec::MarkReason::DeadlineMiss, b->last_seq_, b->last_capture_ns_);
  }
  // The camera's own I/O side reconnects and resyncs; poll() only copies out its latest frame. A missing
  // camera is a counted condition, not a hang; when it comes back it may have been knocked, so the frame
  // path relearns the background.
  const fw::Status s = b->hal_.tof.poll(*b->frame_);
  if (s == fw::Status::Disconnected) {
    b->camera_gone_ = true;
    b->camera_gone_polls_.fetch_add(1, std::memory_order_relaxed);
    return s;  // counted as the stage's fault while the camera is gone
  }
  if (s == fw::Status::NotReady) return fw::Status::Ok;  // nothing new since the last frame: the scene stands
  if (s != fw::Status::Ok) return s;                     // the driver's error: counted, the scene stands
  if (b->camera_gone_) {
    b->camera_gone_ = false;
    b->pipeline_->relearnBackground();
    b->pipeline_->resetTracking();
    b->relearns_.fetch_add(1, std::memory_order_relaxed);
  }
  const hal::TofFrame& f = *b->frame_;
  // Every sensor frame as handed over (damaged ones too): the recorder and the black box never block.
  if (b->recorder_) (void)b->recorder_->push(f.view(), b->clock_.nowNs());
  if (b->bb_) (void)b->bb_->push(f.view(), b->clock_.nowNs());
  if (!b->acceptable(f)) return fw::Status::BadData;  // a damaged frame is counted and dropped; the scene stands
  b->current_ = &f;
  b->last_seq_ = f.seq;
  fc.have_frame = true;
  fc.t_capture_ns = b->config_.paced ? f.t_capture_ns : b->delivered_ns_;
  fc.sensor_age_ns = b->clock_.nowNs() - fc.t_capture_ns;
  return fw::Status::Ok;
}

fw::Status KioskApp::detectStage(void* ctx, rt::exec::FrameContext& fc) {
  auto* b = static_cast<KioskApp*>(ctx);
  if (!fc.have_frame) return fw::Status::Ok;
  const uint32_t budget = b->budget_.budget();
  b->pipeline_->setPointBudget(budget);
  fc.point_budget = budget;
  const int64_t t0 = b->clock_.nowNs();
  const fw::Status ps = b->pipeline_->processFrame(b->current_->view(), b->result_);
  const int64_t t1 = b->clock_.nowNs();
  // A slower board (fault injection): the same work takes `slowdown` times as long. Bounded: the extra
  // time is a multiple of the measured time (none on a clock that did not move).
  const float slow = b->config_.detect_slowdown;
  int64_t t_end = t1;
  if (slow > 1.0f && t1 > t0) {
    const int64_t until = t1 + int64_t(double(slow - 1.0f) * double(t1 - t0));
    while ((t_end = b->clock_.nowNs()) < until) {
    }
  }
  if (ps != fw::Status::Ok) return ps;  // counted by the executive as the stage's fault; the last result stands
  b->have_result_ = true;
  b->hash_.add(b->result_);
  // Scaled like the work: the stage times of a board that much slower.
  const auto& ns = b->result_.stage_ns;
  auto scaled = [slow](int64_t v) { return slow > 1.0f ? int64_t(double(v) * slow) : v; };
  fc.report(b->slots_.pixels, scaled(ns[rt::kStagePixels]));
  fc.report(b->slots_.knn, scaled(ns[rt::kStageKnn]));
  fc.report(b->slots_.outliers, scaled(ns[rt::kStageOutliers]));
  fc.report(b->slots_.cluster, scaled(ns[rt::kStageCluster]));
  fc.report(b->slots_.hand_box, scaled(ns[rt::kStageHandBox]));
  if (b->result_.reason != rt::NoHandReason::LearningBackground) b->budget_.update(t_end - t0, b->result_.counts.cloud);
  if (b->config_.on_result) b->config_.on_result(b->config_.on_result_ctx, fc.frame, b->result_);
  return fw::Status::Ok;
}

fw::Status KioskApp::physicsStage(void* ctx, rt::exec::FrameContext&) {
  // Every period, frame or not: the world's time runs at the frame rate; without a new sensor frame the
  // hand stays where it was last seen.
  auto* b = static_cast<KioskApp*>(ctx);
  const fw::Status ps = b->physics_->step(b->result_);
  if (ps != fw::Status::Ok) ++b->physics_errors_;
  return ps;
}

fw::Status KioskApp::publishStage(void* ctx, rt::exec::FrameContext& fc) {
  auto* b = static_cast<KioskApp*>(ctx);
  if (!fc.have_frame) return fw::Status::Ok;  // the last published scene stands
  rt::SceneSnapshot& s = b->scene_->back();
  const rt::FrameResult& r = b->result_;
  s.frame = fc.frame;
  s.t_capture_ns = b->current_->t_capture_ns;
  b->last_capture_ns_ = s.t_capture_ns;
  if (b->bb_ && r.state == rt::TrackState::Lost && b->bb_last_state_ != rt::TrackState::Lost)
    (void)b->bb_->trigger(fw::rec::MarkReason::TrackingLost, r.seq, s.t_capture_ns);
  b->bb_last_state_ = r.state;
  s.table_y = b->config_.table_y;
  s.hand = r.hand ? 1 : 0;
  s.track_state = r.state;
  s.hand_box = r.box_display;
  // Debug view: the chosen cluster's points in display coordinates, evenly subsampled to fit.
  s.point_count = 0;
  if (r.cluster_index >= 0) {
    const auto cloud = b->pipeline_->cloud();
    const uint32_t n = static_cast<uint32_t>(cloud.size());
    const uint32_t sel = r.counts.selected ? r.counts.selected : 1;
    const uint32_t step = sel > rt::kMaxScenePoints ? (sel + rt::kMaxScenePoints - 1) / rt::kMaxScenePoints : 1;
    uint32_t k = 0;
    const hal::Pose& pose = b->config_.pipeline.camera_to_display;
    for (uint32_t i = 0; i < n && s.point_count < rt::kMaxScenePoints; ++i) {
      if (b->pipeline_->clusters().label(i) != static_cast<uint32_t>(r.cluster_index)) continue;
      if (k++ % step == 0) s.points[s.point_count++] = pose.apply(cloud[i]);
    }
  }
  s.deadline_misses = static_cast<uint32_t>(b->exec_->counters().misses);
  s.frame_ms = static_cast<float>(double(b->clock_.nowNs() - fc.t_release_ns) / 1e6);  // this frame, up to publish
  if (b->physics_) b->physics_->fill(s);
  fc.t_publish_ns = b->clock_.nowNs();
  s.t_publish_ns = fc.t_publish_ns;
  b->scene_->publish();
  b->published_.fetch_add(1, std::memory_order_release);
  if (r.hand) b->hand_frames_.fetch_add(1, std::memory_order_relaxed);
  return fw::Status::Ok;
}

void KioskApp::renderThread() {
  // EGL is bound to the thread that makes the context current: the display opens here.
  bool ok = hal_.display->open(&render_error_) == fw::Status::Ok;
  render::Surface* surface = ok ? &hal_.display->surface() : nullptr;
  renderer_ = std::make_unique<render::Renderer>(clock_);
  ok = ok && renderer_->init(config_.render, *surface, &render_error_) == fw::Status::Ok;
  const uint32_t w = surface ? surface->width() : 0, h = surface ? surface->height() : 0;
  if (ok && config_.video_path)
    ok = y4m_.open(config_.video_path, w, h, 200, 9, render::Chroma::C420, &render_error_) == fw::Status::Ok;
  const size_t rgb_bytes = fileOutputs() ? size_t{w} * h * 3 : 0;
  fw::io::ImageRgb8 img;  // the readback buffer, reserved once
  img.width = w;
  img.height = h;
  img.pixels.assign(rgb_bytes, 0);
  if (ok) {
    // One frame before supervision starts: the first frame compiles the shaders (seconds on a loaded
    // software renderer), which would otherwise read as a hung render thread. Its failure is counted.
    render::FrameStats warm;
    const fw::Status ws = renderer_->render(scene_->front(), eyes_.front(), &warm);
    if (ws == fw::Status::Timeout) render_timeouts_.fetch_add(1, std::memory_order_relaxed);
    else if (ws != fw::Status::Ok) render_failures_.fetch_add(1, std::memory_order_relaxed);
  }
  if (!ok) render_failed_.store(true);
  render_ready_.store(true);
  if (!ok) {
    if (surface) hal_.display->close();
    return;
  }
  // The headless display stands in for a panel: it takes at most one frame per camera period (a fast,
  // unpaced run would otherwise render without pause and starve the frame path); KMS waits for its flips.
  const bool display_paced = config_.display == DisplayOutput::Headless && !fileOutputs();
  int64_t next_render_ns = 0;
  while (render_running_.load(std::memory_order_relaxed)) {
    // A display that fails frame after frame shows nothing: the thread stops beating, so the supervisor
    // reports it (late, then dead) and the kiosk is not healthy while it lasts.
    if (consecutive_render_failures_.load(std::memory_order_relaxed) < kRenderFailuresUnhealthy)
      health_->beat(hb_render_, clock_.nowNs());
    if (display_paced && clock_.nowNs() < next_render_ns) {
      sleepNs(1'000'000);
      continue;
    }
    if (!scene_->update()) {
      sleepNs(1'000'000);
      continue;
    }
    const rt::SceneSnapshot& sc = scene_->front();
    // The face thread publishes the eyes from the webcam; without one the board's scripted viewer stands in
    // for it (or the default viewing position), with the eyes at the scene's sensor time.
    if (!face_) {
      rt::EyePositions e{};
      if (hal_.scripted_eyes) e = hal_.scripted_eyes(hal_.board, sc.t_capture_ns);
      else e.t_ns = sc.t_capture_ns;
      eyes_.publish(e);
    }
    (void)eyes_.update();
    rt::EyePositions eyes = eyes_.front();
    if (faceLost(sc.frame)) {
      eyes = rt::EyePositions{};  // the face is lost: the default viewing position
      eyes.t_ns = sc.t_capture_ns;
      face_lost_.fetch_add(1, std::memory_order_relaxed);
    }
    const int64_t t0 = clock_.nowNs();
    next_render_ns = t0 + cfg::kFramePeriodNs;
    render::FrameStats fs;
    // Timeout: a bounded wait ran out (the GPU, or the display's); the renderer counts it. The frame was
    // drawn unless it was dropped because the one before was still on the GPU. Any other failure (GL
    // errors, a present that failed) is the display failing: counted here.
    const uint64_t busy_before = renderer_->counters().gpu_busy_drops;
    const fw::Status rs = renderer_->render(sc, eyes, &fs);
    const bool late = rs == fw::Status::Timeout;
    const bool drawn = rs == fw::Status::Ok || (late && renderer_->counters().gpu_busy_drops == busy_before);
    if (late) render_timeouts_.fetch_add(1, std::memory_order_relaxed);
    if (!drawn && !late) {
      render_failures_.fetch_add(1, std::memory_order_relaxed);
      consecutive_render_failures_.fetch_add(1, std::memory_order_relaxed);
    } else if (drawn) {
      consecutive_render_failures_.store(0, std::memory_order_relaxed);  // a frame dropped late changes nothing
    }
    if (drawn && fileOutputs()) {
      if (surface->readRgb(img.pixels.data(), rgb_bytes, &render_error_) != fw::Status::Ok) {
        readback_failures_.fetch_add(1, std::memory_order_relaxed);
      } else {
        if (config_.video_path && y4m_.writeFrame(img.pixels.data(), rgb_bytes, &render_error_) != fw::Status::Ok)
          video_failures_.fetch_add(1, std::memory_order_relaxed);
        // A snapshot (and a contact-sheet tile) of the first frame rendered at or after each multiple of
        // snapshot_every: a renderer that falls behind skips frames, never a snapshot.
        const bool snap = sc.frame >= next_snapshot_frame_;
        if (snap) next_snapshot_frame_ = (sc.frame / config_.snapshot_every + 1) * config_.snapshot_every;
        if (sheet_ && snap) (void)sheet_->add(img.pixels.data(), img.width, img.height, sc.frame, sc.t_capture_ns);
        if (config_.snapshot_dir && snap) {
          char path[512];
          std::snprintf(path, sizeof path, "%s/frame_%05llu.png", config_.snapshot_dir, (unsigned long long)sc.frame);
          fw::ErrorText ioe;
          if (fw::io::writePng(path, img, &ioe) == fw::Status::Ok) ++snapshots_;
          else snapshot_failures_.fetch_add(1, std::memory_order_relaxed);
        }
      }
    }
    render_time_.add(clock_.nowNs() - t0);
    if (drawn) frames_drawn_.fetch_add(1, std::memory_order_relaxed);
    // Scenes published while this one rendered are skipped (paced) or were waited for (unpaced).
    rendered_.store(published_.load(std::memory_order_acquire), std::memory_order_release);
  }
  if (config_.video_path) (void)y4m_.close(&render_error_);
  renderer_->shutdown();
  hal_.display->close();
}

void KioskApp::faceThread() {
  // The webcam may be missing at start or unplugged later: open it (again) every 2 s until it streams; once
  // streaming, the driver re-opens it itself after an unplug, with backoff. Every pass beats cam_io.
  constexpr int64_t kRetryNs = 2'000'000'000;
  int64_t next_try_ns = 0;
  bool streaming = false;
  while (face_running_.load(std::memory_order_relaxed)) {
    const int64_t now = clock_.nowNs();
    health_->beat(hb_cam_, now);
    if (!streaming) {
      if (now >= next_try_ns) {
        fw::Status s = hal_.webcam->open();
        if (s == fw::Status::Ok) s = hal_.webcam->startStream();
        if (s == fw::Status::Ok) {
          streaming = true;
          continue;
        }
        hal_.webcam->close();
        webcam_open_failures_.fetch_add(1, std::memory_order_relaxed);
        next_try_ns = now + kRetryNs;
      }
      struct timespec ts {
        0, 50'000'000
      };
      nanosleep(&ts, nullptr);
      continue;
    }
    const fw::Status s = face_->step();  // bounded wait for a frame; publishes the eyes (or their hold)
    if (s == fw::Status::Ok || s == fw::Status::Timeout) continue;  // a timeout has waited already
    if (s == fw::Status::NotReady && !hal_.webcam->streaming() && !hal_.webcam->disconnected()) {
      // Open but no longer streaming (a stream restart failed): start over from the open.
      hal_.webcam->close();
      streaming = false;
      next_try_ns = now;
      continue;
    }
    // Unplugged (the driver re-opens it with backoff), I/O errors, bad buffers: never spin.
    struct timespec ts {
      0, 20'000'000
    };
    nanosleep(&ts, nullptr);
  }
  hal_.webcam->stopStream();
  hal_.webcam->close();
}

fw::Status KioskApp::startExec(KioskApp* a) {
  a->phase_.store(0);
  a->rt_thread_ = std::thread([a] {
    a->rt_outcome_ = rt::exec::becomeRealtime(a->config_.rt_priority, a->config_.lock_memory);
    if (a->config_.on_rt_thread) a->config_.on_rt_thread(a->config_.on_rt_thread_ctx);
    a->phase_.store(1);
    if (!waitBounded(a->clock_, a->config_.start_timeout_ns, 1'000'000, [a] { return a->phase_.load() >= 2; }))
      a->abort_run_.store(true);
    if (!a->abort_run_.load()) a->exec_->run(a->run_frames_, a->first_release_);
    a->phase_.store(3);
  });
  if (!waitBounded(a->clock_, a->config_.start_timeout_ns, 1'000'000, [a] { return a->phase_.load() >= 1; })) {
    return a->render_error_.set(fw::Status::Timeout, "the executive thread did not set up in time");
  }
  return fw::Status::Ok;
}

void KioskApp::stopExec(KioskApp* a) {
  if (a->phase_.load() < 2) a->abort_run_.store(true);
  a->exec_->stop();
  if (a->phase_.load() < 2) a->phase_.store(2);
  if (a->rt_thread_.joinable()) a->rt_thread_.join();
}

fw::Status KioskApp::startRender(KioskApp* a) {
  if (a->config_.snapshot_dir && mkdir(a->config_.snapshot_dir, 0755) != 0 && errno != EEXIST) {
    return a->render_error_.set(fw::Status::IoError, "%s: cannot create: %s", a->config_.snapshot_dir,
                                std::strerror(errno));
  }
  a->render_running_.store(true);
  a->render_thread_ = std::thread([a] { a->renderThread(); });
  if (!waitBounded(a->clock_, a->config_.start_timeout_ns, 1'000'000, [a] { return a->render_ready_.load(); })) {
    return a->render_error_.set(fw::Status::Timeout, "the renderer did not start within %lld s",
                                (long long)(a->config_.start_timeout_ns / 1'000'000'000));
  }
  return a->render_failed_.load() ? fw::Status::IoError : fw::Status::Ok;
}

void KioskApp::stopRender(KioskApp* a) {
  // Let the renderer finish the last scene (bounded), then stop it.
  (void)waitBounded(a->clock_, kRenderDrainNs, 1'000'000, [a] {
    return !a->render_ready_.load() || a->render_failed_.load() || a->rendered_.load() >= a->published_.load();
  });
  a->render_running_.store(false);
  if (a->render_thread_.joinable()) a->render_thread_.join();
}

fw::Status KioskApp::startFace(KioskApp* a) {
  a->face_running_.store(true);
  a->face_thread_ = std::thread([a] { a->faceThread(); });
  return fw::Status::Ok;
}

void KioskApp::stopFace(KioskApp* a) {
  a->face_running_.store(false);
  if (a->face_thread_.joinable()) a->face_thread_.join();
}

fw::Status KioskApp::startTof(KioskApp* a) {
  // startStream() opens the camera and tries the first connect; a camera not there yet is fine (its I/O
  // side keeps trying with backoff, and the frames say "no sensor frame" meanwhile). Unpaced, the frame
  // source triggers the frames instead.
  if (!a->config_.paced) return fw::Status::Ok;
  if (a->hal_.set_tof_heartbeat)
    a->hal_.set_tof_heartbeat(
        a->hal_.board,
        [](void* ctx) {
          auto* self = static_cast<KioskApp*>(ctx);
          self->health_->beat(self->hb_io_, self->clock_.nowNs());
        },
        a);
  if (a->hal_.tof.startStream() != fw::Status::Ok) {
    return a->render_error_.set(fw::Status::IoError, "the ToF camera's I/O thread did not start");
  }
  return fw::Status::Ok;
}

void KioskApp::stopTof(KioskApp* a) {
  if (!a->config_.paced) return;
  a->hal_.tof.stopStream();
  a->hal_.tof.close();
}

bool KioskApp::wantAlways(KioskApp*) { return true; }
bool KioskApp::wantRender(KioskApp* a) { return a->rendering(); }
bool KioskApp::wantFace(KioskApp* a) { return a->face_ != nullptr; }

// The run's threads, in start order: the executive first (its thread sets itself up: mlockall and
// SCHED_FIFO take a while; it then waits for the go), the renderer (its first frame compiles the shaders),
// the face thread, and the camera's stream last, so that the first frames are not late because of the
// set-up. Stopped in reverse.
const KioskApp::ThreadEntry KioskApp::kThreads[KioskApp::kThreadCount] = {
    {"executive", &KioskApp::wantAlways, &KioskApp::startExec,   &KioskApp::stopExec  },
    {"render",    &KioskApp::wantRender, &KioskApp::startRender, &KioskApp::stopRender},
    {"cam_io",    &KioskApp::wantFace,   &KioskApp::startFace,   &KioskApp::stopFace  },
    {"tof_io",    &KioskApp::wantAlways, &KioskApp::startTof,    &KioskApp::stopTof   },
};

fw::Status KioskApp::startThreads(uint32_t* started) {
  *started = 0;
  for (uint32_t i = 0; i < kThreadCount; ++i) {
    if (!kThreads[i].wanted(this)) continue;
    const fw::Status s = kThreads[i].start(this);
    *started |= 1u << i;  // a failed start is stopped too (its half-started thread is joined)
    if (s != fw::Status::Ok) return s;
  }
  return fw::Status::Ok;
}

void KioskApp::stopThreads(uint32_t started) {
  for (uint32_t i = kThreadCount; i-- > 0;)
    if (started & (1u << i)) kThreads[i].stop(this);
}

BlackBoxPlan planBlackBox(const fw::rec::BlackBoxConfig& c, uint32_t pixels, int64_t period_ns, uint64_t cap_bytes,
                          bool depth_counts) {
  BlackBoxPlan p;
  if (pixels == 0 || period_ns <= 0) return p;
  const uint64_t frame = depth_counts ? fw::rec::nativePayloadBytesFor(pixels) : fw::rec::payloadBytesFor(pixels);
  const double per_s = 1e9 / double(period_ns);
  const uint64_t hist_frames = uint64_t(std::ceil(double(c.seconds) * per_s)) + c.post_frames + 1;
  // Face observations share the history: a few per frame at most.
  const uint64_t need_hist = hist_frames * (frame + 4 * fw::rec::kEyesBytes);
  const uint64_t need_prefix = uint64_t{c.prefix_frames} * frame;
  p.frame_bytes = frame;
  p.history_bytes = need_hist;
  p.prefix_bytes = need_prefix;
  if (need_hist + need_prefix > cap_bytes) {
    p.capped = true;
    const double f = double(cap_bytes) / double(need_hist + need_prefix);
    p.history_bytes = std::max<uint64_t>(uint64_t(double(need_hist) * f), 2 * frame);
    p.prefix_bytes = uint64_t(double(need_prefix) * f);
  }
  const double kept = double(p.history_bytes) / double(frame + 4 * fw::rec::kEyesBytes) - 1.0 - double(c.post_frames);
  p.seconds = kept > 0 ? float(std::min(double(c.seconds), kept / per_s)) : 0.0f;
  return p;
}

fw::Status KioskApp::run(uint64_t frames) {
  stop_.store(false, std::memory_order_relaxed);
  abort_run_.store(false);
  run_frames_ = frames;
  first_release_ = -1;
  hal::TofDeviceInfo mode = hal_.tof.info();
  // A camera that connects on its own I/O thread (UVC, USB) reports its mode once it streams: recordings and
  // the black box are then made for the mode the frames were reserved for (any mode it chooses fits).
  if (mode.width == 0 || mode.height == 0) {
    mode.width = hal_.tof_width;
    mode.height = hal_.tof_height;
  }
  if (config_.record_path) {
    recorder_ = std::make_unique<fw::rec::Recorder>(config_.recorder);
    if (recorder_->start(config_.record_path, mode, config_.pipeline, &record_error_) != fw::Status::Ok)
      return fw::Status::IoError;
  }
  if (config_.blackbox_dir) {
    if (mkdir(config_.blackbox_dir, 0755) != 0 && errno != EEXIST) {
      return record_error_.set(fw::Status::IoError, "%s: cannot create: %s", config_.blackbox_dir,
                               std::strerror(errno));
    }
    // Memory follows the mode: the history and prefix for this camera's frames, within the cap.
    bb_plan_ = planBlackBox(config_.blackbox, uint32_t{mode.width} * mode.height, cfg::kFramePeriodNs,
                            uint64_t{config_.blackbox_memory_mb} << 20, mode.depth_counts);
    fw::rec::BlackBoxConfig bc = config_.blackbox;
    bc.history_bytes = bb_plan_.history_bytes;
    bc.prefix_bytes = bb_plan_.prefix_bytes;
    bb_ = std::make_unique<fw::rec::BlackBox>(bc);
    if (bb_->start(config_.blackbox_dir, mode, config_.pipeline, &record_error_) != fw::Status::Ok)
      return fw::Status::IoError;
  }
  if (log_) (void)log_->start();
  uint32_t started = 0;
  const fw::Status ts = startThreads(&started);
  if (ts != fw::Status::Ok) {
    abort_run_.store(true);
    stopThreads(started);
    if (log_) log_->stop();
    return fw::Status::IoError;
  }
  // A paced camera that keeps its own timeline (the simulated one) fixes the first release after its first
  // capture; others are released on the executive's own clock.
  if (config_.paced && hal_.first_capture_ns) {
    const int64_t t0 = hal_.first_capture_ns(hal_.board);
    if (t0 > 0) first_release_ = t0 + config_.release_offset_ns;
  }
  (void)health_->start(clock_.nowNs());
  phase_.store(2);
  while (phase_.load() < 3) {
    if (stop_.load(std::memory_order_relaxed)) exec_->stop();
    sleepNs(20'000'000);
  }
  stopThreads(started);
  fw::Status sheet_status = fw::Status::Ok;
  if (sheet_ && sheet_->tiles() > 0) {
    fw::ErrorText ioe;
    sheet_status = sheet_->write(config_.contact_sheet_path, &ioe);
    if (sheet_status != fw::Status::Ok) (void)render_error_.set(sheet_status, "contact sheet: %s", ioe.text);
  }
  if (log_) log_->stop();
  health_->shutdown();  // STOPPING=1, magic close of the hardware watchdog, LED off
  if (recorder_ && recorder_->stop(&record_error_) != fw::Status::Ok) return fw::Status::IoError;
  if (bb_ && bb_->stop(&record_error_) != fw::Status::Ok) return fw::Status::IoError;
  return sheet_status == fw::Status::Ok ? fw::Status::Ok : fw::Status::IoError;
}

}  // namespace app
