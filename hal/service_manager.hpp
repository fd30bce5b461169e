// The service manager that started the firmware (on the kiosk: systemd with Type=notify and
// WatchdogSec=), as the firmware sees it.
#pragma once

#include <cstdint>

#include "firmware/base/status.hpp"

namespace hal {

class ServiceManager {
 public:
  virtual ~ServiceManager() = default;
  //! Start-up is complete (systemd: READY=1).
  virtual fw::Status ready() = 0;
  //! One line of human-readable state (systemd: STATUS=...; shown by `systemctl status`).
  //! Longer text is truncated, never an error.
  virtual fw::Status status(const char* text) = 0;
  //! The service is alive (systemd: WATCHDOG=1).
  virtual fw::Status watchdog() = 0;
  //! A clean shutdown has begun (systemd: STOPPING=1).
  virtual fw::Status stopping() = 0;
  //! The watchdog interval the service manager enforces (systemd: WATCHDOG_USEC), in nanoseconds;
  //! 0 when it supervises none. The service must send watchdog() at least this often.
  virtual int64_t watchdogIntervalNs() const = 0;
};

}  // namespace hal
