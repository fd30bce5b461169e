// hal::ServiceManager over systemd's notification protocol (sd_notify from libsystemd).
//
// init() reads the environment systemd passes to a Type=notify service once: NOTIFY_SOCKET (where to
// send) and WATCHDOG_USEC / WATCHDOG_PID (sd_watchdog_enabled: the interval WatchdogSec= grants, only when
// it is meant for this process). Without NOTIFY_SOCKET (a run from a shell) every message is a no-op that
// returns Ok and is counted in unsent(). Each message is one sendmsg() of a fixed-size buffer; sd_notify
// makes no heap allocation (measured in tests/drivers/linux). The datagram send is blocking in libsystemd: it
// returns at once unless the service manager's receive queue is full, which only a stuck PID 1 causes.
#pragma once

#include <cstdint>

#include "hal/service_manager.hpp"

namespace drv::lnx {

class SystemdNotifier final : public hal::ServiceManager {
 public:
  //! Longest STATUS= text sent; longer text is truncated.
  static constexpr uint32_t kMaxStatusChars = 120;

  //! Reads NOTIFY_SOCKET and WATCHDOG_USEC. BadData when WATCHDOG_USEC or WATCHDOG_PID is malformed
  //! (the watchdog interval is then 0 and the error is counted). Start-up only.
  fw::Status init();
  //! NOTIFY_SOCKET was set at init().
  bool active() const { return active_; }

  fw::Status ready() override;
  fw::Status status(const char* text) override;
  fw::Status watchdog() override;
  fw::Status stopping() override;
  int64_t watchdogIntervalNs() const override { return interval_ns_; }

  uint64_t sent() const { return sent_; }
  uint64_t unsent() const { return unsent_; }
  uint64_t errors() const { return errors_; }
  int lastErrno() const { return last_errno_; }

 private:
  fw::Status send(const char* message);

  bool active_ = false;
  int64_t interval_ns_ = 0;
  uint64_t sent_ = 0;
  uint64_t unsent_ = 0;
  uint64_t errors_ = 0;
  int last_errno_ = 0;
  char buf_[8 + kMaxStatusChars + 1] = {};
};

}  // namespace drv::lnx
