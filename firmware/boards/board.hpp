// A board: the drivers of one kind of kiosk, owned here, and the plain struct of HAL references the
// application runs on (app::Hal; ArduPilot's AP_HAL::HAL is the model). One file per board:
//   sim.cpp     the simulated kiosk (simulated ToF camera behind a fault script, scripted viewer);
//   kiosk.cpp   the real kiosk (the ToF driver `tof.driver` names, webcam, watchdog, GPIO, KMS).
// What both boards share (the service manager, the hardware watchdog, the GPIO lines, the webcam and the
// display) is in board_common.cpp.
#pragma once

#include <memory>

#include "drivers/linux/gpiod_line.hpp"
#include "drivers/linux/linux_watchdog.hpp"
#include "drivers/linux/systemd_notifier.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "firmware/base/error_text.hpp"
#include "firmware/boards/board_config.hpp"
#include "firmware/boards/start_calibration.hpp"

namespace drv::sim {
class FaultyTofCamera;
}

namespace boards {

//! The simulated camera's fault figures (sensor side) and what the frame path did about them.
struct SimCameraCounters {
  uint64_t disconnects = 0, reconnects = 0;  //!< unplug faults: camera gone / back (background relearned)
  uint64_t unplugged_frames = 0;             //!< sensor frames not delivered while unplugged
  uint64_t bad_frames = 0;                   //!< damaged frames handed over
  uint64_t rejected_frames = 0;              //!< frames the acquire stage refused (geometry, time, intrinsics)
  uint64_t face_lost_frames = 0;             //!< rendered frames whose eyes fell back because the face was lost
};

//! The sensor-side figures of the fault script in front of a board's camera (none: all zero).
SimCameraCounters cameraCountersOf(const drv::sim::FaultyTofCamera* faults);

//! The display both boards drive: headless (Mesa surfaceless, with readback) or KMS (scan-out).
class BoardDisplay final : public app::Display {
 public:
  BoardDisplay(DisplayOutput kind, const render::HeadlessConfig& headless, const render::KmsConfig& kms)
      : kind_(kind), headless_cfg_(headless), kms_cfg_(kms) {}
  fw::Status open(fw::ErrorText* err) override;
  render::Surface& surface() override;
  void close() override;
  bool readback() const { return kind_ != DisplayOutput::Kms; }

 private:
  DisplayOutput kind_;
  render::HeadlessConfig headless_cfg_;
  render::KmsConfig kms_cfg_;
  std::unique_ptr<render::HeadlessSurface> headless_;
  std::unique_ptr<render::KmsSurface> kms_;
};

class Board {
 public:
  virtual ~Board() = default;
  //! Opens and builds the board's drivers. InvalidArg / IoError with `what` (a message naming the device).
  virtual fw::Status init(const BoardConfig& config, fw::ErrorText* what) = 0;
  //! The HAL the application runs on (valid after init()).
  const app::Hal& hal() const { return *hal_; }
  //! The application's part of the configuration, as this board adjusts it.
  virtual app::AppConfig appConfig(const BoardConfig& config) const;
  //! The start-up calibration (`[calibration] on_start`; firmware/boards/start_calibration.hpp), after
  //! init() and before the application runs: by default on the board's ToF camera through the HAL, on the
  //! board's clock, feeding the watchdogs.
  virtual StartCalibrationResult startupCalibration(const fw::config::LoadedConfig& file, const BoardConfig& config,
                                                    const char* config_path);

  // Figures of the board's own drivers (zero where it has none).
  virtual uint64_t sensorFrames() const { return 0; }
  virtual uint64_t sensorDropped() const { return 0; }
  virtual SimCameraCounters cameraCounters() const { return {}; }
  virtual drv::usbtof::CounterSnapshot usbCounters() const { return {}; }
  virtual const drv::uvc::UvcDepthCamera* uvcCamera() const { return nullptr; }
  virtual const kinect2::Kinect2Camera* kinect2Camera() const { return nullptr; }
  bool hasWebcam() const { return webcam_ != nullptr; }
  hal::VideoCameraCounters webcamCounters() const { return webcam_ ? webcam_->counters() : hal::VideoCameraCounters{}; }

 protected:
  //! The shared part of init(): service manager, watchdog, GPIO, webcam, display; then `hal_` is built
  //! around `tof` (and the board's hooks, set by the caller afterwards).
  fw::Status initCommon(const BoardConfig& config, hal::TofCamera& tof, uint16_t w, uint16_t h, fw::ErrorText* what);

  drv::PosixClock clock_;
  std::unique_ptr<app::Hal> hal_;
  drv::lnx::SystemdNotifier notifier_;
  drv::lnx::LinuxWatchdog watchdog_;
  drv::lnx::GpiodLine heartbeat_line_, led_line_;
  std::unique_ptr<drv::v4l2::SystemIo> v4l2_io_;
  std::unique_ptr<drv::v4l2::V4l2Camera> webcam_;
  std::unique_ptr<BoardDisplay> display_;
};

//! The simulated board (firmware/boards/sim.cpp).
std::unique_ptr<Board> makeSimBoard();
//! The kiosk board (firmware/boards/kiosk.cpp).
std::unique_ptr<Board> makeKioskBoard();

}  // namespace boards
