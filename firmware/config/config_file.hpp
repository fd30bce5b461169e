// The kiosk's configuration file: a TOML file (firmware/config/CONFIG.md documents every key) that fills
// the board's configuration for `backreach run`, checked completely before anything starts.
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

#include "firmware/base/status.hpp"
#include "firmware/boards/board_config.hpp"
#include "hal/geometry.hpp"

namespace fw::config {

//! One error, "FILE:LINE:COL: message" (or "FILE: message" where there is no position).
struct ConfigError {
  char text[256];
};

//! Capacity of every path the configuration owns (including the terminating NUL).
inline constexpr uint32_t kMaxPathChars = 256;

//! The values of a configuration, without the pointer bookkeeping (see LoadedConfig).
struct ConfigValues {
  boards::BoardConfig board{};  //!< starts from the defaults, overridden by the file
  char board_name[8] = "sim";     //!< "sim" | "kiosk"
  char tof_driver[8] = "usb";     //!< the kiosk's ToF camera: "usb" (the USB module) | "uvc" (a UVC depth camera) | "kinect2"
  uint32_t frames = 444;          //!< executive frames to run; 0: until SIGTERM
  bool paced = true;              //!< mirrored into board.paced
  // Owned storage of every path the board points at ("" = none: the board's pointer is null).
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
};

//! A configuration whose board points into its own buffers. Copying re-points the copy's board at the
//! copy's buffers, so a LoadedConfig can be copied and assigned freely. Change a path by writing its
//! buffer and calling bind().
//!
//! Defaults (a default-constructed LoadedConfig): SimBoardConfig's, except the pipeline's amplitude
//! threshold, which is the simulated sensor's recommended one (as `backreach run` uses).
struct LoadedConfig : ConfigValues {
  LoadedConfig();
  LoadedConfig(const LoadedConfig& o);
  LoadedConfig& operator=(const LoadedConfig& o);
  //! Points board's path fields at the buffers (null for "") and mirrors paced and the board name (tof).
  void bind();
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
fw::Status loadConfig(const char* path, LoadedConfig& out, ConfigError* errors, uint32_t max_errors,
                      uint32_t* n_errors);
//! The same from a NUL-terminated string; `name` stands for the file name in the errors (tests).
fw::Status parseConfig(const char* text, const char* name, LoadedConfig& out, ConfigError* errors,
                       uint32_t max_errors, uint32_t* n_errors);
//! Writes the effective configuration as TOML, every key of the schema (what `backreach config show`
//! prints); parsing the text back gives the same values.
void writeConfig(const LoadedConfig& c, FILE* out);

}  // namespace fw::config
