// Scripted fakes of the health supervisor's outputs. They record into fixed storage (no heap), so the
// allocation test can run through them.
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "hal/gpio.hpp"
#include "hal/service_manager.hpp"
#include "hal/watchdog.hpp"

namespace health_test {

//! Shared fake time: outputs stamp their calls with it.
struct FakeTime {
  int64_t now_ns = 0;
};

class FakeWatchdog final : public hal::Watchdog {
 public:
  explicit FakeWatchdog(const FakeTime& t) : t_(t) {}
  const char* name() const override { return "fake-watchdog"; }
  fw::Result<uint32_t> setTimeout(uint32_t seconds) override {
    requested_s = seconds;
    if (set_status != fw::Status::Ok) return set_status;
    timeout_s = seconds > max_s ? max_s : seconds;
    return timeout_s;
  }
  fw::Result<uint32_t> getTimeout() override {
    if (get_status != fw::Status::Ok) return get_status;
    return timeout_s;
  }
  fw::Status keepalive() override {
    if (magic_closed) return fw::Status::NotReady;
    if (fail_keepalives > 0) {
      --fail_keepalives;
      return fw::Status::IoError;
    }
    ++keepalives;
    last_keepalive_ns = t_.now_ns;
    return fw::Status::Ok;
  }
  fw::Result<hal::WatchdogBootStatus> bootStatus() const override { return boot; }
  fw::Status magicClose() override {
    magic_closed = true;
    return fw::Status::Ok;
  }

  uint32_t max_s = 60;      // the hardware's largest timeout: requests above are clamped
  uint32_t timeout_s = 30;  // in force before setTimeout
  uint32_t requested_s = 0;
  fw::Status set_status = fw::Status::Ok;
  fw::Status get_status = fw::Status::Ok;
  hal::WatchdogBootStatus boot{};
  uint32_t fail_keepalives = 0;
  uint64_t keepalives = 0;
  int64_t last_keepalive_ns = -1;
  bool magic_closed = false;

 private:
  const FakeTime& t_;
};

class FakeLine final : public hal::GpioLine {
 public:
  static constexpr uint32_t kMaxWrites = 4096;
  explicit FakeLine(const FakeTime& t) : t_(t) {}
  const char* name() const override { return "fake-line"; }
  fw::Status set(bool active) override {
    if (fail_writes > 0) {
      --fail_writes;
      return fw::Status::IoError;
    }
    level = active;
    if (count < kMaxWrites) {
      at_ns[count] = t_.now_ns;
      value[count] = active;
    }
    ++count;
    last_write_ns = t_.now_ns;
    return fw::Status::Ok;
  }
  bool level = false;
  uint32_t count = 0;
  uint32_t fail_writes = 0;
  int64_t last_write_ns = -1;
  std::array<int64_t, kMaxWrites> at_ns{};
  std::array<bool, kMaxWrites> value{};

 private:
  const FakeTime& t_;
};

class FakeServiceManager final : public hal::ServiceManager {
 public:
  static constexpr uint32_t kMaxMessages = 1024;
  FakeServiceManager(const FakeTime& t, int64_t interval_ns) : t_(t), interval_(interval_ns) {}
  fw::Status ready() override { return record("READY=1"); }
  fw::Status status(const char* text) override {
    char buf[160];
    std::snprintf(buf, sizeof buf, "STATUS=%s", text);
    return record(buf);
  }
  fw::Status watchdog() override {
    const fw::Status s = record("WATCHDOG=1");
    if (s == fw::Status::Ok) {
      ++watchdogs;
      last_watchdog_ns = t_.now_ns;
    }
    return s;
  }
  fw::Status stopping() override { return record("STOPPING=1"); }
  int64_t watchdogIntervalNs() const override { return interval_; }

  //! Messages that start with `prefix`.
  uint32_t countOf(const char* prefix) const {
    uint32_t n = 0;
    for (uint32_t i = 0; i < stored(); ++i) n += std::strncmp(msg[i].data(), prefix, std::strlen(prefix)) == 0;
    return n;
  }
  //! Index of the first message equal to `text` at or after `from`, or -1.
  int find(const char* text, uint32_t from = 0) const {
    for (uint32_t i = from; i < stored(); ++i) {
      if (std::strcmp(msg[i].data(), text) == 0) return static_cast<int>(i);
    }
    return -1;
  }
  uint32_t stored() const { return count < kMaxMessages ? count : kMaxMessages; }

  uint32_t count = 0;
  uint32_t fail_next = 0;
  uint64_t watchdogs = 0;
  int64_t last_watchdog_ns = -1;
  std::array<std::array<char, 160>, kMaxMessages> msg{};
  std::array<int64_t, kMaxMessages> at_ns{};

 private:
  fw::Status record(const char* text) {
    if (fail_next > 0) {
      --fail_next;
      return fw::Status::Disconnected;
    }
    if (count < kMaxMessages) {
      std::snprintf(msg[count].data(), msg[count].size(), "%s", text);
      at_ns[count] = t_.now_ns;
    }
    ++count;
    return fw::Status::Ok;
  }
  const FakeTime& t_;
  int64_t interval_;
};

}  // namespace health_test
