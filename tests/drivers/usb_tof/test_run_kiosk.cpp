// `backreach run --board kiosk`: the firmware's frame path on the USB ToF camera, through the real libusb,
// against the emulated module under umockdev (in this process: umockdev's ioctl handler lives here). Faults
// are injected while it runs; the run's JSON summary must show each in the driver's counters, and the
// stream must recover and keep delivering frames.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "firmware/cli/commands.hpp"
#include "tests/drivers/emulated_run.hpp"
#include "tests/drivers/usb_tof/tof_emulator.hpp"

namespace {

using emutest::num;
using emutest::preloadActive;
using emutest::sleepMs;

emu::TofEmulator* emulator() {
  static emu::TofEmulator e{emu::EmulatorConfig{}};
  return &e;
}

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
  emutest::Phases ph;
  std::atomic<bool> done{false};
  unsigned long long seen_frames = 0;  // executive frames done when the run was stopped (as its watcher saw them)
  std::vector<std::string> out;
  const int rc = emutest::runInPhases(
      {"--board", "kiosk", "--frames", "0", "--no-log", "--no-physics", "--quiet", "--rt-priority", "0", "--no-mlock"},
      out, ph, [&] {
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
          if (ph.waitFor("the reconnect (the stream started again)",
                         [&] { return emulator()->stats().starts > at_unplug.starts; })) {
            const uint64_t sent_then = sent();
            const unsigned long long frames_then = cli::runFramesDone();
            // Longer than the fixed run of 140 frames went on after its reconnect (about 100 executive frames): an
            // executive frame takes at most one sensor frame, and on a loaded machine they come in bursts (waiting
            // for 100 and 90: 131 executive frames in all, 57 of them without a new sensor frame).
            if (ph.waitFor("120 frames after the reconnect, 150 executive frames",
                           [&] { return sent() >= sent_then + 120 && cli::runFramesDone() >= frames_then + 150; }))
              seen_frames = cli::runFramesDone();
          }
        }
      });
  const std::string summary = out.empty() ? std::string() : out.back();
  std::printf("[ figures  ] %s", summary.c_str());
  std::printf("[ figures  ] executive frames when it was stopped: %llu\n", seen_frames);
  ASSERT_EQ(ph.missing, "") << "a phase of the run did not come";
  ASSERT_EQ(rc, 0);
  ASSERT_TRUE(done.load());
  const long long frames = num(summary, nullptr, "frames");
  EXPECT_GE(frames, static_cast<long long>(seen_frames));
  EXPECT_EQ(num(summary, "usb", "crc_errors"), 1);
  EXPECT_GE(num(summary, "usb", "resyncs"), 1);
  EXPECT_EQ(num(summary, "usb", "partial_frames"), 1);
  EXPECT_GE(num(summary, "usb", "disconnects"), 1);
  EXPECT_GE(num(summary, "usb", "reconnects"), 1);
  // Frames kept flowing after the replug, and reached the pipeline.
  EXPECT_GT(num(summary, "usb", "frames"), 60);
  EXPECT_LT(num(summary, nullptr, "no_sensor_frame"), frames - 60);
}

TEST(RunKiosk, NoCameraIsAClearRunWithoutFrames) {
  if (!preloadActive()) {
    std::printf("USB_TOF_EMULATION_UNAVAILABLE: not running under umockdev's preload\n");
    GTEST_SKIP() << "needs umockdev's LD_PRELOAD library";
  }
  std::vector<std::string> out;
  const int rc = clitest::captureStdout(cli::cmdRun,
                                        {"--board", "kiosk", "--serial", "NOT-THERE", "--frames", "30", "--no-log",
                                         "--no-physics", "--quiet", "--rt-priority", "0", "--no-mlock"},
                                        out);
  const std::string summary = out.empty() ? std::string() : out.back();
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(num(summary, nullptr, "no_sensor_frame"), 30);
  EXPECT_GE(num(summary, "usb", "open_failures"), 1);
  EXPECT_EQ(num(summary, "usb", "frames"), 0);
}

}  // namespace
