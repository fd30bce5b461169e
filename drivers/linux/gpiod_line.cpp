#include "drivers/linux/gpiod_line.hpp"

#include <gpiod.h>

#include <cerrno>
#include <cstdio>

#include "drivers/linux/errno_status.hpp"

namespace drv::lnx {

GpiodLine::~GpiodLine() { close(); }

fw::Status GpiodLine::fail(int err) {
  ++errors_;
  last_errno_ = err;
  const fw::Status s = statusFromErrno(err);
  return s == fw::Status::Ok ? fw::Status::IoError : s;
}

fw::Status GpiodLine::open(const char* chip_path, uint32_t offset, const char* consumer, bool initial_active,
                           bool active_low) {
  if (chip_path == nullptr || chip_path[0] == '\0' || consumer == nullptr) return fw::Status::InvalidArg;
  if (line_ != nullptr) return fw::Status::Busy;
  std::snprintf(name_, sizeof name_, "%s:%u", chip_path, static_cast<unsigned>(offset));
  errno = 0;
  chip_ = ::gpiod_chip_open(chip_path);
  if (chip_ == nullptr) return fail(errno);
  if (offset >= ::gpiod_chip_num_lines(chip_)) {
    close();
    ++errors_;
    return fw::Status::InvalidArg;
  }
  gpiod_line* line = ::gpiod_chip_get_line(chip_, offset);
  if (line == nullptr) {
    const int err = errno;
    close();
    return fail(err);
  }
  const int flags = active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0;
  if (::gpiod_line_request_output_flags(line, consumer, flags, initial_active ? 1 : 0) != 0) {
    const int err = errno;
    close();
    return fail(err);
  }
  line_ = line;
  active_ = initial_active;
  return fw::Status::Ok;
}

void GpiodLine::close() {
  if (line_ != nullptr) ::gpiod_line_release(line_);
  line_ = nullptr;
  if (chip_ != nullptr) ::gpiod_chip_close(chip_);
  chip_ = nullptr;
}

fw::Status GpiodLine::set(bool active) {
  if (line_ == nullptr) return fw::Status::NotReady;
  if (::gpiod_line_set_value(line_, active ? 1 : 0) != 0) return fail(errno);
  active_ = active;
  return fw::Status::Ok;
}

}  // namespace drv::lnx
