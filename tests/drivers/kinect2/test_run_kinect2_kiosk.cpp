// `backreach run --board kiosk` with tof.driver = "kinect2" (from a configuration file) against the emulated
// Kinect v2 under umockdev: the whole kiosk (the executive and the detection, the wall of dice, the renderer
// headless, the health supervisor with the camera's I/O thread as tof_io) on the sensor's decoded frames,
// with stream faults and an unplug/replug injected while it runs; the run's JSON summary must show each in
// the driver's counters, frames must flow again after the replug, and no thread may have gone fatal. Then a
// clean run with `--record FILE`, and `backreach replay FILE`: the same frames and result hash. The commands
// run in this process (umockdev's ioctl handler lives here). Without umockdev's preload every test SKIPs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "firmware/cli/commands.hpp"
#include "firmware/config/last_good.hpp"
#include "tests/drivers/emulated_run.hpp"
#include "tests/drivers/kinect2/kinect2_emulator.hpp"

namespace {

using emutest::field;
using emutest::num;
using emutest::preloadActive;
using emutest::sleepMs;

emu::Kinect2Emulator* emulator() {
  static emu::Kinect2Emulator e{emu::Kinect2EmulatorConfig{}};
  return &e;
}
uint64_t sent() { return emulator()->stats().frames_sent; }

// A kiosk configuration for the emulated sensor (its serial; decimated grid) in a fresh directory.
struct KioskDir {
  char dir[64] = "/tmp/backreach_run_kinect2_XXXXXX";
  std::string cfg;
  bool make() {
    if (mkdtemp(dir) == nullptr) return false;
    cfg = std::string(dir) + "/kiosk.toml";
    FILE* f = std::fopen(cfg.c_str(), "w");
    if (!f) return false;
    std::fprintf(f,
                 "[board]\nname = \"kiosk\"\n\n"
                 "[camera]\nserial = \"000123456789\"\n\n"
                 "[camera.pose]\nposition_m = [0.0, 0.24, 0.04]\nrotation_deg = [55.0, 0.0, 0.0]\n\n"
                 "[display]\nwidth_m = 0.480\nheight_m = 0.288\n\n"
                 "[tof]\ndriver = \"kinect2\"\n\n[tof.kinect2]\ndecimate = true\n");
    std::fclose(f);
    return true;
  }
  void remove(const std::vector<std::string>& files) {
    for (const std::string& n : files) unlink((std::string(dir) + "/" + n).c_str());
    unlink(cfg.c_str());
    unlink((std::string(dir) + "/" + fw::config::kLastGoodName).c_str());
    rmdir(dir);
  }
};

class RunKinect2Kiosk : public ::testing::Test {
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

TEST_F(RunKinect2Kiosk, TheWholeKioskRunsOnTheSensorAndRecoversFromFaults) {
  KioskDir d;
  ASSERT_TRUE(d.make());
  const uint64_t sent0 = sent();
  emutest::Phases ph;
  std::atomic<bool> done{false};
  unsigned long long seen_frames = 0;  // executive frames done when the run was stopped (as its watcher saw them)
  std::vector<std::string> out;
  const int rc = emutest::runInPhases(
      {"--config", d.cfg, "--frames", "0", "--no-log", "--no-journal", "--quiet", "--rt-priority", "0", "--no-mlock",
       "--display", "headless", "--state-dir", d.dir},
      out, ph, [&] {
        if (ph.waitFor("4 frames before the faults", [&] { return sent() >= sent0 + 4; })) emulator()->dropPacket();
        if (ph.waitFor("6 frames", [&] { return sent() >= sent0 + 6; })) emulator()->missSubPacket();
        // Frames to spare before the unplug: a frame missing an image is counted when the next one begins.
        if (ph.waitFor("14 frames before the unplug", [&] { return sent() >= sent0 + 14; })) {
          const emu::Kinect2EmulatorStats at_unplug = emulator()->stats();
          emulator()->unplug();
          if (ph.waitFor("the unplug seen by the driver",
                         [&] { return emulator()->stats().unplugged_reaps > at_unplug.unplugged_reaps; })) {
            sleepMs(300);
            emulator()->replug();
            done = true;
          }
          if (ph.waitFor("the reconnect (the stream started again)",
                         [&] { return emulator()->stats().stream_starts > at_unplug.stream_starts; })) {
            const uint64_t sent_then = sent();
            const unsigned long long frames_then = cli::runFramesDone();
            // About as long as the fixed run of 120 frames went on after its reconnect (80 executive frames), and
            // sensor frames to spare: an executive frame takes at most one, and under load they come slower.
            if (ph.waitFor("40 frames after the reconnect, 80 executive frames",
                           [&] { return sent() >= sent_then + 40 && cli::runFramesDone() >= frames_then + 80; }))
              seen_frames = cli::runFramesDone();
          }
        }
      });
  d.remove({});
  ASSERT_EQ(ph.missing, "") << "a phase of the run did not come";
  ASSERT_TRUE(done.load());
  ASSERT_EQ(rc, 0);
  ASSERT_FALSE(out.empty());
  const std::string& s = out.back();
  std::printf(
      "[ figures  ] kinect2 frames %s, incomplete %s, packet errors %s, disconnects %s, reconnects %s, open failures "
      "%s; executive frames %s (%llu seen when stopped), no sensor frame %s, hand frames %s; rendered %s; dice %s; "
      "health %s\n",
      field(s, "kinect2", "frames").c_str(), field(s, "kinect2", "incomplete").c_str(),
      field(s, "kinect2", "packet_errors").c_str(), field(s, "kinect2", "disconnects").c_str(),
      field(s, "kinect2", "reconnects").c_str(), field(s, "kinect2", "open_failures").c_str(),
      field(s, nullptr, "frames").c_str(), seen_frames, field(s, nullptr, "no_sensor_frame").c_str(),
      field(s, nullptr, "hand_frames").c_str(), field(s, "render", "frames").c_str(),
      field(s, "physics", "dice").c_str(), field(s, "health", "state").c_str());
  ASSERT_EQ(field(s, nullptr, "config_source"), "file") << s;
  ASSERT_EQ(field(s, nullptr, "board"), "kiosk");
  ASSERT_NE(field(s, "kinect2", "frames"), "") << "not the Kinect v2: " << s;
  const long long frames = num(s, nullptr, "frames");
  EXPECT_GE(frames, static_cast<long long>(seen_frames));
  EXPECT_EQ(field(s, "kinect2", "serial"), "000123456789");
  EXPECT_EQ(num(s, "kinect2", "width"), 256);
  EXPECT_EQ(num(s, "memory", "width"), 256);  // the frames reserved for the decimated grid
  EXPECT_GE(num(s, "kinect2", "packet_errors"), 1);
  EXPECT_GE(num(s, "kinect2", "incomplete"), 2);
  EXPECT_EQ(num(s, "kinect2", "disconnects"), 1);
  EXPECT_EQ(num(s, "kinect2", "reconnects"), 1);
  EXPECT_EQ(num(s, "kinect2", "stalls"), 0);
  // Frames flowed after the replug (at most 14 before the unplug) and reached the executive.
  EXPECT_GT(num(s, "kinect2", "frames"), 20);
  EXPECT_LT(num(s, nullptr, "no_sensor_frame"), frames - 20);
  // The rest of the kiosk ran: the dice, the renderer, the supervisor with the camera's thread.
  EXPECT_GT(num(s, "physics", "dice"), 0);
  EXPECT_GT(num(s, "render", "frames"), 0);
  EXPECT_EQ(num(s, "health", "fatals"), 0);
  const size_t tof = s.find("\"name\":\"tof_io\"");
  ASSERT_NE(tof, std::string::npos) << s;
  EXPECT_GT(std::atoll(s.c_str() + s.find("\"beats\":", tof) + 8), 0);
}

// A recording of an endless run stopped once the sensor's frames have reached the executive, replayed. The
// recorder never blocks the executive: on a starved machine its ring can fill and drop frames, which the
// replay cannot hold; such a run is retried (at most 3 runs, each printed), the property is checked on one
// without drops.
TEST_F(RunKinect2Kiosk, ItsRecordingReplaysToTheSameResults) {
  KioskDir d;
  ASSERT_TRUE(d.make());
  const std::string rec = std::string(d.dir) + "/run.brec";
  std::string live;
  for (int attempt = 1; attempt <= 3; ++attempt) {
    emutest::Phases ph;
    std::vector<std::string> out;
    // Stored raw (--record-level 0) so that the recorder keeps up under emulation.
    const int rc = emutest::runInPhases(
        {"--config", d.cfg, "--frames", "0", "--no-log", "--no-journal", "--no-physics", "--quiet", "--rt-priority",
         "0", "--no-mlock", "--record", rec, "--record-level", "0", "--state-dir", d.dir},
        out, ph, [&] {
          const uint64_t sent0 = sent();
          unsigned long long f1 = 0;
          uint64_t s1 = 0;
          if (ph.waitFor("the sensor's first frame", [&] { return sent() > sent0; })) {
            f1 = cli::runFramesDone();
            s1 = sent();
          }
          ph.waitFor("20 sensor frames and 20 executive frames more",
                     [&] { return sent() >= s1 + 20 && cli::runFramesDone() >= f1 + 20; });
        });
    ASSERT_EQ(ph.missing, "") << "a phase of the run did not come";
    ASSERT_EQ(rc, 0);
    ASSERT_FALSE(out.empty());
    live = out.back();
    std::printf(
        "[ live     ] run %d: frames %s, kinect2 frames %s, result frames %s, hash %s; recording %s written, %s dropped\n",
        attempt, field(live, nullptr, "frames").c_str(), field(live, "kinect2", "frames").c_str(),
        field(live, nullptr, "result_frames").c_str(), field(live, nullptr, "result_hash").c_str(),
        field(live, "recording", "frames_written").c_str(), field(live, "recording", "frames_dropped").c_str());
    if (field(live, "recording", "frames_dropped") == "0") break;
  }
  ASSERT_NE(field(live, "kinect2", "frames"), "") << live;
  const long long hashed = num(live, nullptr, "result_frames");
  EXPECT_GT(hashed, 0);
  ASSERT_EQ(field(live, "recording", "frames_dropped"), "0")
      << "the recorder dropped frames in 3 runs: the replay cannot hold them";
  EXPECT_EQ(num(live, "recording", "frames_written"), hashed);
  std::vector<std::string> rep;
  ASSERT_EQ(clitest::captureStdout(cli::cmdReplay, {rec, "--no-physics"}, rep), 0);
  ASSERT_FALSE(rep.empty());
  const std::string& sum = rep.back();
  long long boxes = 0;
  for (const std::string& l : rep) boxes += l.find("\"box_display\":") != std::string::npos;
  EXPECT_EQ(num(sum, nullptr, "frames"), hashed);
  EXPECT_EQ(boxes, num(live, nullptr, "hand_frames"));
  EXPECT_EQ(field(sum, nullptr, "result_hash"), field(live, nullptr, "result_hash"));
  d.remove({"run.brec"});
}

}  // namespace
