// A hardware watchdog as the firmware sees it (on the kiosk: the SoC watchdog behind /dev/watchdog).
//
// Once armed, the watchdog resets the board unless it is kicked within its timeout. Only the health
// supervisor kicks it, and only while every supervised thread is alive.
#pragma once

#include <cstdint>

#include "firmware/base/status.hpp"

namespace hal {

//! Why the board came up, as the watchdog hardware reports it (read once when the driver opens).
struct WatchdogBootStatus {
  bool watchdog_reset = false;  //!< the previous boot ended in a reset by this watchdog
  bool overheat = false;        //!< the hardware reports an over-temperature reset
  bool power_fault = false;     //!< the hardware reports a power-related reset
  uint32_t raw_flags = 0;       //!< the driver's flags as read (Linux: WDIOF_* bits)
};

class Watchdog {
 public:
  virtual ~Watchdog() = default;
  //! Short stable name for logs ("/dev/watchdog").
  virtual const char* name() const = 0;
  //! Requests a timeout of `seconds`; returns the timeout the hardware granted (it may round).
  virtual fw::Result<uint32_t> setTimeout(uint32_t seconds) = 0;
  //! The timeout in force, in seconds.
  virtual fw::Result<uint32_t> getTimeout() = 0;
  //! Restarts the countdown. Bounded (one register write or one ioctl).
  virtual fw::Status keepalive() = 0;
  //! Why the board came up (see WatchdogBootStatus); read when the driver opened.
  virtual fw::Result<WatchdogBootStatus> bootStatus() const = 0;
  //! Clean shutdown only: disarms the watchdog (Linux: the magic close 'V') and releases it.
  virtual fw::Status magicClose() = 0;
};

}  // namespace hal
