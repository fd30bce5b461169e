// The calibration commands' (calibrate, calibrate --webcam) starting configuration and output file, one way
// for both: the configuration loaded (its errors printed; none: the built-in defaults), --out defaulting to
// CONFIG.calibrated (else backreach-calibrated.toml), and an existing --out replaced only after a yes on
// stdin or with --yes. Host tool code, before any procedure runs.
#pragma once

#include <cstddef>

#include "firmware/calib/calibration.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/config/config_file.hpp"

namespace cli {

//! Loads `config_path` (when given) into `conf` and fills `out_path` when it is null (in `default_out`, of
//! `n` bytes). -1 to go on, else the exit status (1: the configuration does not load).
int loadCalibrationConfig(Args& a, const char* config_path, fw::config::LoadedConfig& conf, const char*& out_path,
                          char* default_out, size_t n);

//! True when `out_path` may be written: it does not exist, `yes` is set, or the installer answers y on stdin.
//! False (said on stderr: nothing done) otherwise.
bool confirmReplace(const char* out_path, bool yes);

//! The fitted pose and the configured one on stderr, two lines ("calibrate: POSE_KEY position_m = ...",
//! "calibrate: WAS_LABEL position_m = ... (moved, turned)"); the labels pad the columns.
void printPoseChange(const char* pose_key, const char* was_label, const fw::config::PoseSpec& fitted,
                     const fw::config::PoseSpec& was, const fw::calib::PoseDelta& change);

}  // namespace cli
