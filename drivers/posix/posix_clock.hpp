// hal::Clock over CLOCK_MONOTONIC and clock_nanosleep(TIMER_ABSTIME).
#pragma once

#include "hal/clock.hpp"

namespace drv {

class PosixClock final : public hal::Clock {
 public:
  int64_t nowNs() const override;
  void sleepUntilNs(int64_t t_ns) override;
};

//! A clock that only moves when told to: for tests and unpaced (as fast as possible) runs.
class ManualClock final : public hal::Clock {
 public:
  explicit ManualClock(int64_t start_ns = 0) : now_(start_ns) {}
  int64_t nowNs() const override { return now_; }
  void sleepUntilNs(int64_t t_ns) override {
    if (t_ns > now_) now_ = t_ns;
  }
  void advanceNs(int64_t d) { now_ += d; }

 private:
  int64_t now_;
};

}  // namespace drv
