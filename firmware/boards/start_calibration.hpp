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
// Boards: sim (its own simulated ToF camera with the simulated installer's hand touching the targets) and the
// kiosk (the board's ToF camera through the HAL, whichever driver it is, with the installer's hand; the
// watchdogs are fed while it runs). Each board hands the procedure a CalibrationCamera; the procedure
// starts its stream, and stops and closes it again before the game starts it.
//
// The display: with one (`--display`, or files asked for), the procedure shows the calibration scene there
// (fw::calib::calibrationScene through the anaglyph renderer: the current target large at its depth, the
// taken ones small, the pending ones tiny, the progress line) at each event and every 0.5 s of a hold;
// with `snapshot_dir` the scene at each target shown (a retake too) and at the end is also written there as
// calibration_target_NN.png and calibration_done_NN.png. The display is closed again before the game.
#pragma once

#include "firmware/boards/board_config.hpp"
#include "firmware/calib/calibration.hpp"
#include "firmware/config/config_file.hpp"
#include "hal/tof_camera.hpp"

namespace boards {

enum class StartCalibrationResult : uint8_t {
  Off,          //!< calibration.on_start is false: nothing done
  Written,      //!< the calibrated configuration was written
  Refused,      //!< the procedure refused (its message logged)
  Unavailable,  //!< not on this board, or the output could not be written (logged)
};

//! What a board gives the start-up calibration: its ToF camera (the procedure starts, stops and closes its
//! stream), the time its frames are taken on, and the frame mode to reserve.
class CalibrationCamera {
 public:
  virtual ~CalibrationCamera() = default;
  virtual hal::TofCamera& camera() = 0;
  virtual int64_t nowNs() const = 0;
  //! Between two polls: the simulated board advances its clock by a frame period; the kiosk sleeps a few
  //! milliseconds (and feeds its watchdogs).
  virtual void wait() = 0;
  //! The installer is asked for `target` (display coordinates) from the next frame on (the simulated hand
  //! goes there; on the kiosk, the installer's own).
  virtual void aim(hal::Vec3 target) { (void)target; }
  //! The procedure is over: the simulated hand leaves the view.
  virtual void leave() {}
  uint16_t width = 0, height = 0;  //!< the frame mode reserved for the camera
  //! The board's display (null: none): the procedure shows its targets there (opened and closed again
  //! before the game opens it); `readback`: it can read frames back (the snapshots below).
  app::Display* display = nullptr;
  bool readback = false;
  //! Polls without a frame before the procedure gives up (the camera is gone): at the wait()'s period.
  uint32_t max_idle_polls = 2'000;
};

//! Runs the start-up calibration when `c.calibration.on_start` is set, on `cam`. `file` is the loaded
//! configuration (the written file is it with the new camera.pose and on_start = false); `config_path` the
//! file it came from (null: none). `c` is only read: the game keeps the configured pose.
//! The calibration's report lines, the same for `backreach calibrate` and the start-up calibration (each
//! line without a prefix or newline): the fit (targets, RMS and worst residual, retakes, and the frames when
//! `frames` >= 0), the new camera.pose, and the configured pose, labelled `was_label`, with how far the
//! new one moved and turned from it.
struct CalibrationReport {
  char fit[160];
  char pose[128];
  char was[192];
};
void calibrationReport(const fw::calib::Fit& fit, uint32_t retakes, int64_t frames, const hal::Pose& prior,
                       const char* was_label, CalibrationReport& out);

StartCalibrationResult startupCalibration(const fw::config::LoadedConfig& file, const BoardConfig& c,
                                          const char* config_path, CalibrationCamera& cam);

//! The simulated board's: its own simulated ToF camera (`c.sim`) with the simulated installer's hand, the
//! targets on the board's `display` (null: none).
StartCalibrationResult simStartupCalibration(const fw::config::LoadedConfig& file, const BoardConfig& c,
                                             const char* config_path, app::Display* display, bool readback);

}  // namespace boards
