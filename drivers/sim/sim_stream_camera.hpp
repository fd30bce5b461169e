// The simulated ToF camera as a streaming device: frames rendered by SimTofCamera and handed over through
// poll(), like every camera's.
//
// Paced (startStream()): an I/O thread renders frame i ahead of time and hands it over at its capture time
// t0 + i * 45 ms (t0 100 ms after the start), as a camera's transfer completes. Triggered (hal::TofTrigger,
// for replay-speed runs): trigger(k) renders frame k at once, with the sensor's own timeline (capture at
// k * 45 ms), so both modes hand over the same frames. poll() copies the newest frame out; NotReady when
// there is none since the last poll.
//
// Memory: large (the scene's background and two frames): create it once at start-up.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/base/latest_slot.hpp"
#include "hal/tof_camera.hpp"
#include "hal/tof_trigger.hpp"

namespace drv::sim {

class SimStreamCamera final : public hal::TofCamera, public hal::TofTrigger {
 public:
  //! `clock` (the frame timeline) must outlive the camera.
  SimStreamCamera(const SimConfig& config, hal::Clock& clock);
  ~SimStreamCamera() override;
  SimStreamCamera(const SimStreamCamera&) = delete;
  SimStreamCamera& operator=(const SimStreamCamera&) = delete;

  //! Start-up: reserves the hand-over frames for the camera's mode. NoSpace without memory.
  fw::Status reserve();
  fw::Status open() override { return fw::Status::Ok; }
  void close() override {}
  //! Starts the paced I/O thread (frame 0 is captured 100 ms from now). IoError when it cannot start.
  fw::Status startStream() override;
  void stopStream() override;
  hal::TofDeviceInfo info() const override { return camera_->info(); }
  fw::Status poll(hal::TofFrame& out) override;
  fw::Status trigger(uint64_t frame, int64_t* handed_over_ns) override;

  //! Called by the I/O thread once a period (the supervisor's tof_io heartbeat). Set before startStream().
  void setHeartbeat(void (*fn)(void* ctx), void* ctx) {
    beat_ = fn;
    beat_ctx_ = ctx;
  }
  //! Called first on the paced I/O thread (the board sets its scheduling there). Set before startStream().
  void setThreadSetup(void (*fn)(void* ctx), void* ctx) {
    setup_ = fn;
    setup_ctx_ = ctx;
  }
  //! Capture time of frame 0 (paced; 0 before startStream()).
  int64_t firstCaptureNs() const { return t0_ns_; }
  //! Frames handed over (published for poll()).
  uint64_t framesHandedOver() const { return handed_over_.load(std::memory_order_relaxed); }

 private:
  void ioThread();
  void produce(uint64_t i, int64_t t_capture_ns);

  hal::Clock& clock_;
  drv::ManualClock sim_clock_;
  std::unique_ptr<SimTofCamera> camera_;
  std::unique_ptr<fw::LatestSlot<hal::TofFrame>> slot_;
  void (*setup_)(void*) = nullptr;
  void* setup_ctx_ = nullptr;
  void (*beat_)(void*) = nullptr;
  void* beat_ctx_ = nullptr;
  int64_t t0_ns_ = 0;
  std::thread io_;
  std::atomic<bool> running_{false};
  std::atomic<uint64_t> handed_over_{0};
};

}  // namespace drv::sim
