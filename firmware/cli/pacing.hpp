// The frame clock of the commands that drive a camera from the tool (sim, record, tof, replay): one loop
// that waits for a frame and polls the camera, paced or not; and the simulated camera's start-up that sim and
// record share.
#pragma once

#include <cstdint>
#include <memory>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/cli/options.hpp"
#include "hal/tof_camera.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace cli {

//! Polls `cam` into `frame` until it hands one over (Ok). While it does not (`any_error`: any status, else
//! NotReady only) and `clock` is before `deadline_ns`, it sleeps `retry_ns` and polls again. Returns the
//! last poll's status.
fw::Status pollFrame(hal::TofCamera& cam, hal::TofFrame& frame, hal::Clock& clock, int64_t deadline_ns,
                     int64_t retry_ns, bool any_error);

//! Paced, frames come every 45 ms on the wall clock, as on the kiosk (a camera not ready yet is polled
//! again every millisecond for up to 100 ms); unpaced, a simulated clock steps one period a frame, so a run
//! is as fast as the machine and its results are the same.
class FramePacer {
 public:
  explicit FramePacer(bool paced) : paced_(paced) {}
  bool paced() const { return paced_; }
  //! The clock the camera stamps its frames with: the wall clock paced, the simulated one unpaced.
  hal::Clock& cameraClock() { return paced_ ? static_cast<hal::Clock&>(wall_) : static_cast<hal::Clock&>(sim_); }
  drv::PosixClock& wall() { return wall_; }
  //! Frame `i`: waits for its period (paced) or steps the simulated clock (unpaced, from the second frame),
  //! then polls `cam` into `frame`.
  fw::Status next(uint32_t i, hal::TofCamera& cam, hal::TofFrame& frame);
  //! A recording's frames at their recorded pace: sleeps until the wall clock is as far past the first
  //! call as `t_capture_ns` is past the first frame's capture time.
  void keepRecordedPace(int64_t t_capture_ns);

 private:
  bool paced_;
  drv::PosixClock wall_;
  drv::ManualClock sim_;
  int64_t next_ns_ = INT64_MIN;  // paced: the next frame's period starts here
  bool have_t0_ = false;
  int64_t t0_rec_ = 0, t0_wall_ = 0;
};

//! The simulated ToF camera, a frame and the pipeline, every large buffer reserved at start-up.
struct SimRig {
  std::unique_ptr<drv::sim::SimTofCamera> cam;
  std::unique_ptr<hal::TofFrame> frame;
  std::unique_ptr<rt::Pipeline> pipeline;
  //! Sets `p`'s camera pose to the simulated camera's and checks it. Returns 0, or the exit status with the
  //! reason reported through `a` (2 for parameters that do not validate, 1 out of memory). The stream is not
  //! started.
  int start(Args& a, uint32_t seed, FramePacer& pacer, rt::PipelineParams& p);
};

}  // namespace cli
