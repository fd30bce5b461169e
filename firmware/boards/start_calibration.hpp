// The installer's calibration at start-up (`[calibration] on_start = true`, e.g. after installation): before
// the game, the board's ToF camera and a detection pipeline of the configuration's run the same procedure as
// `backreach calibrate` (fw::calib::Runner: the background, then a fingertip held still at each target), the
// progress and the report (RMS and worst residual, the pose, how far it is from the configured one) go to
// stderr (the journal), and the whole configuration with the new pose is written to a new file, atomically
// and never over the configuration itself. The game then starts with the CONFIGURED pose either way: the
// installer reviews the report and copies the written file over the configuration (README, "Installer
// calibration"). A refusal (too few targets, the hand lost, ...) is logged with its message; the game starts
// anyway.
//
// Boards: sim (the simulated ToF camera with the simulated installer's hand touching the targets). The
// kiosk's cameras are not driven outside the board's frame path in this build: the start-up calibration
// says so and the game starts (`backreach calibrate` is the procedure there).
#pragma once

#include "firmware/boards/board_config.hpp"
#include "firmware/config/config_file.hpp"

namespace boards {

enum class StartCalibrationResult : uint8_t {
  Off,          //!< calibration.on_start is false: nothing done
  Written,      //!< the calibrated configuration was written
  Refused,      //!< the procedure refused (its message logged)
  Unavailable,  //!< not on this board, or the output could not be written (logged)
};

//! Runs the start-up calibration when `c.calibration.on_start` is set. `file` is the loaded configuration
//! (the written file is it with the new camera.pose and on_start = false); `config_path` the file it came
//! from (null: none). `c` is only read: the game keeps the configured pose.
StartCalibrationResult startupCalibration(const fw::config::LoadedConfig& file, const BoardConfig& c,
                                          const char* config_path);

}  // namespace boards
