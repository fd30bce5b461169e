// Monotonic time as the firmware sees it.
#pragma once

#include <cstdint>

namespace hal {

class Clock {
 public:
  virtual ~Clock() = default;
  //! CLOCK_MONOTONIC nanoseconds.
  virtual int64_t nowNs() const = 0;
  //! Sleep until the absolute monotonic time `t_ns` (returns at once if it has passed).
  virtual void sleepUntilNs(int64_t t_ns) = 0;
};

}  // namespace hal
