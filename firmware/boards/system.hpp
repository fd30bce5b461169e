// A board and the application on it, as `backreach run` and the tests start them: init() builds the board
// the configuration names (sim, or the kiosk when its camera is a real one), then the application on the
// board's HAL; the figures of both are read here after run().
#pragma once

#include <memory>

#include "firmware/base/error_text.hpp"
#include "firmware/boards/board.hpp"

namespace boards {

class System {
 public:
  System() = default;
  System(const System&) = delete;
  System& operator=(const System&) = delete;

  //! The board for `config.tof` (Sim: the simulated board; others: the kiosk), then the application.
  fw::Status init(const BoardConfig& config, fw::ErrorText* what);
  fw::Status injectStall(const char* stage, uint64_t frame, int64_t duration_ns, uint32_t repeat, uint64_t every = 0) {
    return app_ ? app_->injectStall(stage, frame, duration_ns, repeat, every) : fw::Status::InvalidArg;
  }
  //! The board's start-up calibration (after init(), before run()).
  StartCalibrationResult startupCalibration(const fw::config::LoadedConfig& file, const BoardConfig& config,
                                            const char* config_path) {
    return board_->startupCalibration(file, config, config_path);
  }
  fw::Status run(uint64_t frames) { return app_->run(frames); }
  void requestStop() {
    if (app_) app_->requestStop();
  }

  app::KioskApp& app() { return *app_; }
  const app::KioskApp& app() const { return *app_; }
  const Board& board() const { return *board_; }

  // The application's figures.
  uint64_t framesDone() const { return app_ ? app_->framesDone() : 0; }
  uint64_t handFrames() const { return app_->handFrames(); }
  const rt::exec::Executive& executive() const { return app_->executive(); }
  const app::Slots& slots() const { return app_->slots(); }
  const rt::exec::RealtimeOutcome& realtime() const { return app_->realtime(); }
  const fw::log::MissLogWriter* log() const { return app_->log(); }
  fw::LatestSlot<rt::SceneSnapshot>& scene() { return app_->scene(); }
  const rt::health::Supervisor& supervisor() const { return app_->supervisor(); }
  rt::face::FaceServiceStats faceStats() const { return app_->faceStats(); }
  uint64_t webcamOpenFailures() const { return app_->webcamOpenFailures(); }
  const rt::phys::PhysicsStage* physics() const { return app_->physics(); }
  uint64_t physicsErrors() const { return app_->physicsErrors(); }
  fw::rec::RecorderCounters recorderCounters() const { return app_->recorderCounters(); }
  const char* recorderError() const { return app_->recorderError(); }
  fw::rec::BlackBoxCounters blackBoxCounters() const { return app_->blackBoxCounters(); }
  const app::BlackBoxPlan& blackBoxPlan() const { return app_->blackBoxPlan(); }
  void lastBlackBoxDump(char* out, uint32_t cap) const { app_->lastBlackBoxDump(out, cap); }
  uint64_t scenesCovered() const { return app_->scenesCovered(); }
  uint64_t framesRendered() const { return app_->framesRendered(); }
  const rt::exec::TimeHistogram& renderTime() const { return app_->renderTime(); }
  const render::RenderCounters* renderCounters() const { return app_->renderCounters(); }
  app::RenderFaults renderFaults() const { return app_->renderFaults(); }
  uint32_t snapshotsWritten() const { return app_->snapshotsWritten(); }
  uint32_t contactSheetTiles() const { return app_->contactSheetTiles(); }
  const char* renderError() const { return app_ ? app_->renderError() : ""; }
  const rt::health::HealthReport& lastHealth() const { return app_->lastHealth(); }
  int64_t hangInjectedAtNs() const { return app_->hangInjectedAtNs(); }
  uint64_t resultHash() const { return app_->resultHash(); }
  uint32_t resultFrames() const { return app_->resultFrames(); }

  // The board's figures.
  uint64_t sensorFrames() const { return board_->sensorFrames(); }
  uint64_t sensorDropped() const { return board_->sensorDropped(); }
  SimCameraCounters cameraCounters() const {
    SimCameraCounters c = board_->cameraCounters();
    const app::FramePathCounters f = app_->framePathCounters();
    c.rejected_frames = f.rejected_frames;
    c.face_lost_frames = f.face_lost_frames;
    return c;
  }
  drv::usbtof::CounterSnapshot usbCounters() const { return board_->usbCounters(); }
  const drv::uvc::UvcDepthCamera* uvcCamera() const { return board_->uvcCamera(); }
  const kinect2::Kinect2Camera* kinect2Camera() const { return board_->kinect2Camera(); }
  bool hasWebcam() const { return board_ && board_->hasWebcam(); }
  hal::VideoCameraCounters webcamCounters() const { return board_->webcamCounters(); }

 private:
  std::unique_ptr<Board> board_;
  std::unique_ptr<app::KioskApp> app_;
};

}  // namespace boards
