#include "firmware/board/sim_board.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <ctime>

#include "drivers/sim/sim_rng.hpp"
#include "firmware/config/capacities.hpp"
#include "firmware/io/png.hpp"

#include <sys/stat.h>
#include <cerrno>
#include <cstdio>
#include <vector>

namespace board {
namespace {

constexpr int64_t kUs = 1000;

uint64_t fnv(uint64_t h, const void* p, size_t n) {
  const auto* b = static_cast<const uint8_t*>(p);
  for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 0x100000001b3ull;
  return h;
}

}  // namespace

SimBoard::~SimBoard() {
  requestStop();
  face_running_.store(false);
  if (face_thread_.joinable()) face_thread_.join();
  if (log_) log_->stop();
  if (recorder_) (void)recorder_->stop(&record_error_);
  if (bb_) (void)bb_->stop(&record_error_);
}

fw::Status SimBoard::init(const SimBoardConfig& config, const char** what) {
  config_ = config;
  *what = "";
  if (config_.sensor_fault_count > kMaxSensorFaults) {
    *what = "too many sensor faults (at most 32)";
    return fw::Status::InvalidArg;
  }
  for (uint32_t f = 0; f < config_.sensor_fault_count; ++f)
    if (config_.sensor_faults[f].count == 0 ||
        (config_.sensor_faults[f].every != 0 && config_.sensor_faults[f].every < config_.sensor_faults[f].count)) {
      *what = "a sensor fault needs a count of at least 1 and a period of at least its count";
      return fw::Status::InvalidArg;
    }
  if (config_.release_offset_ns < 0 || config_.release_offset_ns >= cfg::kFramePeriodNs) {
    *what = "release offset must lie within one frame period";
    return fw::Status::InvalidArg;
  }
  if (config_.tof == SimBoardConfig::Tof::Usb) {
    if (!config_.paced) {
      *what = "the USB camera runs paced only";
      return fw::Status::InvalidArg;
    }
    if (drv::usbtof::validateConfig(config_.usb) != fw::Status::Ok) {
      *what = "USB camera settings out of the protocol's limits (drivers/usb_tof/PROTOCOL.md)";
      return fw::Status::InvalidArg;
    }
    usb_cam_ = std::make_unique<drv::usbtof::UsbTofCamera>(config_.usb, drv::usbtof::LibusbLinkParams{}, clock_);
    usb_frame_ = std::make_unique<hal::TofFrame>();
    if (usb_frame_->reserve(config_.usb.max_width, config_.usb.max_height) != fw::Status::Ok) {
      *what = "no memory for the USB camera's frame";
      return fw::Status::NoSpace;
    }
    kiosk_cam_ = usb_cam_.get();
  }
  if (config_.tof == SimBoardConfig::Tof::Uvc) {
    if (!config_.paced) {
      *what = "the UVC depth camera runs paced only";
      return fw::Status::InvalidArg;
    }
    if (drv::uvc::validateConfig(config_.uvc, what) != fw::Status::Ok) return fw::Status::InvalidArg;
    uvc_sys_io_ = std::make_unique<drv::v4l2::SystemIo>();
    uvc_cam_ = std::make_unique<drv::uvc::UvcDepthCamera>(config_.uvc_io ? *config_.uvc_io : *uvc_sys_io_, clock_,
                                                          config_.uvc);
    usb_frame_ = std::make_unique<hal::TofFrame>();
    // Reserved once for the configured mode: the camera's chosen mode is the nearest one that fits.
    if (usb_frame_->reserve(static_cast<uint16_t>(config_.uvc.width), static_cast<uint16_t>(config_.uvc.height)) !=
        fw::Status::Ok) {
      *what = "no memory for the UVC camera's frame";
      return fw::Status::NoSpace;
    }
    kiosk_cam_ = uvc_cam_.get();
  }
  if (!(config_.display_width_m >= 0.05f && config_.display_width_m <= 3.0f && config_.display_height_m >= 0.05f &&
        config_.display_height_m <= 3.0f)) {
    *what = "the display's width and height must lie in 0.05..3 m";
    return fw::Status::InvalidArg;
  }
  config_.render.screen = render::centredPanel(config_.display_width_m, config_.display_height_m);
  if (config_.display == DisplayOutput::Kms && fileOutputs()) {
    *what = "the KMS display has no readback: a video, snapshots or a contact sheet need the headless display";
    return fw::Status::InvalidArg;
  }
  if (rendering()) {
    const char* why = nullptr;
    if (render::validate(config_.render, &why) != fw::Status::Ok) {
      *what = why ? why : "render settings out of range";
      return fw::Status::InvalidArg;
    }
  }
  if (config_.snapshot_every == 0) {
    *what = "snapshot_every must be at least 1";
    return fw::Status::InvalidArg;
  }
  if (config_.contact_sheet_path) {
    sheet_ = std::make_unique<render::ContactSheet>();
    if (sheet_->init(config_.contact_sheet) != fw::Status::Ok) {
      *what = "contact sheet: bad grid or tile size";
      return fw::Status::InvalidArg;
    }
  }
  if (config_.webcam_device) {
    if (!config_.webcam_device[0] || std::strlen(config_.webcam_device) >= sizeof config_.webcam_v4l2.device) {
      *what = "the webcam's device path is empty or too long";
      return fw::Status::InvalidArg;
    }
    std::snprintf(config_.webcam_v4l2.device, sizeof config_.webcam_v4l2.device, "%s", config_.webcam_device);
    config_.face.calibration = config_.webcam;
    v4l2_io_ = std::make_unique<drv::v4l2::SystemIo>();
    webcam_ = std::make_unique<drv::v4l2::V4l2Camera>(config_.webcam_io ? *config_.webcam_io : *v4l2_io_, clock_,
                                                      config_.webcam_v4l2);
    face_ = std::make_unique<rt::face::FaceService>(*webcam_, clock_, eyes_);
    if (face_->init(config_.face) != fw::Status::Ok) {
      *what = "face tracker: bad parameters or webcam calibration";
      return fw::Status::InvalidArg;
    }
  }
  camera_ = std::make_unique<drv::sim::SimTofCamera>(config_.sim, sim_clock_);
  config_.pipeline.camera_to_display = config_.tof_to_display;
  const fw::Status v = rt::validate(config_.pipeline, what);
  if (v != fw::Status::Ok) return v;
  tof_slot_ = std::make_unique<fw::LatestSlot<hal::TofFrame>>();
  const hal::TofDeviceInfo mode = camera_->info();  // the frames are reserved once, for the camera's mode
  if (tof_slot_->forEachBuffer([&](hal::TofFrame& f) { return f.reserve(mode.width, mode.height); }) != fw::Status::Ok) {
    *what = "no memory for the ToF camera's frames";
    return fw::Status::NoSpace;
  }
  scene_ = std::make_unique<fw::LatestSlot<rt::SceneSnapshot>>();
  pipeline_ = std::make_unique<rt::Pipeline>(config_.pipeline, clock_);
  {
    // Sized for the camera the frames come from: the kiosk's (USB or UVC) frame as reserved above, else the
    // simulated camera's mode.
    const uint16_t pw = kiosk_cam_ ? usb_frame_->width : mode.width, ph = kiosk_cam_ ? usb_frame_->height : mode.height;
    if (pipeline_->reserveFor(pw, ph) != fw::Status::Ok) {
      *what = "no memory for the pipeline's buffers";
      return fw::Status::NoSpace;
    }
  }

  rt::exec::ExecutiveConfig ec;
  ec.paced = config_.paced;
  exec_ = std::make_unique<rt::exec::Executive>(ec, clock_);
  slots_.acquire = exec_->addStage("acquire", cfg::kBudgetAcquireUs * kUs, &SimBoard::acquireStage, this);
  slots_.detect = exec_->addStage("detect", cfg::kBudgetDetectOtherUs * kUs, &SimBoard::detectStage, this);
  slots_.pixels = exec_->addReportedStage("pixels", cfg::kBudgetPixelUs * kUs);
  slots_.knn = exec_->addReportedStage("knn", cfg::kBudgetKnnUs * kUs);
  slots_.outliers = exec_->addReportedStage("outliers", cfg::kBudgetOutlierUs * kUs);
  slots_.cluster = exec_->addReportedStage("cluster", cfg::kBudgetClusterUs * kUs);
  slots_.hand_box = exec_->addReportedStage("hand_box", cfg::kBudgetHandBoxUs * kUs);
  slots_.physics = rt::exec::kNoStage;
  if (config_.physics) {
    physics_ = std::make_unique<rt::phys::PhysicsStage>();
    const char* why = nullptr;
    const fw::Status ps = physics_->init(config_.physics_config, &why);
    if (ps != fw::Status::Ok) {
      *what = why ? why : "physics: init failed";
      return ps;
    }
    slots_.physics = exec_->addStage("physics", cfg::kBudgetPhysicsUs * kUs, &SimBoard::physicsStage, this);
  }
  slots_.publish = exec_->addStage("publish", cfg::kBudgetPublishUs * kUs, &SimBoard::publishStage, this);
  slots_.health = exec_->addStage("health", cfg::kBudgetHealthUs * kUs, &SimBoard::healthStage, this);
  FW_TRY(initHealth(what));
  if (!config_.paced) exec_->setFrameSource(&SimBoard::unpacedSource, this);

  if (config_.log_path) {
    log_ = std::make_unique<fw::log::MissLogWriter>();
    fw::log::WriterConfig wc;
    wc.path = config_.log_path;
    wc.summary = config_.journal ? &journal_ : nullptr;
    wc.journal_interval_ns = config_.journal_interval_ns;
    wc.heartbeat = [](void* ctx) {
      auto* b = static_cast<SimBoard*>(ctx);
      b->health_->beat(b->hb_logger_, b->clock_.nowNs());
    };
    wc.heartbeat_ctx = this;
    wc.kiosk_serial = config_.kiosk_serial;
    wc.config_hash = config_.config_hash;
    wc.after_watchdog_reset = health_->previousBootWasWatchdogReset();
    wc.health = [](void* ctx, fw::log::HealthSample* out) {  // the logger thread: atomics only
      auto* b = static_cast<SimBoard*>(ctx);
      const drv::usbtof::CounterSnapshot u = b->usbCounters();
      out->frames = b->frames_done_.load(std::memory_order_relaxed);
      out->kicks_withheld = b->kicks_withheld_.load(std::memory_order_relaxed);
      out->camera_lost = b->disconnects_.load(std::memory_order_relaxed) + u.disconnects;
      out->camera_back = b->reconnects_.load(std::memory_order_relaxed) + u.reconnects;
    };
    wc.health_ctx = this;
    const fw::Status s = log_->open(wc, *exec_);
    if (s != fw::Status::Ok) {
      std::snprintf(what_buf_, sizeof what_buf_, "cannot open the deadline log %s: %s", config_.log_path,
                    std::strerror(log_->lastErrno()));
      *what = what_buf_;
      return s;
    }
    exec_->setSink(log_.get());
  }
  return fw::Status::Ok;
}

fw::Status SimBoard::initHealth(const char** what) {
  health_ = std::make_unique<rt::health::Supervisor>();
  health_->setNotice(config_.status_notice);
  const auto e = health_->registerThread(rt::health::kExecutiveThread);
  const auto io = health_->registerThread(rt::health::kTofIoThread);
  // The logger thread is supervised only when there is a log to write.
  const auto lg = config_.log_path ? health_->registerThread(rt::health::kLoggerThread) : fw::Result<rt::health::ThreadId>(rt::health::ThreadId{0xff});
  if (!e.ok() || !io.ok() || !lg.ok()) {
    *what = "health supervisor: cannot register the threads";
    return fw::Status::NoSpace;
  }
  hb_exec_ = e.value();
  hb_io_ = io.value();
  hb_logger_ = lg.value();
  if (rendering()) {
    const auto r = health_->registerThread(rt::health::kRenderThread);
    if (!r.ok()) {
      *what = "health supervisor: cannot register the render thread";
      return fw::Status::NoSpace;
    }
    hb_render_ = r.value();
  }
  if (webcam_) {
    const auto c = health_->registerThread(rt::health::kCamIoThread);
    if (!c.ok()) {
      *what = "health supervisor: cannot register the webcam thread";
      return fw::Status::NoSpace;
    }
    hb_cam_ = c.value();
  }
  if (notifier_.init() != fw::Status::Ok) {
    *what = "NOTIFY_SOCKET/WATCHDOG_USEC from the service manager are malformed";
    return fw::Status::InvalidArg;
  }
  if (notifier_.active()) FW_TRY(health_->setNotifier(notifier_));
  if (config_.watchdog_device) {
    if (watchdog_.open(config_.watchdog_device) != fw::Status::Ok) {
      std::snprintf(what_buf_, sizeof what_buf_, "cannot open the hardware watchdog %s: %s", config_.watchdog_device,
                    std::strerror(watchdog_.lastErrno()));
      *what = what_buf_;
      return fw::Status::IoError;
    }
    FW_TRY(health_->addWatchdog(watchdog_, config_.watchdog_timeout_s));
  }
  if (config_.gpio_chip) {
    if (heartbeat_line_.open(config_.gpio_chip, config_.heartbeat_offset, "backreach-heartbeat", false) != fw::Status::Ok ||
        led_line_.open(config_.gpio_chip, config_.led_offset, "backreach-status", false) != fw::Status::Ok) {
      const int err = heartbeat_line_.lastErrno() ? heartbeat_line_.lastErrno() : led_line_.lastErrno();
      std::snprintf(what_buf_, sizeof what_buf_, "cannot request the heartbeat and status LED lines %u and %u on %s: %s",
                    config_.heartbeat_offset, config_.led_offset, config_.gpio_chip, std::strerror(err));
      *what = what_buf_;
      return fw::Status::IoError;
    }
    FW_TRY(health_->setHeartbeatLine(heartbeat_line_));
    FW_TRY(health_->setStatusLed(led_line_));
  }
  int64_t max_fatal = 0;
  for (uint32_t t = 0; t < health_->threadCount(); ++t)
    max_fatal = std::max(max_fatal, health_->thread(static_cast<rt::health::ThreadId>(t)).fatal_ns);
  const int64_t window = health_->supervisionWindowNs();
  if (window > 0 && max_fatal + cfg::kFramePeriodNs >= window) {
    *what = "the watchdog period (WATCHDOG_USEC, or the hardware watchdog's timeout) must exceed the slowest "
            "thread's fatal threshold plus one frame";
    return fw::Status::InvalidArg;
  }
  for (uint32_t i = 0; i < config_.hang_count && i < 4; ++i)
    if (!health_->findThread(config_.hangs[i].thread).ok()) {
      *what = "unknown thread in a hang fault (executive, tof_io, logger)";
      return fw::Status::InvalidArg;
    }
  return fw::Status::Ok;
}

void SimBoard::healthStage(void* ctx, rt::exec::FrameContext& fc) {
  auto* b = static_cast<SimBoard*>(ctx);
  for (uint32_t i = 0; i < b->config_.hang_count && i < 4; ++i)
    if (b->config_.hangs[i].frame == fc.frame) {
      b->health_->hangThread(b->health_->findThread(b->config_.hangs[i].thread).value());
      b->hang_at_ns_ = b->clock_.nowNs();
    }
  // Unpaced there is no sensor thread: the frame source stands in for it.
  b->last_health_ = b->health_->check(b->clock_.nowNs());
  b->kicks_withheld_.store(b->health_->counters().kicks_withheld, std::memory_order_relaxed);
  b->frames_done_.fetch_add(1, std::memory_order_relaxed);  // the frame's last stage: progress for watchers
}

fw::Status SimBoard::injectStall(const char* stage, uint64_t frame, int64_t duration_ns, uint32_t repeat, uint64_t every) {
  if (!exec_ || !stage) return fw::Status::InvalidArg;
  for (uint32_t s = 0; s < exec_->stageCount(); ++s)
    if (!std::strcmp(exec_->stageName(static_cast<uint8_t>(s)), stage))
      return exec_->injectStall({static_cast<uint8_t>(s), frame, duration_ns, repeat, every});
  return fw::Status::InvalidArg;
}

const SensorFault* SimBoard::faultFor(uint64_t i, SensorFault::Kind k) const {
  for (uint32_t f = 0; f < config_.sensor_fault_count; ++f) {
    const SensorFault& s = config_.sensor_faults[f];
    if (s.kind != k || i < s.first_frame) continue;
    if (s.every ? (i - s.first_frame) % s.every < s.count : i < s.first_frame + s.count) return &s;
  }
  return nullptr;
}

bool SimBoard::produce(uint64_t i, int64_t t_capture_ns) {
  if (faultFor(i, SensorFault::kUnplug)) {
    if (!unplugged_.exchange(true)) disconnects_.fetch_add(1, std::memory_order_relaxed);
    unplugged_frames_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  if (unplugged_.exchange(false)) {
    // Plugged back in: the camera may have been knocked, so the frame path relearns the background.
    reconnects_.fetch_add(1, std::memory_order_relaxed);
    relearn_.store(true, std::memory_order_release);
  }
  if (faultFor(i, SensorFault::kDrop)) {
    sensor_dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  hal::TofFrame& f = tof_slot_->back();
  camera_->render(static_cast<uint32_t>(i), f, nullptr);
  f.seq = static_cast<uint32_t>(i);
  f.t_capture_ns = t_capture_ns;
  if (const SensorFault* b = faultFor(i, SensorFault::kBad)) {
    damage(f, i, b->first_frame);
    bad_frames_.fetch_add(1, std::memory_order_relaxed);
  }
  return true;
}

void SimBoard::damage(hal::TofFrame& f, uint64_t i, uint64_t first) {
  const uint32_t n = uint32_t{f.width} * f.height;
  switch ((i - first) % 4) {
    case 0:  // a torn header: no geometry
      f.width = 0;
      break;
    case 1:  // a stale timestamp: ten seconds back
      f.t_capture_ns -= 10'000'000'000;
      break;
    case 2:  // nothing measured: every pixel invalid
      for (uint32_t p = 0; p < n; ++p) {
        f.z[p] = 0.0f;
        f.amplitude[p] = 0;
      }
      break;
    default: {  // full-amplitude noise at random depths (the worst case for the point budget)
      drv::sim::SplitMix64 rng(drv::sim::frameSeed(config_.sim.seed ^ 0xbadull, i));
      const hal::TofIntrinsics& k = f.intrinsics;
      for (uint32_t p = 0; p < n; ++p) {
        const float z = 0.2f + 2.5f * rng.uniform();
        const float u = static_cast<float>(p % f.width), v = static_cast<float>(p / f.width);
        f.x[p] = (u - k.cx) * z / k.fx;
        f.y[p] = (v - k.cy) * z / k.fy;
        f.z[p] = z;
        f.distance_m[p] = std::sqrt(f.x[p] * f.x[p] + f.y[p] * f.y[p] + z * z);
        f.amplitude[p] = static_cast<uint16_t>(2000 + (rng.next() & 0x3ff));
      }
      break;
    }
  }
}

bool SimBoard::acceptable(const hal::TofFrame& f) {
  const hal::TofIntrinsics& k = f.intrinsics;
  const bool ok = f.width == cfg::kTofWidth && f.height == cfg::kTofHeight && std::isfinite(k.fx) && std::isfinite(k.fy) &&
                  k.fx > 0 && k.fy > 0 && std::isfinite(k.cx) && std::isfinite(k.cy) &&
                  f.t_capture_ns > last_accepted_capture_ns_;
  if (!ok) {
    rejected_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  last_accepted_capture_ns_ = f.t_capture_ns;
  return true;
}

void SimBoard::ioThread() {
  for (uint64_t i = 0; io_running_.load(std::memory_order_relaxed); ++i) {
    health_->beat(hb_io_, clock_.nowNs());
    const int64_t t_capture = t0_ns_ + static_cast<int64_t>(i) * cfg::kFramePeriodNs;
    if (!produce(i, t_capture)) {
      clock_.sleepUntilNs(t_capture);
      continue;
    }
    const SensorFault* d = faultFor(i, SensorFault::kDelay);
    clock_.sleepUntilNs(t_capture + (d ? d->delay_ns : 0));
    if (recorder_) (void)recorder_->push(tof_slot_->back().view(), clock_.nowNs());  // never blocks; drops counted
    if (bb_) (void)bb_->push(tof_slot_->back().view(), clock_.nowNs());
    tof_slot_->publish();
    sensor_frames_.fetch_add(1, std::memory_order_relaxed);
  }
}

bool SimBoard::unpacedSource(void* ctx, uint64_t frame) {
  auto* b = static_cast<SimBoard*>(ctx);
  if (b->stop_.load(std::memory_order_relaxed)) return false;
  b->health_->beat(b->hb_io_, b->clock_.nowNs());
  // Unpaced, every published scene is rendered before the next frame is produced (outside any frame), so a
  // video of a replay-speed run holds every frame; a display alone takes the latest scene.
  if (b->fileOutputs())
    while (b->render_running_.load() && b->rendered_.load(std::memory_order_acquire) < b->published_.load(std::memory_order_acquire)) {
      struct timespec ts{0, 500'000};
      nanosleep(&ts, nullptr);
    }
  // Unpaced, the source stands in for the sensor and may wait (outside any frame) for the recorder to keep
  // up, so that a replay-speed recording holds every frame; paced, the recorder drops and counts instead.
  for (int spins = 0; spins < 2000; ++spins) {
    const bool rec_full = b->recorder_ && b->recorder_->queued() + 1 >= b->config_.recorder.slots;
    const bool bb_full = b->bb_ && b->bb_->queued() + 1 >= b->config_.blackbox.slots;
    if (!rec_full && !bb_full) break;
    struct timespec ts{0, 1'000'000};
    nanosleep(&ts, nullptr);
  }
  // The frame keeps the sensor's own timeline (capture i at i * 45 ms), so the tracker's filters see the
  // same times as in a paced run; the executive measures age and latency from the hand-over instead.
  const SensorFault* d = b->faultFor(frame, SensorFault::kDelay);
  b->delivered_ns_ = b->clock_.nowNs() - (d ? d->delay_ns : 0);
  if (b->produce(frame, static_cast<int64_t>(frame) * cfg::kFramePeriodNs)) {
    if (b->recorder_) (void)b->recorder_->push(b->tof_slot_->back().view(), b->clock_.nowNs());
    if (b->bb_) (void)b->bb_->push(b->tof_slot_->back().view(), b->clock_.nowNs());
    b->tof_slot_->publish();
    b->sensor_frames_.fetch_add(1, std::memory_order_relaxed);
  }
  return true;
}

void SimBoard::renderThread() {
  // EGL is bound to the thread that makes the context current: open everything here.
  render::Surface* surface = nullptr;
  bool ok = false;
  if (config_.display == DisplayOutput::Kms) {
    kms_ = std::make_unique<render::KmsSurface>();
    ok = kms_->open(config_.kms, &render_error_) == fw::Status::Ok;
    surface = kms_.get();
  } else {
    surface_ = std::make_unique<render::HeadlessSurface>();
    ok = surface_->open(config_.surface, &render_error_) == fw::Status::Ok;
    surface = surface_.get();
  }
  renderer_ = std::make_unique<render::Renderer>(clock_);
  ok = ok && renderer_->init(config_.render, *surface, &render_error_) == fw::Status::Ok;
  if (ok && config_.video_path)
    ok = y4m_.open(config_.video_path, config_.surface.width, config_.surface.height, 200, 9, render::Chroma::C420,
                   &render_error_) == fw::Status::Ok;
  const size_t rgb_bytes = fileOutputs() ? size_t{config_.surface.width} * config_.surface.height * 3 : 0;
  fw::io::ImageRgb8 img;  // the readback buffer, reserved once
  img.width = config_.surface.width;
  img.height = config_.surface.height;
  img.pixels.assign(rgb_bytes, 0);
  if (ok) {
    // One frame before supervision starts: the first frame compiles the shaders (seconds on a loaded
    // software renderer), which would otherwise read as a hung render thread.
    render::FrameStats warm;
    (void)renderer_->render(scene_->front(), eyes_.front(), &warm);
  }
  if (!ok) render_failed_.store(true);
  render_ready_.store(true);
  if (!ok) return;
  // The headless display stands in for a panel: it takes at most one frame per camera period (a fast,
  // unpaced run would otherwise render without pause and starve the frame path); KMS waits for its flips.
  const bool display_paced = config_.display == DisplayOutput::Headless && !fileOutputs();
  int64_t next_render_ns = 0;
  while (render_running_.load(std::memory_order_relaxed)) {
    health_->beat(hb_render_, clock_.nowNs());
    if (display_paced && clock_.nowNs() < next_render_ns) {
      struct timespec ts{0, 1'000'000};
      nanosleep(&ts, nullptr);
      continue;
    }
    if (!scene_->update()) {
      struct timespec ts{0, 1'000'000};
      nanosleep(&ts, nullptr);
      continue;
    }
    const rt::SceneSnapshot& sc = scene_->front();
    // The face thread publishes the eyes from the webcam; without one the scripted viewer stands in for it,
    // with the eyes at the scene's sensor time.
    if (!face_) viewer_.publish(sc.t_capture_ns, eyes_);
    (void)eyes_.update();
    rt::EyePositions eyes = eyes_.front();
    if (faultFor(sc.frame, SensorFault::kFaceLost)) {
      eyes = rt::EyePositions{};  // the face is lost: the default viewing position
      eyes.t_ns = sc.t_capture_ns;
      face_lost_.fetch_add(1, std::memory_order_relaxed);
    }
    const int64_t t0 = clock_.nowNs();
    next_render_ns = t0 + cfg::kFramePeriodNs;
    render::FrameStats fs;
    (void)renderer_->render(sc, eyes, &fs);
    if (fileOutputs() && surface->readRgb(img.pixels.data(), rgb_bytes, &render_error_) == fw::Status::Ok) {
      if (config_.video_path) (void)y4m_.writeFrame(img.pixels.data(), rgb_bytes, &render_error_);
      // A snapshot (and a contact-sheet tile) of the first frame rendered at or after each multiple of
      // snapshot_every: a renderer that falls behind skips frames, never a snapshot.
      const bool snap = sc.frame >= next_snapshot_frame_;
      if (snap) next_snapshot_frame_ = (sc.frame / config_.snapshot_every + 1) * config_.snapshot_every;
      if (sheet_ && snap) (void)sheet_->add(img.pixels.data(), img.width, img.height, sc.frame, sc.t_capture_ns);
      if (config_.snapshot_dir && snap) {
        char path[512];
        std::snprintf(path, sizeof path, "%s/frame_%05llu.png", config_.snapshot_dir, (unsigned long long)sc.frame);
        fw::io::IoError ioe;
        if (fw::io::writePng(path, img, &ioe) == fw::Status::Ok) ++snapshots_;
      }
    }
    render_time_.add(clock_.nowNs() - t0);
    frames_drawn_.fetch_add(1, std::memory_order_relaxed);
    // Scenes published while this one rendered are skipped (paced) or were waited for (unpaced).
    rendered_.store(published_.load(std::memory_order_acquire), std::memory_order_release);
  }
  if (config_.video_path) (void)y4m_.close(&render_error_);
  renderer_->shutdown();
}

void SimBoard::faceThread() {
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
        fw::Status s = webcam_->open();
        if (s == fw::Status::Ok) s = webcam_->startStream();
        if (s == fw::Status::Ok) {
          streaming = true;
          continue;
        }
        webcam_->close();
        webcam_open_failures_.fetch_add(1, std::memory_order_relaxed);
        next_try_ns = now + kRetryNs;
      }
      struct timespec ts{0, 50'000'000};
      nanosleep(&ts, nullptr);
      continue;
    }
    const fw::Status s = face_->step();  // bounded wait for a frame; publishes the eyes (or their hold)
    if (s == fw::Status::Ok || s == fw::Status::Timeout) continue;  // a timeout has waited already
    if (s == fw::Status::NotReady && !webcam_->streaming() && !webcam_->disconnected()) {
      // Open but no longer streaming (a stream restart failed): start over from the open.
      webcam_->close();
      streaming = false;
      next_try_ns = now;
      continue;
    }
    // Unplugged (the driver re-opens it with backoff), I/O errors, bad buffers: never spin.
    struct timespec ts{0, 20'000'000};
    nanosleep(&ts, nullptr);
  }
  webcam_->stopStream();
  webcam_->close();
}

void SimBoard::acquireStage(void* ctx, rt::exec::FrameContext& fc) {
  auto* b = static_cast<SimBoard*>(ctx);
  b->health_->beat(b->hb_exec_, b->clock_.nowNs());
  // The previous frame missed its deadline: the black box keeps the frames around it (wait-free).
  if (b->bb_ && b->exec_->counters().misses != b->bb_misses_seen_) {
    b->bb_misses_seen_ = b->exec_->counters().misses;
    (void)b->bb_->trigger(fw::rec::MarkReason::DeadlineMiss, b->last_seq_, b->last_capture_ns_);
  }
  if (b->kiosk_cam_) {
    // The camera's own I/O thread reconnects and resyncs (and beats tof_io itself); poll() only copies out
    // its latest frame. A missing camera is a counted condition, not a hang.
    if (b->kiosk_cam_->poll(*b->usb_frame_) != fw::Status::Ok) return;
    b->current_ = b->usb_frame_.get();
    b->last_seq_ = b->current_->seq;
    fc.have_frame = true;
    fc.t_capture_ns = b->current_->t_capture_ns;
    fc.sensor_age_ns = b->clock_.nowNs() - fc.t_capture_ns;
    return;
  }
  if (!b->tof_slot_->update()) return;  // nothing new since the last frame: the scene stands
  const hal::TofFrame& f = b->tof_slot_->front();
  if (!b->acceptable(f)) return;  // a damaged frame is counted and dropped; the scene stands
  b->current_ = &f;
  b->last_seq_ = f.seq;
  fc.have_frame = true;
  fc.t_capture_ns = b->config_.paced ? f.t_capture_ns : b->delivered_ns_;
  fc.sensor_age_ns = b->clock_.nowNs() - fc.t_capture_ns;
}

void SimBoard::detectStage(void* ctx, rt::exec::FrameContext& fc) {
  auto* b = static_cast<SimBoard*>(ctx);
  if (b->relearn_.exchange(false, std::memory_order_acq_rel)) {
    b->pipeline_->relearnBackground();  // the camera came back: it may look at another scene
    b->pipeline_->resetTracking();
  }
  if (!fc.have_frame) return;
  if (b->pipeline_->processFrame(b->current_->view(), b->result_) != fw::Status::Ok) return;
  b->have_result_ = true;
  const auto& ns = b->result_.stage_ns;
  fc.report(b->slots_.pixels, ns[rt::kStagePixels]);
  fc.report(b->slots_.knn, ns[rt::kStageKnn]);
  fc.report(b->slots_.outliers, ns[rt::kStageOutliers]);
  fc.report(b->slots_.cluster, ns[rt::kStageCluster]);
  fc.report(b->slots_.hand_box, ns[rt::kStageHandBox]);
}

void SimBoard::physicsStage(void* ctx, rt::exec::FrameContext&) {
  // Every period, frame or not: the world's time runs at the frame rate; without a new sensor frame the
  // hand stays where it was last seen.
  auto* b = static_cast<SimBoard*>(ctx);
  if (b->physics_->step(b->result_) != fw::Status::Ok) ++b->physics_errors_;
}

void SimBoard::publishStage(void* ctx, rt::exec::FrameContext& fc) {
  auto* b = static_cast<SimBoard*>(ctx);
  if (!fc.have_frame) return;  // the last published scene stands
  rt::SceneSnapshot& s = b->scene_->back();
  const rt::FrameResult& r = b->result_;
  s.frame = fc.frame;
  s.t_capture_ns = b->current_->t_capture_ns;
  b->last_capture_ns_ = s.t_capture_ns;
  if (b->bb_ && r.state == rt::TrackState::Lost && b->bb_last_state_ != rt::TrackState::Lost)
    (void)b->bb_->trigger(fw::rec::MarkReason::TrackingLost, r.seq, s.t_capture_ns);
  b->bb_last_state_ = r.state;
  s.table_y = drv::sim::kTableY;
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
  if (r.hand) {
    b->hash_ = fnv(b->hash_, &r.seq, sizeof r.seq);
    b->hash_ = fnv(b->hash_, &r.box_display, sizeof r.box_display);
    b->hand_frames_.fetch_add(1, std::memory_order_relaxed);
  }
}

fw::Status SimBoard::run(uint64_t frames) {
  stop_.store(false, std::memory_order_relaxed);
  if (config_.record_path) {
    recorder_ = std::make_unique<fw::rec::Recorder>(config_.recorder);
    if (recorder_->start(config_.record_path, camera_->info(), config_.pipeline, &record_error_) != fw::Status::Ok)
      return fw::Status::IoError;
  }
  if (config_.blackbox_dir) {
    if (mkdir(config_.blackbox_dir, 0755) != 0 && errno != EEXIST) {
      std::snprintf(record_error_.text, sizeof record_error_.text, "%s: cannot create: %s", config_.blackbox_dir, std::strerror(errno));
      return fw::Status::IoError;
    }
    bb_ = std::make_unique<fw::rec::BlackBox>(config_.blackbox);
    if (bb_->start(config_.blackbox_dir, camera_->info(), config_.pipeline, &record_error_) != fw::Status::Ok)
      return fw::Status::IoError;
  }
  if (log_) (void)log_->start();
  // The executive's thread sets itself up first (mlockall and SCHED_FIFO take a while), then the sensor
  // clock starts, so that the first frames are not late because of the set-up.
  std::atomic<int> phase{0};  // 0 setting up, 1 ready, 2 go, 3 done
  int64_t first_release = -1;
  std::thread rt_thread([this, frames, &phase, &first_release] {
    rt_outcome_ = rt::exec::becomeRealtime(config_.rt_priority, config_.lock_memory);
    if (config_.on_rt_thread) config_.on_rt_thread(config_.on_rt_thread_ctx);
    phase.store(1);
    while (phase.load() < 2) {
      struct timespec ts{0, 1'000'000};
      nanosleep(&ts, nullptr);
    }
    if (!abort_run_.load()) exec_->run(frames, first_release);
    phase.store(3);
  });
  while (phase.load() < 1) {
    struct timespec ts{0, 1'000'000};
    nanosleep(&ts, nullptr);
  }
  std::thread render_thread;
  if (rendering()) {
    if (config_.snapshot_dir && mkdir(config_.snapshot_dir, 0755) != 0 && errno != EEXIST) {
      std::snprintf(render_error_.text, sizeof render_error_.text, "%s: cannot create: %s", config_.snapshot_dir, std::strerror(errno));
      abort_run_.store(true);
      phase.store(2);
      rt_thread.join();
      return fw::Status::IoError;
    }
    render_running_.store(true);
    render_thread = std::thread([this] { renderThread(); });
    while (!render_ready_.load()) {
      struct timespec ts{0, 1'000'000};
      nanosleep(&ts, nullptr);
    }
    if (render_failed_.load()) {
      render_running_.store(false);
      render_thread.join();
      abort_run_.store(true);
      phase.store(2);
      rt_thread.join();
      return fw::Status::IoError;
    }
  }
  if (webcam_) {
    face_running_.store(true);
    face_thread_ = std::thread([this] { faceThread(); });
  }
  std::thread io;
  if (kiosk_cam_) {
    // startStream() opens the camera and tries the first connect; a camera not there yet is fine (its I/O
    // thread keeps trying with backoff, and the frames say "no sensor frame" meanwhile).
    auto beat = [](void* ctx) {
      auto* self = static_cast<SimBoard*>(ctx);
      self->health_->beat(self->hb_io_, self->clock_.nowNs());
    };
    if (usb_cam_) usb_cam_->setHeartbeat(beat, this);
    if (uvc_cam_) uvc_cam_->setHeartbeat(beat, this);
    if (kiosk_cam_->startStream() != fw::Status::Ok) {
      std::snprintf(render_error_.text, sizeof render_error_.text, "the ToF camera's I/O thread did not start");
      abort_run_.store(true);
      phase.store(2);
      rt_thread.join();
      render_running_.store(false);
      if (render_thread.joinable()) render_thread.join();
      return fw::Status::IoError;
    }
  } else if (config_.paced) {
    t0_ns_ = clock_.nowNs() + 100'000'000;  // frame 0 is rendered before its capture time
    first_release = t0_ns_ + config_.release_offset_ns;
    io_running_.store(true);
    io = std::thread([this] {
      // The sensor side runs just below the executive, as the kiosk's USB I/O thread does.
      if (config_.rt_priority > 1) (void)rt::exec::becomeRealtime(config_.rt_priority - 1, false);
      ioThread();
    });
  }
  (void)health_->start(clock_.nowNs());
  phase.store(2);
  while (phase.load() < 3) {
    if (stop_.load(std::memory_order_relaxed)) exec_->stop();
    struct timespec ts{0, 20'000'000};
    nanosleep(&ts, nullptr);
  }
  rt_thread.join();
  io_running_.store(false);
  if (io.joinable()) io.join();
  face_running_.store(false);
  if (face_thread_.joinable()) face_thread_.join();
  if (kiosk_cam_) {
    kiosk_cam_->stopStream();
    kiosk_cam_->close();
  }
  // Let the renderer finish the last scene, then stop it.
  for (int i = 0; i < 2000 && rendering() && rendered_.load() < published_.load(); ++i) {
    struct timespec ts{0, 1'000'000};
    nanosleep(&ts, nullptr);
  }
  render_running_.store(false);
  if (render_thread.joinable()) render_thread.join();
  fw::Status sheet_status = fw::Status::Ok;
  if (sheet_ && sheet_->tiles() > 0) {
    fw::io::IoError ioe;
    sheet_status = sheet_->write(config_.contact_sheet_path, &ioe);
    if (sheet_status != fw::Status::Ok)
      std::snprintf(render_error_.text, sizeof render_error_.text, "contact sheet: %s", ioe.text);
  }
  if (log_) log_->stop();
  health_->shutdown();  // STOPPING=1, magic close of the hardware watchdog, LED off
  if (recorder_ && recorder_->stop(&record_error_) != fw::Status::Ok) return fw::Status::IoError;
  if (bb_ && bb_->stop(&record_error_) != fw::Status::Ok) return fw::Status::IoError;
  return sheet_status == fw::Status::Ok ? fw::Status::Ok : fw::Status::IoError;
}

}  // namespace board
