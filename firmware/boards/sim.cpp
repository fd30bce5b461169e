// The simulated board: the simulated ToF camera (streamed through poll(), or triggered frame by frame for
// replay-speed runs) behind the sensor fault script, the scripted viewer when there is no webcam, and the
// shared supervision outputs and display.
#include <memory>

#include "drivers/sim/fault_script.hpp"
#include "drivers/sim/sim_stream_camera.hpp"
#include "drivers/sim/sim_viewer.hpp"
#include "firmware/boards/board.hpp"
#include "rt_pipeline/exec/rt_thread.hpp"

namespace boards {
namespace {

class SimBoard final : public Board {
 public:
  fw::Status init(const BoardConfig& config, fw::ErrorText* what) override {
    if (what) what->clear();
    camera_ = std::make_unique<drv::sim::SimStreamCamera>(config.sim, clock_);
    if (camera_->reserve() != fw::Status::Ok) {
      return fw::fail(what, fw::Status::NoSpace, "no memory for the ToF camera's frames");
    }
    // The sensor side runs just below the executive, as the kiosk's USB I/O thread does.
    io_priority_ = config.rt_priority > 1 ? config.rt_priority - 1 : 0;
    camera_->setThreadSetup(
        [](void* ctx) {
          auto* self = static_cast<SimBoard*>(ctx);
          if (self->io_priority_ > 0) (void)rt::exec::becomeRealtime(self->io_priority_, false);
        },
        this);
    const hal::TofDeviceInfo mode = camera_->info();
    faults_ = std::make_unique<drv::sim::FaultyTofCamera>(*camera_, camera_.get(), clock_, config.sim.seed);
    FW_TRY(faults_->init(config.sensor_faults, config.sensor_fault_count, mode.width, mode.height, what));
    viewer_ = drv::sim::SimViewer(config.viewer);
    FW_TRY(initCommon(config, *faults_, mode.width, mode.height, what));
    app::Hal& h = *hal_;
    h.tof_trigger = faults_.get();
    h.board = this;
    h.set_tof_heartbeat = [](void* b, void (*beat)(void*), void* ctx) {
      static_cast<SimBoard*>(b)->camera_->setHeartbeat(beat, ctx);
    };
    h.first_capture_ns = [](void* b) { return static_cast<SimBoard*>(b)->camera_->firstCaptureNs(); };
    h.tof_link = [](void* b, uint64_t* lost, uint64_t* back) {
      const drv::sim::FaultCounters c = static_cast<SimBoard*>(b)->faults_->counters();
      *lost = c.disconnects;
      *back = c.reconnects;
    };
    if (!config.webcam_device)
      h.scripted_eyes = [](void* b, int64_t t_ns) { return static_cast<SimBoard*>(b)->viewer_.eyes(t_ns); };
    return fw::Status::Ok;
  }

  //! Its own simulated camera with the simulated installer's hand (the board's camera runs the game).
  StartCalibrationResult startupCalibration(const fw::config::LoadedConfig& file, const BoardConfig& config,
                                            const char* config_path) override {
    return simStartupCalibration(file, config, config_path, hal_->display, hal_->display_readback);
  }

  uint64_t sensorFrames() const override { return faults_ ? faults_->counters().handed_over : 0; }
  uint64_t sensorDropped() const override { return faults_ ? faults_->counters().dropped : 0; }
  SimCameraCounters cameraCounters() const override { return cameraCountersOf(faults_.get()); }

 private:
  std::unique_ptr<drv::sim::SimStreamCamera> camera_;
  std::unique_ptr<drv::sim::FaultyTofCamera> faults_;
  drv::sim::SimViewer viewer_{};
  int io_priority_ = 0;
};

}  // namespace

std::unique_ptr<Board> makeSimBoard() { return std::make_unique<SimBoard>(); }

}  // namespace boards
