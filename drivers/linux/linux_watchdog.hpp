// hal::Watchdog over the Linux watchdog API (/dev/watchdog, <linux/watchdog.h>).
//
// open() arms the watchdog (the kernel starts counting as soon as the device is opened) and reads the
// boot status once (WDIOC_GETBOOTSTATUS; WDIOF_CARDRESET means the previous boot ended in a watchdog reset).
// setTimeout() uses WDIOC_SETTIMEOUT and returns the timeout the driver wrote back, which may differ from
// the request (hardware granularity, limits). keepalive() is WDIOC_KEEPALIVE. magicClose() writes the magic
// character 'V' before closing, which disarms drivers that support it; a close without it (a crash, kill -9,
// the destructor) leaves the watchdog running, so the board resets if the firmware does not come back.
#pragma once

#include <cstdint>

#include "hal/watchdog.hpp"

namespace drv::lnx {

class LinuxWatchdog final : public hal::Watchdog {
 public:
  LinuxWatchdog() = default;
  LinuxWatchdog(const LinuxWatchdog&) = delete;
  LinuxWatchdog& operator=(const LinuxWatchdog&) = delete;
  //! Closes without the magic character: the watchdog stays armed (see the file comment).
  ~LinuxWatchdog() override;

  //! Opens and so arms the watchdog at `path`, then reads its boot status. Start-up only.
  fw::Status open(const char* path = "/dev/watchdog");
  bool isOpen() const { return fd_ >= 0; }

  const char* name() const override { return path_; }
  fw::Result<uint32_t> setTimeout(uint32_t seconds) override;
  fw::Result<uint32_t> getTimeout() override;
  fw::Status keepalive() override;
  fw::Result<hal::WatchdogBootStatus> bootStatus() const override;
  fw::Status magicClose() override;

  //! Failed calls so far, and the errno of the last one (0 if none).
  uint64_t errors() const { return errors_; }
  int lastErrno() const { return last_errno_; }

 private:
  fw::Status fail(int err);

  int fd_ = -1;
  char path_[64] = "/dev/watchdog";
  hal::WatchdogBootStatus boot_{};
  fw::Status boot_read_ = fw::Status::NotReady;
  uint64_t errors_ = 0;
  int last_errno_ = 0;
};

}  // namespace drv::lnx
