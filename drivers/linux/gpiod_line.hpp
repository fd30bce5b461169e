// hal::GpioLine over libgpiod 1.6's C API (the character device /dev/gpiochipN). libgpiod's C++ bindings
// throw, so they are not used.
#pragma once

#include <cstdint>

#include "hal/gpio.hpp"

struct gpiod_chip;
struct gpiod_line;

namespace drv::lnx {

class GpiodLine final : public hal::GpioLine {
 public:
  GpiodLine() = default;
  GpiodLine(const GpiodLine&) = delete;
  GpiodLine& operator=(const GpiodLine&) = delete;
  ~GpiodLine() override;

  //! Requests line `offset` of the chip at `chip_path` as an output named `consumer`, driven to
  //! `initial_active` at once. `active_low` inverts the electrical level. Start-up only.
  fw::Status open(const char* chip_path, uint32_t offset, const char* consumer, bool initial_active,
                  bool active_low = false);
  //! Releases the line (it keeps its last level or returns to the kernel's default, per driver).
  void close();
  bool isOpen() const { return line_ != nullptr; }

  const char* name() const override { return name_; }
  fw::Status set(bool active) override;

  //! The level last driven successfully.
  bool active() const { return active_; }
  //! Failed calls so far, and the errno of the last one (0 if none).
  uint64_t errors() const { return errors_; }
  int lastErrno() const { return last_errno_; }

 private:
  fw::Status fail(int err);

  gpiod_chip* chip_ = nullptr;
  gpiod_line* line_ = nullptr;
  char name_[48] = "gpio:unopened";
  bool active_ = false;
  uint64_t errors_ = 0;
  int last_errno_ = 0;
};

}  // namespace drv::lnx
