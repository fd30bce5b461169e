// The kiosk's configuration file: a TOML file (firmware/config/CONFIG.md documents every key) that holds
// the board's settings for `backreach run`, checked completely before anything starts. The settings are
// plain values (BoardSettings: no driver, renderer or board type), so this library links fw_base and the
// pipeline's parameter check (rt_params) only; the boards turn a loaded configuration into their own
// (boards::boardConfigOf, firmware/boards/config_binding.hpp).
//
// A file is read whole, parsed with toml++ (header-only, TOML_EXCEPTIONS=0, confined to config_file.cpp so
// no other translation unit sees it) and checked against the schema: unknown tables and keys (with a "did
// you mean"), wrong types, out-of-range values, missing calibration on the kiosk, implausible poses. Every
// problem is collected (a maintainer fixes a file in one go), each as "FILE:LINE:COL: message". On any
// error the output is left as it was: a bad file never starts a half-configured kiosk.
//
// The loader runs at start-up, before the RT executive exists, so toml++'s heap allocations are fine here;
// nothing in this file is called from the frame loop.
#pragma once

#include <cstdint>
#include <cstdio>

#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "firmware/config/kiosk_defaults.hpp"
#include "hal/geometry.hpp"
#include "hal/tof_frame.hpp"
#include "rt_pipeline/types.hpp"

namespace fw::config {

//! Capacity of every path the configuration owns (including the terminating NUL).
inline constexpr uint32_t kMaxPathChars = 256;

//! Longest webcam device path the V4L2 webcam driver holds (its V4l2Config::device, NUL excluded).
inline constexpr uint32_t kMaxWebcamDeviceChars = 63;
//! Longest USB ToF module serial (its protocol's NUL-padded field).
inline constexpr uint32_t kUsbSerialChars = 20;
//! The simulated ToF camera's recommended amplitude threshold (`backreach run`'s default).
inline constexpr uint16_t kSimAmplitudeThreshold = 230;

// The parts of the board's settings (BoardSettings names each as a member type: BoardSettings::Uvc, ...).
struct WebcamIntrinsicsSettings {
  uint32_t width = 640, height = 480;
  float fx = 554.3f, fy = 554.3f;
  float cx = 319.5f, cy = 239.5f;
};
struct WebcamSettings {
  using Intrinsics = WebcamIntrinsicsSettings;
  Intrinsics intrinsics{};
  hal::Pose cam_to_display = cfg::defaultWebcamToDisplay();
};
struct RenderSettings {
  enum class Anaglyph : uint8_t { ColourMask, Dubois, LeftOnly, RightOnly };  //!< render::AnaglyphMode order
  Anaglyph anaglyph = Anaglyph::ColourMask;
};
struct PointBudgetSettings {
  bool adaptive = false;
  uint32_t min_points = 2'000;
};
struct UsbSettings {
  char serial[32] = {};  //!< "": the first module found
};
struct UvcSettings {
  uint16_t vid = 0x8086;  //!< Intel
  uint16_t pid = 0x0b48;  //!< SR305
  char serial[32] = {};
  uint32_t width = 640, height = 480, fps = 30;
  float depth_unit_mm = 0.125f;
  hal::TofIntrinsics intrinsics{};
  enum class Infrared : uint8_t { Auto = 0, Off = 1 } infrared = Infrared::Auto;  //!< drv::uvc::Infrared order
};
struct Kinect2Settings {
  bool decimate = false;
};
//! [calibration]: the installer's calibration at start-up (boards/start_calibration.hpp).
struct CalibrationSettings {
  bool on_start = false;  //!< calibrate the ToF camera before the game
  uint32_t columns = 3;   //!< targets per depth: columns x rows
  uint32_t rows = 2;
  float depth_near_m = 0.0f;  //!< a depth guide's two depths behind the glass; both 0: targets on the glass
  float depth_far_m = 0.0f;
  float hold_s = 1.0f;   //!< a fingertip held still this long is taken
  float width_m = 0.0f;  //!< the targets' area; 0: the display's size
  float height_m = 0.0f;
  uint32_t strays = 0;  //!< frames in a row whose fingertip jumps away, dropped without a new hold
  float finger_radius_mm = 9.0f;
};

//! The board's settings a file holds: the same names and defaults as the board's configuration
//! (boards::BoardConfig; a boards test checks the defaults field by field), as plain values.
struct BoardSettings {
  using Webcam = WebcamSettings;
  using Render = RenderSettings;
  using PointBudget = PointBudgetSettings;
  using Usb = UsbSettings;
  using Uvc = UvcSettings;
  using Kinect2 = Kinect2Settings;
  using Calibration = CalibrationSettings;
  enum class Display : uint8_t { None, Headless, Kms };  //!< app::DisplayOutput order

  rt::PipelineParams pipeline{};  //!< its camera_to_display is the board's (tof_to_display)
  uint32_t workers = 0;           //!< detection threads; 0: the board's cores less I/O and rendering
  hal::Pose tof_to_display = cfg::defaultCameraToDisplay();  //!< ToF camera -> display
  Webcam webcam{};
  float display_width_m = cfg::kDefaultDisplayWidthM;
  float display_height_m = cfg::kDefaultDisplayHeightM;
  Display display = Display::None;
  Render render{};
  int rt_priority = 50;
  bool lock_memory = true;
  PointBudget point_budget{};
  bool physics = true;
  bool journal = true;
  int64_t journal_interval_ns = 60'000'000'000;
  uint32_t blackbox_memory_mb = 256;
  uint32_t watchdog_timeout_s = 10;
  uint32_t executive_fatal_ms = 1'000;
  uint32_t min_fatal_ms = 0;                   //!< health.min_fatal_ms (0: each thread its own)
  int64_t start_timeout_ns = 120'000'000'000;  //!< executive.start_timeout_s
  uint32_t heartbeat_offset = 0;
  uint32_t led_offset = 1;
  uint32_t snapshot_every = 45;
  Usb usb{};
  Uvc uvc{};
  Kinect2 kinect2{};
  Calibration calibration{};
};

//! The values of a configuration.
struct ConfigValues {
  BoardSettings board{};       //!< starts from the defaults, overridden by the file
  char board_name[8] = "sim";  //!< "sim" | "kiosk"
  char tof_driver[8] =
      "usb";              //!< the kiosk's ToF camera: "usb" (the USB module) | "uvc" (a UVC depth camera) | "kinect2"
  uint32_t frames = 444;  //!< executive frames to run; 0: until SIGTERM
  bool paced = true;      //!< the board's paced
  // Every path the board's configuration points at ("" = none: the board's pointer is null).
  char deadline_log[kMaxPathChars] = "backreach-deadline.log";
  char blackbox_dir[kMaxPathChars] = "";
  char webcam_device[kMaxPathChars] = "";
  char watchdog_device[kMaxPathChars] = "";
  char gpio_chip[kMaxPathChars] = "";
  char drm_device[kMaxPathChars] = "/dev/dri/card0";
  char video_path[kMaxPathChars] = "";
  char snapshot_dir[kMaxPathChars] = "";
  char contact_sheet_path[kMaxPathChars] = "";
  char record_path[kMaxPathChars] = "";
  char calibration_output[kMaxPathChars] = "";  //!< "": FILE.calibrated next to the configuration
};

//! A loaded configuration: plain values, copied and assigned freely.
//!
//! Defaults (a default-constructed LoadedConfig): the board's, except the pipeline's amplitude threshold,
//! which is the simulated sensor's recommended one (as `backreach run` uses).
struct LoadedConfig : ConfigValues {
  LoadedConfig() { board.pipeline.amplitude_min = kSimAmplitudeThreshold; }
};

// ---- Poses: the file's (position_m, rotation_deg) <-> hal::Pose --------------------------------------------
//! Camera frames are the ones hal::TofFrame and the webcam use (x right, y down, z along the optical axis);
//! display coordinates are left-handed (x right, y up, z into the space behind the panel), so a camera ->
//! display transform is a reflection. The file's angles describe a proper rotation of the camera's
//! "upright" frame (x right, y UP, z optical axis):
//!   p_display = Rz(rz) * Ry(ry) * Rx(rx) * diag(1, -1, 1) * p_camera + position_m
//! with Rx(a) = [1 0 0; 0 cos a -sin a; 0 sin a cos a] (and Ry, Rz alike), angles in degrees. Zero angles:
//! a camera upright on the display looking straight through it into the space behind. Positive rx tilts
//! the optical axis down; ry = 180 turns it to look at the viewer. See CONFIG.md.
struct PoseSpec {
  float position_m[3] = {0, 0, 0};
  float rotation_deg[3] = {0, 0, 0};
};
hal::Pose poseFromSpec(const PoseSpec& s);
//! The inverse of poseFromSpec() for a pose whose rotation has determinant -1 (a camera -> display pose);
//! ry is kept in [-90, 90] and rx, rz in (-180, 180].
PoseSpec specFromPose(const hal::Pose& p);

// ---- Loading -----------------------------------------------------------------------------------------------
//! Reads and checks `path`. The file's values override those already in `out` (a default LoadedConfig gives
//! the documented defaults); an empty file is valid and changes nothing. Returns Ok; IoError when the file
//! cannot be read (strerror in the error); BadData when it is not TOML; InvalidArg when a value is wrong,
//! unknown or missing. Up to `max_errors` errors are written to `errors` (when more are found, the last one
//! says how many were left out); `n_errors` (optional) gets how many were written. On failure `out` is
//! untouched.
fw::Status loadConfig(const char* path, LoadedConfig& out, fw::ErrorText* errors, uint32_t max_errors,
                      uint32_t* n_errors);
//! The same from a NUL-terminated string; `name` stands for the file name in the errors (tests).
fw::Status parseConfig(const char* text, const char* name, LoadedConfig& out, fw::ErrorText* errors,
                       uint32_t max_errors, uint32_t* n_errors);
//! Writes the effective configuration as TOML, every key of the schema (what `backreach config show`
//! prints); parsing the text back gives the same values.
void writeConfig(const LoadedConfig& c, FILE* out);
//! Writes `c` (every key, after the comment line `header`, which may be null) to `path` atomically: a
//! temporary file next to it, flushed and synced, loaded back as `backreach config check` loads it, then
//! renamed over `path`. False with the reason in `why` (the temporary file removed).
bool writeConfigAtomically(const LoadedConfig& c, const char* path, const char* header, char* why, size_t why_chars);

}  // namespace fw::config
