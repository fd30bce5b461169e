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
#include "tests/cli_capture.hpp"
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

void waitFrames(uint64_t n) {
  while (emulator()->stats().frames_sent < n) {
    timespec ts{0, 2'000'000};
    nanosleep(&ts, nullptr);
  }
}

TEST(RunKiosk, StreamsFromTheUsbCameraAndRecoversFromFaults) {
  if (!preloadActive()) {
    std::printf("USB_TOF_EMULATION_UNAVAILABLE: not running under umockdev's preload\n");
    GTEST_SKIP() << "needs umockdev's LD_PRELOAD library (umockdev-wrapper, or qemu -E LD_PRELOAD=...)";
  }
  ASSERT_TRUE(emulator()->ok()) << emulator()->error();
  emulator()->resetFaults();
  std::atomic<bool> done{false};
  std::thread injector([&] {
    waitFrames(10);
    emulator()->injectCrcError();
    waitFrames(16);
    emulator()->injectGarbage(2000);
    waitFrames(22);
    emulator()->injectShortPacket();
    waitFrames(28);
    emulator()->unplug();
    timespec ts{0, 400'000'000};
    nanosleep(&ts, nullptr);
    emulator()->replug();
    done = true;
  });
  std::string summary;
  const int rc = runRun({"--board", "kiosk", "--frames", "140", "--no-log", "--no-physics", "--quiet", "--rt-priority", "0",
                         "--no-mlock"},
                        summary);
  injector.join();
  std::printf("[ figures  ] %s", summary.c_str());
  ASSERT_EQ(rc, 0);
  ASSERT_TRUE(done.load());
  EXPECT_EQ(field(summary, nullptr, "frames"), 140);
  EXPECT_EQ(field(summary, "usb", "crc_errors"), 1);
  EXPECT_GE(field(summary, "usb", "resyncs"), 1);
  EXPECT_EQ(field(summary, "usb", "partial_frames"), 1);
  EXPECT_GE(field(summary, "usb", "disconnects"), 1);
  EXPECT_GE(field(summary, "usb", "reconnects"), 1);
  // Frames kept flowing after the replug, and reached the pipeline.
  EXPECT_GT(field(summary, "usb", "frames"), 60);
  EXPECT_LT(field(summary, nullptr, "no_sensor_frame"), 140 - 60);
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
