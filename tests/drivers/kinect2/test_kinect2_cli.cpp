// `backreach tof --driver kinect2` end to end against the emulated Kinect v2 under umockdev: the command finds
// the sensor (by serial), brings it up through its command transactions, streams decoded frames through the
// detection pipeline, prints one line per frame and the driver's counters in its summary, including faults
// injected while it runs; fewer frames than asked is exit status 1. The command runs in this process
// (umockdev's ioctl handler lives here), its stdout captured.
#include <gtest/gtest.h>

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
#include "tests/drivers/kinect2/kinect2_emulator.hpp"
#include "tests/drivers/emulated_run.hpp"

namespace {

using emutest::preloadActive;

emu::Kinect2Emulator* emulator() {
  static emu::Kinect2Emulator e{emu::Kinect2EmulatorConfig{}};
  return &e;
}

int runTof(std::vector<std::string> args, std::vector<std::string>& lines) {
  args.insert(args.begin(), {"--driver", "kinect2"});
  return clitest::captureStdout(cli::cmdTof, args, lines);
}

// The integer after "key": (inside the object that follows "object":, when given; our writer: no spaces).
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

void waitSent(uint64_t n) {
  // Bounded: a run that never streams ends the wait (its own assertions then fail).
  for (int i = 0; i < 60'000 && emulator()->stats().frames_sent < n; ++i) {
    timespec ts{0, 2'000'000};
    nanosleep(&ts, nullptr);
  }
}

class Kinect2Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!preloadActive()) {
      std::printf("KINECT2_EMULATION_UNAVAILABLE: not running under umockdev's preload\n");
      GTEST_SKIP() << "needs umockdev's LD_PRELOAD library (umockdev-wrapper, or qemu -E LD_PRELOAD=...)";
    }
    ASSERT_TRUE(emulator()->ok()) << emulator()->error();
    emulator()->resetFaults();
  }
};

TEST_F(Kinect2Cli, StreamsDecodedFramesThroughThePipelineAndReportsCounters) {
  std::vector<std::string> lines;
  const uint64_t starts = emulator()->stats().stream_starts;
  const int rc = runTof({"--frames", "6", "--timeout", "120", "--decimate", "--serial", "000123456789"}, lines);
  EXPECT_EQ(rc, 0);
  ASSERT_EQ(lines.size(), 7u);  // 6 frames, one summary
  for (size_t i = 0; i + 1 < lines.size(); ++i) {
    EXPECT_NE(lines[i].find("\"seq\":"), std::string::npos) << lines[i];
    EXPECT_NE(lines[i].find("\"state\":"), std::string::npos) << lines[i];
  }
  const std::string& s = lines.back();
  std::printf("[ summary  ] %s", s.c_str());
  EXPECT_EQ(field(s, nullptr, "frames"), 6);
  EXPECT_NE(s.find("\"driver\":\"kinect2\""), std::string::npos) << s;
  EXPECT_NE(s.find("\"serial\":\"000123456789\""), std::string::npos) << s;
  EXPECT_NE(s.find("\"firmware\":\"2.3.4.5\""), std::string::npos) << s;
  EXPECT_EQ(field(s, nullptr, "width"), 256);
  EXPECT_EQ(field(s, nullptr, "height"), 212);
  EXPECT_GE(field(s, "counters", "frames"), 6);
  EXPECT_EQ(field(s, "counters", "command_attempts"), 6);  // the six start-up transactions, once each
  EXPECT_EQ(field(s, "counters", "link_attempts"), 7);     // and the six USB 3 link steps and the resume
  EXPECT_EQ(field(s, "counters", "link_timeouts"), 0);
  EXPECT_EQ(field(s, "counters", "link_refused"), 0);
  EXPECT_EQ(field(s, "counters", "disconnects"), 0);
  EXPECT_EQ(field(s, "counters", "stalls"), 0);
  EXPECT_EQ(field(s, "counters", "reconnects"), 0);
  EXPECT_EQ(emulator()->stats().stream_starts, starts + 1);
  EXPECT_EQ(emulator()->stats().depth_alt, 0);  // closed: the stream switched off
}

TEST_F(Kinect2Cli, FaultsAndAnUnplugDuringTheRunShowInItsCounters) {
  const uint64_t sent0 = emulator()->stats().frames_sent;
  std::atomic<bool> done{false};
  std::thread injector([&] {
    waitSent(sent0 + 3);
    emulator()->dropPacket();
    waitSent(sent0 + 5);
    emulator()->corruptFooter();
    // Frames to spare before the unplug: a broken frame is counted when the next one begins.
    waitSent(sent0 + 10);
    emulator()->unplug();
    timespec ts{0, 300'000'000};
    nanosleep(&ts, nullptr);
    emulator()->replug();
    done = true;
  });
  std::vector<std::string> lines;
  // Enough frames that the run outlasts the replug: at least 12 of them after it.
  const int rc = runTof({"--frames", "24", "--timeout", "120", "--decimate", "--quiet"}, lines);
  injector.join();
  ASSERT_TRUE(done.load());
  EXPECT_EQ(rc, 0);
  ASSERT_EQ(lines.size(), 1u);
  const std::string& s = lines[0];
  std::printf("[ summary  ] %s", s.c_str());
  EXPECT_EQ(field(s, nullptr, "frames"), 24);
  EXPECT_GE(field(s, "counters", "packet_errors"), 1);
  EXPECT_GE(field(s, "counters", "bad_footer"), 1);
  EXPECT_GE(field(s, "counters", "incomplete"), 2);  // both frames dropped, not handed on
  EXPECT_EQ(field(s, "counters", "disconnects"), 1);
  EXPECT_EQ(field(s, "counters", "reconnects"), 1);
  // Whichever came first after the replug (the hotplug arrival or the backoff timer) is named once.
  EXPECT_EQ(field(s, "counters", "found_by_hotplug") + field(s, "counters", "found_by_backoff"), 1);
}

TEST_F(Kinect2Cli, NoMatchingSensorFailsAfterTheTimeout) {
  std::vector<std::string> lines;
  EXPECT_EQ(runTof({"--frames", "3", "--timeout", "1", "--serial", "NOT-THERE", "--quiet"}, lines), 1);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(field(lines[0], nullptr, "frames"), 0);
  EXPECT_EQ(field(lines[0], nullptr, "frames_requested"), 3);
  EXPECT_GE(field(lines[0], "counters", "open_failures"), 1);
  EXPECT_EQ(field(lines[0], "counters", "frames"), 0);
}

TEST_F(Kinect2Cli, BadOptionsAreUsageErrors) {
  std::vector<std::string> lines;
  EXPECT_EQ(runTof({"--vid", "045e"}, lines), 2);  // the sensor's ids are its own
  EXPECT_EQ(runTof({"--serial", "0123456789012345678901234567890123456789"}, lines), 2);
  EXPECT_EQ(runTof({"--stall-ms", "1"}, lines), 2);
  std::vector<std::string> other = {"--driver", "kinect3"};
  EXPECT_EQ(clitest::captureStdout(cli::cmdTof, other, lines), 2);
}

}  // namespace
