// A software trigger for a ToF camera that can be asked for its next frame (the simulated camera; real
// cameras with a trigger input). Runs that are not paced by a sensor clock (replay speed) use it: the
// frame source asks for frame k before the executive releases frame k, and poll() then returns it.
#pragma once

#include <cstdint>

#include "firmware/base/status.hpp"

namespace hal {

class TofTrigger {
 public:
  virtual ~TofTrigger() = default;
  //! Makes frame `frame` ready for the next poll(). `handed_over_ns`: when it was handed over (the clock's
  //! time; a fault script may move it back to model a late frame). Bounded; never blocks on a device.
  virtual fw::Status trigger(uint64_t frame, int64_t* handed_over_ns) = 0;
};

}  // namespace hal
