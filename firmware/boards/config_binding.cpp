#include "firmware/boards/config_binding.hpp"

#include <algorithm>
#include <cstring>

#include "drivers/usb_tof/tof_protocol.hpp"

namespace boards {

namespace {

using fw::config::BoardSettings;

// The settings' copies of the drivers' sizes and enums must stay theirs.
static_assert(sizeof(drv::v4l2::V4l2Config::device) == fw::config::kMaxWebcamDeviceChars + 1);
static_assert(drv::usbtof::kSerialBytes == fw::config::kUsbSerialChars);
static_assert(sizeof(drv::usbtof::StreamerConfig::serial) == sizeof(BoardSettings::Usb::serial));
static_assert(sizeof(drv::uvc::UvcDepthConfig::serial) == sizeof(BoardSettings::Uvc::serial));
static_assert(sizeof(kinect2::CameraConfig::serial) >= sizeof(BoardSettings::Usb::serial));
static_assert(drv::sim::kRecommendedAmplitudeThreshold == fw::config::kSimAmplitudeThreshold);
static_assert(static_cast<int>(DisplayOutput::None) == static_cast<int>(BoardSettings::Display::None) &&
              static_cast<int>(DisplayOutput::Headless) == static_cast<int>(BoardSettings::Display::Headless) &&
              static_cast<int>(DisplayOutput::Kms) == static_cast<int>(BoardSettings::Display::Kms));
using Anaglyph = BoardSettings::Render::Anaglyph;
static_assert(static_cast<int>(render::AnaglyphMode::ColourMask) == static_cast<int>(Anaglyph::ColourMask) &&
              static_cast<int>(render::AnaglyphMode::Dubois) == static_cast<int>(Anaglyph::Dubois) &&
              static_cast<int>(render::AnaglyphMode::LeftOnly) == static_cast<int>(Anaglyph::LeftOnly) &&
              static_cast<int>(render::AnaglyphMode::RightOnly) == static_cast<int>(Anaglyph::RightOnly));
static_assert(static_cast<int>(drv::uvc::Infrared::Auto) == static_cast<int>(BoardSettings::Uvc::Infrared::Auto) &&
              static_cast<int>(drv::uvc::Infrared::Off) == static_cast<int>(BoardSettings::Uvc::Infrared::Off));

const char* opt(const char* s) { return s[0] ? s : nullptr; }

}  // namespace

BoardConfig::Tof tofOf(const char* board_name, const char* tof_driver) {
  if (std::strcmp(board_name, "kiosk") != 0) return BoardConfig::Tof::Sim;
  if (!std::strcmp(tof_driver, "uvc")) return BoardConfig::Tof::Uvc;
  if (!std::strcmp(tof_driver, "kinect2")) return BoardConfig::Tof::Kinect2;
  return BoardConfig::Tof::Usb;
}

BoardConfig boardConfigOf(const fw::config::LoadedConfig& c) {
  BoardConfig b{};
  const BoardSettings& s = c.board;
  b.pipeline = s.pipeline;
  b.workers = s.workers;
  b.tof_to_display = s.tof_to_display;
  b.webcam.intrinsics.width = s.webcam.intrinsics.width;
  b.webcam.intrinsics.height = s.webcam.intrinsics.height;
  b.webcam.intrinsics.fx = s.webcam.intrinsics.fx;
  b.webcam.intrinsics.fy = s.webcam.intrinsics.fy;
  b.webcam.intrinsics.cx = s.webcam.intrinsics.cx;
  b.webcam.intrinsics.cy = s.webcam.intrinsics.cy;
  b.webcam.cam_to_display = s.webcam.cam_to_display;
  b.display_width_m = s.display_width_m;
  b.display_height_m = s.display_height_m;
  b.display = static_cast<DisplayOutput>(s.display);
  b.render.anaglyph = static_cast<render::AnaglyphMode>(s.render.anaglyph);
  b.rt_priority = s.rt_priority;
  b.lock_memory = s.lock_memory;
  b.point_budget.adaptive = s.point_budget.adaptive;
  b.point_budget.min_points = s.point_budget.min_points;
  b.physics = s.physics;
  b.journal = s.journal;
  b.journal_interval_ns = s.journal_interval_ns;
  b.blackbox_memory_mb = s.blackbox_memory_mb;
  b.watchdog_timeout_s = s.watchdog_timeout_s;
  b.executive_fatal_ms = s.executive_fatal_ms;
  b.min_fatal_ms = s.min_fatal_ms;
  b.start_timeout_ns = s.start_timeout_ns;
  b.heartbeat_offset = s.heartbeat_offset;
  b.led_offset = s.led_offset;
  b.snapshot_every = s.snapshot_every;
  std::memcpy(b.usb.serial, s.usb.serial, sizeof b.usb.serial);
  b.uvc.vid = s.uvc.vid;
  b.uvc.pid = s.uvc.pid;
  std::memcpy(b.uvc.serial, s.uvc.serial, sizeof b.uvc.serial);
  b.uvc.width = s.uvc.width;
  b.uvc.height = s.uvc.height;
  b.uvc.fps = s.uvc.fps;
  b.uvc.depth_unit_mm = s.uvc.depth_unit_mm;
  b.uvc.intrinsics = s.uvc.intrinsics;
  b.uvc.infrared = static_cast<drv::uvc::Infrared>(s.uvc.infrared);
  b.kinect2.decimate = s.kinect2.decimate;
  b.calibration.on_start = s.calibration.on_start;
  b.calibration.columns = s.calibration.columns;
  b.calibration.rows = s.calibration.rows;
  b.calibration.depth_near_m = s.calibration.depth_near_m;
  b.calibration.depth_far_m = s.calibration.depth_far_m;
  b.calibration.hold_s = s.calibration.hold_s;
  b.calibration.width_m = s.calibration.width_m;
  b.calibration.height_m = s.calibration.height_m;
  b.calibration.strays = s.calibration.strays;
  b.calibration.finger_radius_mm = s.calibration.finger_radius_mm;
  b.calibration.output = opt(c.calibration_output);
  // The Kinect v2 is picked by camera.serial, as the USB module is (its serial comes from its commands).
  std::memcpy(b.kinect2.serial, s.usb.serial, std::min(sizeof b.kinect2.serial - 1, sizeof s.usb.serial));
  // Paths: the file's buffers ("" = none).
  b.log_path = opt(c.deadline_log);
  b.blackbox_dir = opt(c.blackbox_dir);
  b.webcam_device = opt(c.webcam_device);
  b.watchdog_device = opt(c.watchdog_device);
  b.gpio_chip = opt(c.gpio_chip);
  b.kms.device = c.drm_device;
  b.video_path = opt(c.video_path);
  b.snapshot_dir = opt(c.snapshot_dir);
  b.contact_sheet_path = opt(c.contact_sheet_path);
  b.record_path = opt(c.record_path);
  b.paced = c.paced;
  b.tof = tofOf(c.board_name, c.tof_driver);
  return b;
}

BoardSettings settingsOf(const BoardConfig& b) {
  BoardSettings s{};
  s.pipeline = b.pipeline;
  s.workers = b.workers;
  s.tof_to_display = b.tof_to_display;
  s.webcam.intrinsics.width = b.webcam.intrinsics.width;
  s.webcam.intrinsics.height = b.webcam.intrinsics.height;
  s.webcam.intrinsics.fx = b.webcam.intrinsics.fx;
  s.webcam.intrinsics.fy = b.webcam.intrinsics.fy;
  s.webcam.intrinsics.cx = b.webcam.intrinsics.cx;
  s.webcam.intrinsics.cy = b.webcam.intrinsics.cy;
  s.webcam.cam_to_display = b.webcam.cam_to_display;
  s.display_width_m = b.display_width_m;
  s.display_height_m = b.display_height_m;
  s.display = static_cast<BoardSettings::Display>(b.display);
  s.render.anaglyph = static_cast<Anaglyph>(b.render.anaglyph);
  s.rt_priority = b.rt_priority;
  s.lock_memory = b.lock_memory;
  s.point_budget.adaptive = b.point_budget.adaptive;
  s.point_budget.min_points = b.point_budget.min_points;
  s.physics = b.physics;
  s.journal = b.journal;
  s.journal_interval_ns = b.journal_interval_ns;
  s.blackbox_memory_mb = b.blackbox_memory_mb;
  s.watchdog_timeout_s = b.watchdog_timeout_s;
  s.executive_fatal_ms = b.executive_fatal_ms;
  s.min_fatal_ms = b.min_fatal_ms;
  s.start_timeout_ns = b.start_timeout_ns;
  s.heartbeat_offset = b.heartbeat_offset;
  s.led_offset = b.led_offset;
  s.snapshot_every = b.snapshot_every;
  std::memcpy(s.usb.serial, b.usb.serial, sizeof s.usb.serial);
  s.uvc.vid = b.uvc.vid;
  s.uvc.pid = b.uvc.pid;
  std::memcpy(s.uvc.serial, b.uvc.serial, sizeof s.uvc.serial);
  s.uvc.width = b.uvc.width;
  s.uvc.height = b.uvc.height;
  s.uvc.fps = b.uvc.fps;
  s.uvc.depth_unit_mm = b.uvc.depth_unit_mm;
  s.uvc.intrinsics = b.uvc.intrinsics;
  s.uvc.infrared = static_cast<BoardSettings::Uvc::Infrared>(b.uvc.infrared);
  s.kinect2.decimate = b.kinect2.decimate;
  s.calibration.on_start = b.calibration.on_start;
  s.calibration.columns = b.calibration.columns;
  s.calibration.rows = b.calibration.rows;
  s.calibration.depth_near_m = b.calibration.depth_near_m;
  s.calibration.depth_far_m = b.calibration.depth_far_m;
  s.calibration.hold_s = b.calibration.hold_s;
  s.calibration.width_m = b.calibration.width_m;
  s.calibration.height_m = b.calibration.height_m;
  s.calibration.strays = b.calibration.strays;
  s.calibration.finger_radius_mm = b.calibration.finger_radius_mm;
  return s;
}

}  // namespace boards
