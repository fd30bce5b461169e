// The common steps of the tests that run a command against an emulated USB device (tests/drivers/usb_tof,
// tests/drivers/kinect2, tests/drivers/uvc_depth, the kiosk's calibration): whether umockdev's preload is in
// the process, the fields of the commands' JSON summary lines, and `backreach run` phase by phase: an endless
// run (--frames 0) stopped from the test once each phase has been seen, every wait bounded. On a loaded
// machine or under emulation a fixed frame count could end before the faults were injected or the replug
// found.
#pragma once

#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <thread>
#include <vector>

#include "firmware/cli/commands.hpp"
#include "tests/firmware/cli/cli_capture.hpp"

namespace emutest {

//! umockdev's preload is in the process (umockdev_in_mock_environment() answers for the testbed's own
//! environment variable, which only exists once a testbed was created).
inline bool preloadActive() {
  const char* p = std::getenv("LD_PRELOAD");
  return p != nullptr && std::strstr(p, "libumockdev-preload") != nullptr;
}

//! Milliseconds on the monotonic clock.
inline int64_t nowMs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1000 + ts.tv_nsec / 1'000'000;
}

inline void sleepMs(int ms) {
  timespec ts{ms / 1000, (ms % 1000) * 1'000'000L};
  nanosleep(&ts, nullptr);
}

//! The text after "key": up to the next , or } (inside the object that follows "object":, when given; our
//! writer's output: no spaces); a string's quotes are taken off. Empty: not there.
inline std::string field(const std::string& line, const char* object, const char* key) {
  size_t at = 0;
  if (object) {
    at = line.find(std::string("\"") + object + "\":{");
    if (at == std::string::npos) return "";
  }
  const std::string k = std::string("\"") + key + "\":";
  at = line.find(k, at);
  if (at == std::string::npos) return "";
  at += k.size();
  const size_t end = line.find_first_of(",}", at);
  std::string v = line.substr(at, end - at);
  if (v.size() >= 2 && v.front() == '"') v = v.substr(1, v.size() - 2);
  return v;
}
//! The integer of field(); -1: not there.
inline long long num(const std::string& line, const char* object, const char* key) {
  const std::string v = field(line, object, key);
  return v.empty() ? -1 : std::atoll(v.c_str());
}

//! The phases of a run, each waited for at most 60 s. The first phase that did not come is kept (the later
//! ones are not waited for); a run that ended by itself ends every wait.
struct Phases {
  std::atomic<bool> returned{false};  // the command came back
  std::string missing;                // the phase that did not come (empty: all came)
  template <class Done>
  bool waitFor(const char* phase, Done done) {
    if (!missing.empty()) return false;
    for (int i = 0; i < 6000 && !done() && !returned.load(); ++i) sleepMs(10);
    if (done()) return true;
    missing = returned.load() ? std::string(phase) + " (the run had ended)" : std::string(phase) + " (waited 60 s)";
    return false;
  }
};

//! Runs `backreach run ARGS` (in this process, stdout captured into `lines`) while `script()` waits for
//! the phases and injects faults on a thread of its own; once the script is through, the run is asked to
//! stop until it has. Returns the command's exit status; ph.missing names a phase that did not come.
template <class Script>
int runInPhases(const std::vector<std::string>& args, std::vector<std::string>& lines, Phases& ph, Script script) {
  std::thread driver([&] {
    script();
    while (!ph.returned.load()) {
      cli::requestRunStop();
      sleepMs(10);
    }
  });
  const int rc = clitest::captureStdout(cli::cmdRun, args, lines);
  ph.returned = true;
  driver.join();
  return rc;
}

}  // namespace emutest
