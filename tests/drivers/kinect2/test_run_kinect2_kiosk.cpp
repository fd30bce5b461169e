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
#include <cstring>
#include <string>
#include <vector>

#include "firmware/cli/commands.hpp"
#include "firmware/config/last_good.hpp"
#include "tests/drivers/emulated_run.hpp"
#include "tests/drivers/kinect2/kinect2_emulator.hpp"
#include "tests/drivers/kinect2/kinect2_kiosk_scene.hpp"

namespace {

using emutest::field;
using emutest::num;
using emutest::preloadActive;
using emutest::sleepMs;

#if defined(__aarch64__)
constexpr bool kArm64 = true;
#else
constexpr bool kArm64 = false;
#endif

// The background the kiosk configuration below learns (executive frames of a new sensor frame) and the
// sensor frames of the empty room the emulator sends at the start of each test and each budget run: a lead
// long enough for it with frames to spare (the full grid's decoder skips a frame now and then on the loaded
// host, under qemu the decimated one takes about one in four).
constexpr int kBackgroundFrames = 5;
constexpr uint32_t kLeadFrames = kArm64 ? 80 : 30;

// The simulated kiosk's scene as the Kinect mounted above the simulated camera sees it
// (kinect2_kiosk_scene.hpp): the empty room (script frame 0: the hand rests out of view), then the hand and
// arm at frames of the script's sweep (in view and moving). Under qemu (arm64) two frames of the sweep are
// rendered instead of four: the forward model is the dear part there.
emu::Kinect2EmulatorConfig kioskEmulatorConfig() {
  emu::Kinect2EmulatorConfig c;
  c.lead_frames = kLeadFrames;
  const kinect2::DepthParams cam = kinect2_test::typicalParams();
  const uint32_t host_frames[] = {0, 150, 190, 230, 270}, arm64_frames[] = {0, 170, 250};
  for (uint32_t f : kArm64 ? std::vector<uint32_t>(arm64_frames, arm64_frames + 3)
                           : std::vector<uint32_t>(host_frames, host_frames + 5)) {
    uint32_t hand = 0;
    c.scenes.push_back(kinect2_test::makeKioskScene(cam, f, kinect2_test::kKioskLiftM, &hand));
    std::printf("[ scene    ] simulated frame %u: %u Kinect pixels show the hand or the arm\n", f, hand);
  }
  return c;
}

emu::Kinect2Emulator* emulator() {
  static emu::Kinect2Emulator e{kioskEmulatorConfig()};
  return &e;
}
uint64_t sent() { return emulator()->stats().frames_sent; }

// A kiosk configuration for the emulated sensor (its serial; decimated grid) in a fresh directory.
struct KioskDir {
  char dir[64] = "/tmp/backreach_run_kinect2_XXXXXX";
  std::string cfg;
  bool make(bool decimate = true) {
    if (mkdtemp(dir) == nullptr) return false;
    cfg = std::string(dir) + "/kiosk.toml";
    FILE* f = std::fopen(cfg.c_str(), "w");
    if (!f) return false;
    const hal::Vec3 kinect_at = kinect2_test::kioskKinectPosition();
    std::fprintf(f,
                 "[board]\nname = \"kiosk\"\n\n"
                 "[camera]\nserial = \"000123456789\"\n\n"
                 "[camera.pose]\nposition_m = [%.3f, %.3f, %.3f]\nrotation_deg = [55.0, 0.0, 0.0]\n\n"
                 "[display]\nwidth_m = 0.480\nheight_m = 0.288\n\n"
                 "[pipeline]\nbackground_frames = %d\n\n"
                 "[tof]\ndriver = \"kinect2\"\n\n[tof.kinect2]\ndecimate = %s\n",
                 kinect_at.x, kinect_at.y, kinect_at.z, kBackgroundFrames, decimate ? "true" : "false");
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
    emulator()->restartLead();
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
            // And the hand tracked in 10 frames (after the lead of the empty room, which the reconnect does
            // not restart).
            if (ph.waitFor("40 frames after the reconnect, 80 executive frames, 10 frames with the hand", [&] {
                  return sent() >= sent_then + 40 && cli::runFramesDone() >= frames_then + 80 &&
                         cli::runHandFrames() >= 10;
                }))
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
  // The detection tracked the hand on the sensor's frames (the run was stopped after 10 of them at least).
  EXPECT_GE(num(s, nullptr, "hand_frames"), 10) << s;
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
          uint64_t s1 = 0;
          if (ph.waitFor("the sensor's first frame", [&] { return sent() > sent0; })) s1 = sent();
          // The lead of the empty room (the background), then 20 sensor frames and 10 frames with the hand as the
          // run counts them (under qemu the decoder takes only some of the sensor's frames).
          ph.waitFor("the lead, 20 sensor frames and 10 executive frames with the hand",
                     [&] { return sent() >= s1 + kLeadFrames + 20 && cli::runHandFrames() >= 10; });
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
  // Every frame with a hand in the run is a box in the replay, and there are such frames (the run was stopped
  // after 10 of them).
  EXPECT_GE(num(live, nullptr, "hand_frames"), 10) << live;
  EXPECT_EQ(boxes, num(live, nullptr, "hand_frames"));
  EXPECT_EQ(field(sum, nullptr, "result_hash"), field(live, nullptr, "result_hash"));
  d.remove({"run.brec"});
}

// One stage row of a run's JSON summary.
struct StageTime {
  std::string name;
  double median_us = -1, p99_us = -1;
};
// The "stages" array of a summary, in the executive's order.
std::vector<StageTime> stageTimes(const std::string& s) {
  std::vector<StageTime> v;
  size_t at = s.find("\"stages\":[");
  if (at == std::string::npos) return v;
  const size_t end = s.find(']', at);
  for (at = s.find('{', at); at != std::string::npos && at < end; at = s.find('{', at + 1)) {
    const std::string row = s.substr(at, s.find('}', at) + 1 - at);
    StageTime t;
    t.name = field(row, nullptr, "name");
    t.median_us = std::atof(field(row, nullptr, "median_us").c_str());
    t.p99_us = std::atof(field(row, nullptr, "p99_us").c_str());
    v.push_back(t);
  }
  return v;
}

// The executive's stage times with the sensor's decode thread running (decimated and full grid) beside the
// simulated camera's run (`--board sim`), and the decoder's CPU time per frame against the camera's 33 ms
// period, with the hand in view: the detection's stages run on the hand's frames. On the host each Kinect v2
// run records, and `replay --paced` of its recording gives the same detection's stage times on the same
// frames without the decode thread beside it (printed beside the run's). Figures only (printed for
// the README): no time is asserted. What is asserted: each run ran its
// frames, the Kinect v2 runs decoded frames that reached the executive (the decimated grid's tracked the
// hand, on the host) and counted the decode thread's CPU time, all runs have the same stages, and a replay's result hash is its run's
// when the recorder dropped nothing. KINECT2_BUDGET_FRAMES sets the executive
// frames of each Kinect v2 run (default 40); the simulated camera's run is 60 frames longer, as its script's
// hand comes into view about frame 85 (the sensor's after its lead, about frame 22). The arm64 build runs
// here under qemu, where the figures mean nothing and time is dear: there only the decimated grid runs, 20
// frames by default, without the simulated camera's run, nothing rendered, and no hand asserted (said so).
TEST_F(RunKinect2Kiosk, ExecutiveStageTimesWithTheDecodeThreadBesideTheSimulatedCamera) {
  const char* env = std::getenv("KINECT2_BUDGET_FRAMES");
  const long long n = env && std::atoll(env) > 0 ? std::atoll(env) : (kArm64 ? 20 : 40);
  struct Run {
    const char* label;
    long long frames;
    std::string summary;
    std::string replay;  // the Kinect v2 runs on the host: `replay --paced` of the run's recording
  };
  std::vector<Run> runs;
  if (!kArm64) runs.push_back({"sim", n + 60, "", ""});
  runs.push_back({"kinect2 decimated", n, "", ""});
  if (!kArm64) runs.push_back({"kinect2 full", n, "", ""});
  if (kArm64)
    std::printf(
        "[ budget   ] sim and kinect2 full: skipped on arm64 (under qemu; the host runs them); hand frames not "
        "asserted; the rows' \"sim\" column is the run itself\n");
  for (Run& r : runs) {
    KioskDir d;
    ASSERT_TRUE(d.make(std::strcmp(r.label, "kinect2 full") != 0));
    emulator()->restartLead();  // each run learns its background
    std::vector<std::string> args = {"--frames",    std::to_string(r.frames),
                                     "--no-log",    "--no-journal",
                                     "--quiet",     "--rt-priority",
                                     "0",           "--no-mlock",
                                     "--display",   kArm64 ? "none" : "headless",
                                     "--state-dir", d.dir};
    const bool replayed = !kArm64 && std::strcmp(r.label, "sim") != 0;
    const std::string rec = std::string(d.dir) + "/run.brec";
    if (std::strcmp(r.label, "sim") == 0) {
      args.insert(args.begin(), {"--board", "sim"});
    } else {
      args.insert(args.begin(), {"--config", d.cfg});
    }
    if (replayed) args.insert(args.end(), {"--record", rec, "--record-level", "0"});
    std::vector<std::string> out;
    const int rc = clitest::captureStdout(cli::cmdRun, args, out);
    std::vector<std::string> rep;
    // The same detection and dice on the same sensor frames at the recorded pace, without the camera's
    // decode and I/O threads beside them.
    const int rrc = replayed ? clitest::captureStdout(cli::cmdReplay, {rec, "--paced", "--quiet"}, rep) : 0;
    d.remove({"run.brec"});
    ASSERT_EQ(rc, 0) << r.label;
    ASSERT_FALSE(out.empty()) << r.label;
    r.summary = out.back();
    ASSERT_EQ(num(r.summary, nullptr, "frames"), r.frames) << r.label << ": " << r.summary;
    if (replayed) {
      ASSERT_EQ(rrc, 0) << r.label;
      ASSERT_FALSE(rep.empty()) << r.label;
      r.replay = rep.back();
      // The same frames' results, unless the recorder (which never blocks the executive) dropped some.
      if (field(r.summary, "recording", "frames_dropped") == "0") {
        EXPECT_EQ(field(r.replay, nullptr, "result_hash"), field(r.summary, nullptr, "result_hash")) << r.label;
      }
    }
  }
  const std::string& sim = runs[0].summary;  // on arm64 the decimated run: its stages are the base
  const std::vector<StageTime> base = stageTimes(sim);
  ASSERT_FALSE(base.empty()) << sim;
  if (!kArm64) {
    EXPECT_EQ(field(sim, "kinect2", "frames"), "") << "the sim board ran the Kinect v2";
  }
  for (size_t i = kArm64 ? 0 : 1; i < runs.size(); ++i) {
    const std::string& s = runs[i].summary;
    const bool full = std::strcmp(runs[i].label, "kinect2 full") == 0;
    const long long decoded = num(s, "kinect2", "frames");
    ASSERT_GT(decoded, 0) << runs[i].label << ": " << s;
    EXPECT_EQ(num(s, "kinect2", "width"), full ? 512 : 256);
    EXPECT_LT(num(s, nullptr, "no_sensor_frame"), n) << "no sensor frame reached the executive";
    if (!kArm64 && !full) {  // the full grid's decoder may fall behind on a loaded host: its lead may hold them all
      EXPECT_GT(num(s, nullptr, "hand_frames"), 0) << runs[i].label << ": the hand was not tracked";
    }
    const long long cpu_us = num(s, "kinect2", "decode_cpu_us");
    EXPECT_GT(cpu_us, 0) << "the decode thread's CPU time was not counted";
    const std::vector<StageTime> st = stageTimes(s);
    ASSERT_EQ(st.size(), base.size()) << s;
    std::printf(
        "[ budget   ] %s: %lld frames decoded (%s skipped, %s ring full), decoder CPU %.2f ms per frame (camera "
        "period 33 ms); executive: deadline misses %s (sim %s), frames without a new sensor frame %s (sim %s), "
        "hand frames %s (sim %s); frame median %s us p99 %s us (sim %s / %s)\n",
        runs[i].label, decoded, field(s, "kinect2", "decode_skipped").c_str(), field(s, "kinect2", "ring_full").c_str(),
        cpu_us / 1e3 / static_cast<double>(decoded), field(s, nullptr, "misses").c_str(),
        field(sim, nullptr, "misses").c_str(), field(s, nullptr, "no_sensor_frame").c_str(),
        field(sim, nullptr, "no_sensor_frame").c_str(), field(s, nullptr, "hand_frames").c_str(),
        field(sim, nullptr, "hand_frames").c_str(), field(s, "frame_time", "median_us").c_str(),
        field(s, "frame_time", "p99_us").c_str(), field(sim, "frame_time", "median_us").c_str(),
        field(sim, "frame_time", "p99_us").c_str());
    // The replay's stage times (its "time_us" table: the frames past the background's learning).
    const size_t times_at = runs[i].replay.find("\"time_us\":");
    const std::string rt = times_at == std::string::npos ? std::string() : runs[i].replay.substr(times_at);
    if (!runs[i].replay.empty())
      std::printf(
          "[ budget   ]   replay --paced of its recording (%s frames dropped by the recorder): %s frames (%s "
          "with a hand), wall %s s\n",
          field(s, "recording", "frames_dropped").c_str(), field(runs[i].replay, nullptr, "frames").c_str(),
          field(runs[i].replay, nullptr, "frames_with_hand").c_str(), field(runs[i].replay, nullptr, "wall_s").c_str());
    for (size_t k = 0; k < st.size(); ++k) {
      EXPECT_EQ(st[k].name, base[k].name);
      const std::string rmed = field(rt, st[k].name.c_str(), "median"), rp99 = field(rt, st[k].name.c_str(), "p99");
      std::printf("[ budget   ]   %-16s median %8.0f us p99 %8.0f us   (sim: %8.0f / %8.0f; replay: %8.0f / %8.0f)\n",
                  st[k].name.c_str(), st[k].median_us, st[k].p99_us, base[k].median_us, base[k].p99_us,
                  rmed.empty() ? -1.0 : std::atof(rmed.c_str()), rp99.empty() ? -1.0 : std::atof(rp99.c_str()));
    }
  }
}

}  // namespace
