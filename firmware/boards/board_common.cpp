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
