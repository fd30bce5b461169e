#include <cerrno>
#include <cstdio>
#include <cstring>

#include "firmware/boards/board.hpp"

#include "drivers/sim/fault_script.hpp"

namespace boards {

fw::Status BoardDisplay::open(fw::ErrorText* err) {
  if (kind_ == DisplayOutput::Kms) {
    kms_ = std::make_unique<render::KmsSurface>();
    return kms_->open(kms_cfg_, err);
  }
  headless_ = std::make_unique<render::HeadlessSurface>();
  return headless_->open(headless_cfg_, err);
}

render::Surface& BoardDisplay::surface() {
  if (kms_) return *kms_;
  return *headless_;
}

void BoardDisplay::close() {
  kms_.reset();
  headless_.reset();
}

app::AppConfig Board::appConfig(const BoardConfig& config) const {
  app::AppConfig a = config;  // the application's part
  a.face_lost_count = 0;
  for (uint32_t f = 0; f < config.sensor_fault_count && f < kMaxSensorFaults; ++f) {
    const SensorFault& s = config.sensor_faults[f];
    if (s.kind != SensorFault::kFaceLost || a.face_lost_count >= app::kMaxFaceLost) continue;
    a.face_lost[a.face_lost_count++] = {s.first_frame, s.count, s.every};
  }
  return a;
}

fw::Status Board::initCommon(const BoardConfig& config, hal::TofCamera& tof, uint16_t w, uint16_t h,
                             fw::ErrorText* what) {
  hal_ = std::make_unique<app::Hal>(app::Hal{clock_, tof});
  app::Hal& hal = *hal_;
  hal.tof_width = w;
  hal.tof_height = h;
  uint32_t face_lost = 0;
  for (uint32_t f = 0; f < config.sensor_fault_count && f < kMaxSensorFaults; ++f)
    face_lost += config.sensor_faults[f].kind == SensorFault::kFaceLost;
  if (face_lost > app::kMaxFaceLost) {
    return fw::fail(what, fw::Status::InvalidArg, "too many face-lost faults (at most 8)");
  }
  if (config.webcam_device) {
    drv::v4l2::V4l2Config v = config.webcam_v4l2;
    if (!config.webcam_device[0] || std::strlen(config.webcam_device) >= sizeof v.device) {
      return fw::fail(what, fw::Status::InvalidArg, "the webcam's device path is empty or too long");
    }
    std::snprintf(v.device, sizeof v.device, "%s", config.webcam_device);
    v4l2_io_ = std::make_unique<drv::v4l2::SystemIo>();
    webcam_ = std::make_unique<drv::v4l2::V4l2Camera>(config.webcam_io ? *config.webcam_io : *v4l2_io_, clock_, v);
    hal.webcam = webcam_.get();
  }
  const bool files = config.video_path || config.snapshot_dir || config.contact_sheet_path;
  if (files || config.display != DisplayOutput::None) {
    // Files need a readback: they render headless unless a display was asked for (the application refuses
    // files on the KMS display).
    const DisplayOutput kind = config.display == DisplayOutput::None ? DisplayOutput::Headless : config.display;
    display_ = std::make_unique<BoardDisplay>(kind, config.surface, config.kms);
    hal.display = display_.get();
    hal.display_readback = display_->readback();
  }
  if (notifier_.init() != fw::Status::Ok) {
    return fw::fail(what, fw::Status::InvalidArg, "NOTIFY_SOCKET/WATCHDOG_USEC from the service manager are malformed");
  }
  if (notifier_.active()) hal.service = &notifier_;
  if (config.watchdog_device) {
    if (watchdog_.open(config.watchdog_device) != fw::Status::Ok) {
      return fw::fail(what, fw::Status::IoError, "cannot open the hardware watchdog %s: %s", config.watchdog_device,
                      std::strerror(watchdog_.lastErrno()));
    }
    hal.watchdog = &watchdog_;
  }
  if (config.gpio_chip) {
    if (heartbeat_line_.open(config.gpio_chip, config.heartbeat_offset, "backreach-heartbeat", false) !=
            fw::Status::Ok ||
        led_line_.open(config.gpio_chip, config.led_offset, "backreach-status", false) != fw::Status::Ok) {
      const int err = heartbeat_line_.lastErrno() ? heartbeat_line_.lastErrno() : led_line_.lastErrno();
      return fw::fail(what, fw::Status::IoError,
                      "cannot request the heartbeat and status LED lines %u and %u on %s: %s", config.heartbeat_offset,
                      config.led_offset, config.gpio_chip, std::strerror(err));
    }
    hal.heartbeat_line = &heartbeat_line_;
    hal.status_led = &led_line_;
  }
  return fw::Status::Ok;
}

namespace {

// A board's ToF camera through the HAL for the start-up calibration: its frames as they come, polled every
// 5 ms on the board's clock; the hardware watchdog and the service manager's fed once a second meanwhile
// (the application is not running yet). The installer's hand touches the targets (each new one is handed to
// config.calibration_target).
class HalCalibrationCamera final : public CalibrationCamera {
 public:
  HalCalibrationCamera(const app::Hal& h, const BoardConfig& c) : hal_(h), c_(c) {
    width = h.tof_width;
    height = h.tof_height;
    display = h.display;
    readback = h.display_readback;
    max_idle_polls = 2'000;  // 10 s without a frame
  }
  hal::TofCamera& camera() override { return hal_.tof; }
  int64_t nowNs() const override { return hal_.clock.nowNs(); }
  void wait() override {
    const int64_t now = hal_.clock.nowNs();
    if (now - fed_ns_ >= 1'000'000'000) {
      fed_ns_ = now;
      if (hal_.watchdog) (void)hal_.watchdog->keepalive();
      if (hal_.service) (void)hal_.service->watchdog();
    }
    hal_.clock.sleepUntilNs(now + kPollNs);
  }
  void aim(hal::Vec3 target) override {
    if (c_.calibration_target) c_.calibration_target(c_.calibration_target_ctx, index_++, target);
  }
  void leave() override {
    if (c_.calibration_target) c_.calibration_target(c_.calibration_target_ctx, -1, {});
  }

 private:
  static constexpr int64_t kPollNs = 5'000'000;
  const app::Hal& hal_;
  const BoardConfig& c_;
  int64_t fed_ns_ = 0;
  int index_ = 0;
};

}  // namespace

StartCalibrationResult Board::startupCalibration(const fw::config::LoadedConfig& file, const BoardConfig& config,
                                                 const char* config_path) {
  if (!config.calibration.on_start) return StartCalibrationResult::Off;
  HalCalibrationCamera cam(*hal_, config);
  return boards::startupCalibration(file, config, config_path, cam);
}

SimCameraCounters cameraCountersOf(const drv::sim::FaultyTofCamera* faults) {
  if (faults == nullptr) return {};
  const drv::sim::FaultCounters c = faults->counters();
  SimCameraCounters s;
  s.disconnects = c.disconnects;
  s.reconnects = c.reconnects;
  s.unplugged_frames = c.unplugged_frames;
  s.bad_frames = c.bad_frames;
  return s;
}

}  // namespace boards
