#include "drivers/linux/linux_watchdog.hpp"

#include <fcntl.h>
#include <linux/watchdog.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>

#include "drivers/linux/errno_status.hpp"

namespace drv::lnx {

LinuxWatchdog::~LinuxWatchdog() {
  if (fd_ >= 0) ::close(fd_);
}

fw::Status LinuxWatchdog::fail(int err) {
  ++errors_;
  last_errno_ = err;
  const fw::Status s = statusFromErrno(err);
  return s == fw::Status::Ok ? fw::Status::IoError : s;
}

fw::Status LinuxWatchdog::open(const char* path) {
  if (path == nullptr || path[0] == '\0') return fw::Status::InvalidArg;
  if (fd_ >= 0) return fw::Status::Busy;
  std::snprintf(path_, sizeof path_, "%s", path);
  const int fd = ::open(path, O_WRONLY | O_CLOEXEC);
  if (fd < 0) return fail(errno);
  fd_ = fd;
  int flags = 0;
  if (::ioctl(fd_, WDIOC_GETBOOTSTATUS, &flags) == 0) {
    boot_.raw_flags = static_cast<uint32_t>(flags);
    boot_.watchdog_reset = (flags & WDIOF_CARDRESET) != 0;
    boot_.overheat = (flags & WDIOF_OVERHEAT) != 0;
    boot_.power_fault = (flags & (WDIOF_POWERUNDER | WDIOF_POWEROVER)) != 0;
    boot_read_ = fw::Status::Ok;
  } else {
    // Not every driver reports a boot status; the watchdog itself still works.
    boot_read_ = fail(errno);
  }
  return fw::Status::Ok;
}

fw::Result<uint32_t> LinuxWatchdog::setTimeout(uint32_t seconds) {
  if (fd_ < 0) return fw::Status::NotReady;
  if (seconds == 0 || seconds > static_cast<uint32_t>(INT_MAX)) return fw::Status::InvalidArg;
  int t = static_cast<int>(seconds);
  if (::ioctl(fd_, WDIOC_SETTIMEOUT, &t) != 0) return fail(errno);
  // The driver writes back the timeout it actually set.
  if (t <= 0) {
    ++errors_;
    return fw::Status::BadData;
  }
  return static_cast<uint32_t>(t);
}

fw::Result<uint32_t> LinuxWatchdog::getTimeout() {
  if (fd_ < 0) return fw::Status::NotReady;
  int t = 0;
  if (::ioctl(fd_, WDIOC_GETTIMEOUT, &t) != 0) return fail(errno);
  if (t <= 0) {
    ++errors_;
    return fw::Status::BadData;
  }
  return static_cast<uint32_t>(t);
}

fw::Status LinuxWatchdog::keepalive() {
  if (fd_ < 0) return fw::Status::NotReady;
  int unused = 0;  // the kernel ignores the argument; pass a valid pointer anyway
  if (::ioctl(fd_, WDIOC_KEEPALIVE, &unused) != 0) return fail(errno);
  return fw::Status::Ok;
}

fw::Result<hal::WatchdogBootStatus> LinuxWatchdog::bootStatus() const {
  if (boot_read_ != fw::Status::Ok) return boot_read_;
  return boot_;
}

fw::Status LinuxWatchdog::magicClose() {
  if (fd_ < 0) return fw::Status::NotReady;
  fw::Status s = fw::Status::Ok;
  ssize_t n = -1;
  for (int attempt = 0; attempt < 3; ++attempt) {  // bounded retry on a signal
    n = ::write(fd_, "V", 1);
    if (n >= 0 || errno != EINTR) break;
  }
  if (n != 1) s = n < 0 ? fail(errno) : fail(EIO);
  if (::close(fd_) != 0 && s == fw::Status::Ok) s = fail(errno);
  fd_ = -1;
  return s;
}

}  // namespace drv::lnx
