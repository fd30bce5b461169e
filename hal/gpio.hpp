// One GPIO output line as the firmware sees it (an external watchdog's input, a status LED).
#pragma once

#include "firmware/base/status.hpp"

namespace hal {

class GpioLine {
 public:
  virtual ~GpioLine() = default;
  //! Short stable name for logs ("gpiochip0:17").
  virtual const char* name() const = 0;
  //! Drives the line to its active (`true`) or inactive level. Bounded (one ioctl); never blocks.
  virtual fw::Status set(bool active) = 0;
};

}  // namespace hal
