// `backreach tof` end to end against the emulated module under umockdev: the command opens the camera by
// VID/PID/serial, configures it, streams frames through the pipeline and reports the driver's counters,
// including faults injected while it runs. The command runs in this process (umockdev's ioctl handler lives
// here), its stdout captured in a temporary file.
#include <gtest/gtest.h>

#include <fcntl.h>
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
#include "tests/drivers/usb_tof/tof_emulator.hpp"
#include "tests/drivers/emulated_run.hpp"

namespace {

using emutest::preloadActive;

emu::TofEmulator* emulator() {
  static emu::TofEmulator e{emu::EmulatorConfig{}};
  return &e;
}

// Runs `backreach tof ARGS` with stdout captured; returns the exit status and the output lines.
int runTof(std::vector<const char*> args, std::vector<std::string>& lines) {
  return clitest::captureStdout(cli::cmdTof, std::vector<std::string>(args.begin(), args.end()), lines);
}

// The integer after "key": in a JSON line (our own writer's output: no spaces).
long long field(const std::string& line, const char* key) {
  const std::string k = std::string("\"") + key + "\":";
  const size_t at = line.find(k);
  if (at == std::string::npos) return -1;
  return std::atoll(line.c_str() + at + k.size());
}

class TofCli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!preloadActive()) {
      std::printf("USB_TOF_EMULATION_UNAVAILABLE: not running under umockdev's preload\n");
      GTEST_SKIP() << "needs umockdev's LD_PRELOAD library (umockdev-wrapper, or qemu -E LD_PRELOAD=...)";
    }
    ASSERT_TRUE(emulator()->ok()) << emulator()->error();
    emulator()->resetFaults();
  }
};

TEST_F(TofCli, StreamsFramesThroughThePipelineAndReportsCounters) {
  std::vector<std::string> lines;
  const int rc =
      runTof({"--frames", "15", "--timeout", "120", "--integration", "900", "--serial", "BRT-EMU-0001"}, lines);
  EXPECT_EQ(rc, 0);
  ASSERT_EQ(lines.size(), 16u);  // 15 frames, one summary
  for (size_t i = 0; i + 1 < lines.size(); ++i) {
    EXPECT_NE(lines[i].find("\"seq\":"), std::string::npos) << lines[i];
    EXPECT_NE(lines[i].find("\"state\":"), std::string::npos) << lines[i];
  }
  const std::string& s = lines.back();
  EXPECT_EQ(field(s, "frames"), 15);
  EXPECT_NE(s.find("\"serial\":\"BRT-EMU-0001\""), std::string::npos) << s;
  EXPECT_EQ(field(s, "crc_errors"), 0);
  EXPECT_EQ(field(s, "reconnects"), 0);
  EXPECT_EQ(emulator()->stats().integration_us, 900);
}

TEST_F(TofCli, FaultsInjectedDuringTheRunShowInItsCounters) {
  std::atomic<bool> stop{false};
  std::thread injector([&] {
    while (!stop && emulator()->stats().frames_sent < 4) {
      timespec ts{0, 2'000'000};
      nanosleep(&ts, nullptr);
    }
    emulator()->injectCrcError();
    emulator()->injectGarbage(1000);
  });
  std::vector<std::string> lines;
  const int rc = runTof({"--frames", "12", "--timeout", "120", "--quiet"}, lines);
  stop = true;
  injector.join();
  EXPECT_EQ(rc, 0);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(field(lines[0], "frames"), 12);
  EXPECT_EQ(field(lines[0], "crc_errors"), 1);
  EXPECT_EQ(field(lines[0], "resyncs"), 1);
  EXPECT_EQ(field(lines[0], "garbage_bytes"), 1000);
}

TEST_F(TofCli, NoMatchingCameraFailsAfterTheTimeout) {
  std::vector<std::string> lines;
  EXPECT_EQ(runTof({"--frames", "3", "--timeout", "1", "--serial", "NOT-THERE", "--quiet"}, lines), 1);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(field(lines[0], "frames"), 0);
  EXPECT_GE(field(lines[0], "open_failures"), 2);
  EXPECT_EQ(emulator()->stats().starts, 0u);
}

TEST_F(TofCli, BadOptionsAreUsageErrors) {
  std::vector<std::string> lines;
  EXPECT_EQ(runTof({"--integration", "5000"}, lines), 2);
  EXPECT_EQ(runTof({"--vid", "xyz"}, lines), 2);
  EXPECT_EQ(runTof({"--bogus"}, lines), 2);
}

}  // namespace
