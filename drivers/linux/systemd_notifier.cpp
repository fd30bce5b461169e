#include "drivers/linux/systemd_notifier.hpp"

#include <systemd/sd-daemon.h>

#include <cstdio>
#include <cstdlib>

#include "drivers/linux/errno_status.hpp"

namespace drv::lnx {

fw::Status SystemdNotifier::init() {
  const char* sock = std::getenv("NOTIFY_SOCKET");
  active_ = sock != nullptr && sock[0] != '\0';
  interval_ns_ = 0;
  uint64_t usec = 0;
  const int r = ::sd_watchdog_enabled(0, &usec);
  if (r < 0) {
    ++errors_;
    last_errno_ = -r;
    return fw::Status::BadData;
  }
  if (r > 0) interval_ns_ = static_cast<int64_t>(usec) * 1000;
  return fw::Status::Ok;
}

fw::Status SystemdNotifier::send(const char* message) {
  const int r = ::sd_notify(0, message);
  if (r > 0) {
    ++sent_;
    return fw::Status::Ok;
  }
  if (r == 0) {  // no NOTIFY_SOCKET: not started by a service manager
    ++unsent_;
    return fw::Status::Ok;
  }
  ++errors_;
  last_errno_ = -r;
  const fw::Status s = statusFromErrno(-r);
  return s == fw::Status::Ok ? fw::Status::IoError : s;
}

fw::Status SystemdNotifier::ready() { return send("READY=1"); }
fw::Status SystemdNotifier::watchdog() { return send("WATCHDOG=1"); }
fw::Status SystemdNotifier::stopping() { return send("STOPPING=1"); }

fw::Status SystemdNotifier::status(const char* text) {
  if (text == nullptr) return fw::Status::InvalidArg;
  // Precision bounds the copy; a newline would start a second assignment, so the text ends there.
  int n = 0;
  while (n < static_cast<int>(kMaxStatusChars) && text[n] != '\0' && text[n] != '\n') ++n;
  std::snprintf(buf_, sizeof buf_, "STATUS=%.*s", n, text);
  return send(buf_);
}

}  // namespace drv::lnx
