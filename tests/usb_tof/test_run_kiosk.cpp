// `backreach run --board kiosk`: the firmware's frame path on the USB ToF camera, through the real libusb,
// against the emulated module under umockdev (in this process: umockdev's ioctl handler lives here). Faults
// are injected while it runs; the run's JSON summary must show each in the driver's counters, and the
// stream must recover and keep delivering frames.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <thread>
#include <vector>

#include "firmware/cli/commands.hpp"
#include "tests/firmware/cli/cli_capture.hpp"
#include "tests/usb_tof/tof_emulator.hpp"

namespace {

bool preloadActive() {
  const char* p = std::getenv("LD_PRELOAD");
  return p != nullptr && std::strstr(p, "libumockdev-preload") != nullptr;
}

emu::TofEmulator* emulator() {
  static emu::TofEmulator e{emu::EmulatorConfig{}};
  return &e;
}

// Runs `backreach run ARGS` with stdout captured; returns the exit status and the last line (the summary).
int runRun(std::vector<const char*> args, std::string& summary) {
  std::vector<std::string> lines;
  const int rc = clitest::captureStdout(cli::cmdRun, std::vector<std::string>(args.begin(), args.end()), lines);
  if (!lines.empty()) summary = lines.back();
  return rc;
}

// The integer after "key": inside the object that follows "object": (our writer's output: no spaces).
long long field(const std::string& line, const char* object, const char* key) {
  size_t at = 0;
  if (object) {
    at = line.find(std::string("\"") + object + "\":{");
    if (at == std::string::npos) return -1;
  }
  const std::string k = std::string("\"") + key + "\":";
  at = line.find(k, at);
  if (at == std::string::npos) return -1;
  return std::atoll(line.c_str() + at + k.size());
}

void sleepMs(int ms) {
  timespec ts{ms / 1000, (ms % 1000) * 1'000'000L};
  nanosleep(&ts, nullptr);
}

// The phases of an endless run, each waited for at most 60 s, then the run is stopped. The first phase that
// did not come is kept (the later ones are not waited for); a run that ended by itself ends every wait.
struct Phases {
  std::atomic<bool> returned{false};  // cmdRun() came back
  std::string missing;                // the phase that did not come (empty: all came)
  template <class Done>
  bool waitFor(const char* phase, Done done) {
    if (!missing.empty()) return false;
    for (int i = 0; i < 6000 && !done() && !returned.load(); ++i) sleepMs(10);
    if (done()) return true;
    missing = returned.load() ? std::string(phase) + " (the run had ended)" : std::string(phase) + " (waited 60 s)";
    return false;
  }
  void stopRun() {
    while (!returned.load()) {
      cli::requestRunStop();
      sleepMs(10);
    }
  }
};

// An endless run (--frames 0), stopped from the test once each phase has been seen: frames before the faults,
// the unplug seen by the driver, the reconnect (the stream started again), frames after it. On a loaded
// machine or under emulation a fixed frame count could end before the replug was found.
TEST(RunKiosk, StreamsFromTheUsbCameraAndRecoversFromFaults) {
  if (!preloadActive()) {
    std::printf("USB_TOF_EMULATION_UNAVAILABLE: not running under umockdev's preload\n");
    GTEST_SKIP() << "needs umockdev's LD_PRELOAD library (umockdev-wrapper, or qemu -E LD_PRELOAD=...)";
  }
  ASSERT_TRUE(emulator()->ok()) << emulator()->error();
  emulator()->resetFaults();
  Phases ph;
  std::atomic<bool> done{false};
  unsigned long long seen_frames = 0;  // executive frames done when the run was stopped (as its watcher saw them)
  std::thread injector([&] {
    auto sent = [] { return emulator()->stats().frames_sent; };
    if (ph.waitFor("10 frames before the faults", [&] { return sent() >= 10; })) emulator()->injectCrcError();
    if (ph.waitFor("16 frames", [&] { return sent() >= 16; })) emulator()->injectGarbage(2000);
    if (ph.waitFor("22 frames", [&] { return sent() >= 22; })) emulator()->injectShortPacket();
    if (ph.waitFor("28 frames before the unplug", [&] { return sent() >= 28; })) {
      const emu::EmulatorStats at_unplug = emulator()->stats();
      emulator()->unplug();
      if (ph.waitFor("the unplug seen by the driver",
                     [&] { return emulator()->stats().unplugged_reaps > at_unplug.unplugged_reaps; })) {
        sleepMs(400);
        emulator()->replug();
        done = true;
      }
      if (ph.waitFor("the reconnect (the stream started again)", [&] { return emulator()->stats().starts > at_unplug.starts; })) {
        const uint64_t sent_then = sent();
        const unsigned long long frames_then = cli::runFramesDone();
        // Longer than the fixed run of 140 frames went on after its reconnect (about 100 executive frames): an
        // executive frame takes at most one sensor frame, and on a loaded machine they come in bursts (waiting
        // for 100 and 90: 131 executive frames in all, 57 of them without a new sensor frame).
        if (ph.waitFor("120 frames after the reconnect, 150 executive frames", [&] {
              return sent() >= sent_then + 120 && cli::runFramesDone() >= frames_then + 150;
            }))
          seen_frames = cli::runFramesDone();
      }
    }
    ph.stopRun();
  });
  std::string summary;
  const int rc = runRun({"--board", "kiosk", "--frames", "0", "--no-log", "--no-physics", "--quiet", "--rt-priority", "0",
                         "--no-mlock"},
                        summary);
  ph.returned = true;
  injector.join();
  std::printf("[ figures  ] %s", summary.c_str());
  std::printf("[ figures  ] executive frames when it was stopped: %llu\n", seen_frames);
  ASSERT_EQ(ph.missing, "") << "a phase of the run did not come";
  ASSERT_EQ(rc, 0);
  ASSERT_TRUE(done.load());
  const long long frames = field(summary, nullptr, "frames");
  EXPECT_GE(frames, static_cast<long long>(seen_frames));
  EXPECT_EQ(field(summary, "usb", "crc_errors"), 1);
  EXPECT_GE(field(summary, "usb", "resyncs"), 1);
  EXPECT_EQ(field(summary, "usb", "partial_frames"), 1);
  EXPECT_GE(field(summary, "usb", "disconnects"), 1);
  EXPECT_GE(field(summary, "usb", "reconnects"), 1);
  // Frames kept flowing after the replug, and reached the pipeline.
  EXPECT_GT(field(summary, "usb", "frames"), 60);
  EXPECT_LT(field(summary, nullptr, "no_sensor_frame"), frames - 60);
}

TEST(RunKiosk, NoCameraIsAClearRunWithoutFrames) {
  if (!preloadActive()) {
    std::printf("USB_TOF_EMULATION_UNAVAILABLE: not running under umockdev's preload\n");
    GTEST_SKIP() << "needs umockdev's LD_PRELOAD library";
  }
  std::string summary;
  const int rc = runRun({"--board", "kiosk", "--serial", "NOT-THERE", "--frames", "30", "--no-log", "--no-physics", "--quiet",
                         "--rt-priority", "0", "--no-mlock"},
                        summary);
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(field(summary, nullptr, "no_sensor_frame"), 30);
  EXPECT_GE(field(summary, "usb", "open_failures"), 1);
  EXPECT_EQ(field(summary, "usb", "frames"), 0);
}

}  // namespace
