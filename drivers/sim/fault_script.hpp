// Sensor faults in front of any ToF camera: a hal::TofCamera that wraps another and, by the sensor frame
// index (the frame's seq), drops, delays, unplugs or damages its frames. The simulated board puts it in
// front of the simulated camera; the same script can stand in front of a real driver.
//
//   kDrop    the sensor delivers nothing for `count` frames (poll() says NotReady);
//   kDelay   frames are handed over `delay_ns` late (held, then returned; a newer frame supersedes it);
//   kUnplug  the camera is gone for `count` frames (poll() says Disconnected); the next frame is a reconnect;
//   kBad     `count` damaged frames are handed over, alternately: a torn header (no geometry), a stale
//            timestamp, every pixel invalid, full-amplitude noise at random depths;
//   kFaceLost not a sensor fault: the viewer's face is lost for `count` executive frames (the application's
//            renderer applies it; the script ignores it).
// Not thread-safe: poll() and trigger() from the thread that reads the camera (counters: any thread).
#pragma once

#include <atomic>
#include <cstdint>

#include "firmware/base/error_text.hpp"
#include "firmware/config/capacities.hpp"
#include "hal/clock.hpp"
#include "hal/tof_camera.hpp"
#include "hal/tof_trigger.hpp"

namespace drv::sim {

struct SensorFault {
  enum Kind : uint8_t { kDrop, kDelay, kUnplug, kBad, kFaceLost } kind = kDrop;
  uint64_t first_frame = 0;  //!< sensor frame index (kFaceLost: executive frame)
  uint32_t count = 1;        //!< consecutive frames affected
  int64_t delay_ns = 0;      //!< kDelay: handed over this late
  uint64_t every = 0;        //!< again every this many frames (0: once); at least `count`
};

inline constexpr uint32_t kMaxSensorFaults = cfg::kMaxSensorFaults;

//! The fault that covers frame `i` of kind `k` in `faults`, or null.
const SensorFault* faultFor(const SensorFault* faults, uint32_t n, uint64_t i, SensorFault::Kind k);

//! What the script did (sensor side).
struct FaultCounters {
  uint64_t handed_over = 0;                  //!< frames poll() returned
  uint64_t dropped = 0;                      //!< kDrop
  uint64_t delayed = 0;                      //!< kDelay: frames held back
  uint64_t disconnects = 0, reconnects = 0;  //!< kUnplug: camera gone / back
  uint64_t unplugged_frames = 0;             //!< frames not delivered while unplugged
  uint64_t bad_frames = 0;                   //!< damaged frames handed over
};

class FaultyTofCamera final : public hal::TofCamera, public hal::TofTrigger {
 public:
  //! `inner` and `clock` must outlive the script; `inner_trigger` may be null (then trigger() is NotReady).
  //! `noise_seed` seeds the noise of damaged frames (deterministic).
  FaultyTofCamera(hal::TofCamera& inner, hal::TofTrigger* inner_trigger, hal::Clock& clock, uint64_t noise_seed);

  //! Start-up: the script (copied) and the held frame for delays, reserved for `w` x `h`. InvalidArg for a
  //! bad script (more than kMaxSensorFaults, a count of 0, a period shorter than its count), NoSpace.
  fw::Status init(const SensorFault* faults, uint32_t n, uint16_t w, uint16_t h, fw::ErrorText* what);

  fw::Status open() override { return inner_.open(); }
  void close() override { inner_.close(); }
  fw::Status startStream() override { return inner_.startStream(); }
  void stopStream() override { inner_.stopStream(); }
  hal::TofDeviceInfo info() const override { return inner_.info(); }
  fw::Status poll(hal::TofFrame& out) override;
  //! The inner trigger; a delayed frame's hand-over time is moved back by its delay.
  fw::Status trigger(uint64_t frame, int64_t* handed_over_ns) override;

  FaultCounters counters() const;

 private:
  const SensorFault* find(uint64_t i, SensorFault::Kind k) const { return faultFor(faults_, n_, i, k); }
  void damage(hal::TofFrame& f, uint64_t i, uint64_t first) const;

  hal::TofCamera& inner_;
  hal::TofTrigger* inner_trigger_;
  hal::Clock& clock_;
  uint64_t seed_;
  SensorFault faults_[kMaxSensorFaults]{};
  uint32_t n_ = 0;
  bool triggered_ = false;  // frames come from trigger(): delays move the hand-over time instead of holding
  bool unplugged_ = false;
  hal::TofFrame held_;
  bool holding_ = false;
  int64_t held_due_ns_ = 0;
  std::atomic<uint64_t> handed_over_{0}, dropped_{0}, delayed_{0}, disconnects_{0}, reconnects_{0},
      unplugged_frames_{0}, bad_frames_{0};
};

}  // namespace drv::sim
