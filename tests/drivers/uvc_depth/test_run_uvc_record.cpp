// `backreach run --board kiosk` with tof.driver = "uvc" (from a configuration file) against the emulated
// SR305 streaming real frames in real time, with `--record FILE`; then `backreach replay FILE`. The replay
// must give the live run's results: the same frames, and the same hash over every frame's result (states,
// counts, every hand-box float by its bits), which the run prints as `result_hash` (over `result_frames` frames). The tracker is on, so
// the hash also holds the order of the frames. Both commands run in this process (umockdev's ioctl handler
// lives here; cmd_run and cmd_replay are compiled in). Runs only under umockdev's preload library (ctest
// sets LD_PRELOAD); otherwise it SKIPs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "firmware/app/kiosk_app.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/config/last_good.hpp"
#include "firmware/io/depth_image.hpp"
#include "tests/drivers/emulated_run.hpp"
#include "tests/firmware/cli/cli_capture.hpp"
#include "tests/drivers/uvc_depth/sr305_window.hpp"

namespace {

using clitest::captureStdout;
using emutest::field;
using emutest::preloadActive;

// The kiosk's installer-measured geometry (the packaged configuration's nominal values).
constexpr const char* kGeometry =
    "[camera.pose]\nposition_m = [0.0, 0.24, 0.04]\nrotation_deg = [55.0, 0.0, 0.0]\n\n"
    "[display]\nwidth_m = 0.480\nheight_m = 0.288\n\n";

TEST(RunUvcRecord, TheKioskRecordingOfTheUvcCameraReplaysToTheSameResults) {
  if (!preloadActive()) GTEST_SKIP() << "not under umockdev's preload library (run through ctest)";
  // Three 200x200 windows of real SR305 frames (hand and body), streamed in turn as Z16 at 1/8 mm.
  const char* files[] = {"110.pgm", "130.pgm", "150.pgm"};
  uvctest::RealTimeSr305 cam;
  uvctest::Sr305Window w;
  std::string why;
  for (const char* name : files) {
    if (!uvctest::readSr305Window(name, &w, &why)) GTEST_SKIP() << why;
    cam.fake.depth_frames.push_back(w.z16);
  }
  ASSERT_TRUE(cam.start("SR305-R", "1-2", &why)) << why;
  cli::setRunUvcIo(cam.io.get());

  char dir[] = "/tmp/backreach_run_uvc_rec_XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  const std::string cfg = std::string(dir) + "/kiosk.toml", rec = std::string(dir) + "/run.brec";
  {
    FILE* f = std::fopen(cfg.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(f,
                 "[board]\nname = \"kiosk\"\n\n%s"
                 "[camera.intrinsics]\nfx = 476.007\nfy = 476.007\ncx = %.3f\ncy = %.3f\n\n"
                 "[tof]\ndriver = \"uvc\"\n\n"
                 "[tof.uvc]\nvid = 0x8086\npid = 0x0b48\nwidth = 200\nheight = 200\nfps = 30\ndepth_unit_mm = 0.125\n\n"
                 "[pipeline]\namplitude_min = 0\nbackground = false\nrule = \"nearest\"\ntracking = true\n",
                 kGeometry, double(w.k.cx), double(w.k.cy));
    std::fclose(f);
  }
  // Stored raw (--record-level 0), so that the recorder keeps up under emulation too: a frame it drops
  // would be missing from the replay.
  std::vector<std::string> out;
  const int rc = captureStdout(
      cli::cmdRun,
      {"--config", cfg, "--frames", "60", "--no-log", "--no-journal", "--no-physics", "--quiet", "--rt-priority", "0",
       "--no-mlock", "--record", rec, "--record-level", "0", "--uvc-sysfs", cam.emu.sysfsRoot(), "--state-dir", dir},
      out);
  cli::setRunUvcIo(nullptr);
  ASSERT_EQ(rc, 0);
  ASSERT_FALSE(out.empty());
  const std::string& live = out.back();
  std::printf(
      "[ live     ] board %s, frames %s, hand frames %s, frames hashed %s, hash %s; recording %s written, %s dropped; uvc frames %s\n",
      field(live, nullptr, "board").c_str(), field(live, nullptr, "frames").c_str(),
      field(live, nullptr, "hand_frames").c_str(), field(live, nullptr, "result_frames").c_str(),
      field(live, nullptr, "result_hash").c_str(), field(live, "recording", "frames_written").c_str(),
      field(live, "recording", "frames_dropped").c_str(), field(live, "uvc", "frames").c_str());
  ASSERT_EQ(field(live, nullptr, "config_source"), "file") << live;
  ASSERT_EQ(field(live, nullptr, "board"), "kiosk");
  ASSERT_NE(field(live, "uvc", "frames"), "") << "not the UVC camera: " << live;
  const long hashed = std::atol(field(live, nullptr, "result_frames").c_str());
  EXPECT_GT(hashed, 10);
  EXPECT_GT(std::atol(field(live, nullptr, "hand_frames").c_str()), 5);
  ASSERT_EQ(field(live, "recording", "frames_dropped"), "0")
      << "the recorder dropped frames: the replay cannot hold them";
  EXPECT_EQ(std::atol(field(live, "recording", "frames_written").c_str()), hashed);

  std::vector<std::string> rep;
  ASSERT_EQ(captureStdout(cli::cmdReplay, {rec, "--no-physics"}, rep), 0);
  ASSERT_FALSE(rep.empty());
  const std::string& sum = rep.back();
  std::printf("[ replay   ] %s", sum.c_str());
  long boxes = 0;
  for (const std::string& l : rep) boxes += l.find("\"box_display\":") != std::string::npos;
  EXPECT_EQ(std::atol(field(sum, nullptr, "frames").c_str()), hashed);
  EXPECT_EQ(boxes, std::atol(field(live, nullptr, "hand_frames").c_str()));
  EXPECT_EQ(field(sum, nullptr, "result_hash"), field(live, nullptr, "result_hash"));

  unlink(rec.c_str());
  unlink(cfg.c_str());
  const std::string lg = std::string(dir) + "/" + fw::config::kLastGoodName;
  unlink(lg.c_str());
  rmdir(dir);
}

// Memory follows the mode: the kiosk on a 640x480 and on a 1280x720 (the ceiling) UVC camera reserves its
// frames for that mode and sizes its black box for it within the memory cap (app::planBlackBox); the run
// reports the resident memory it then has (the figures in the README).
TEST(RunUvcRecord, TheKioskReservesItsMemoryForTheCamerasMode) {
  if (!preloadActive()) GTEST_SKIP() << "not under umockdev's preload library (run through ctest)";
  const std::string path = std::string(BACKREACH_DATA_DIR) + "/sr305-hands/20210326-230536/110.pgm";
  fw::io::Image16 img;
  fw::ErrorText err;
  if (fw::io::readDepthImage(path.c_str(), &img, &err) != fw::Status::Ok)
    GTEST_SKIP() << "no " << path << ": " << err.text;
  ASSERT_EQ(img.width, 640u);
  ASSERT_EQ(img.height, 480u);
  struct Mode {
    uint32_t w, h;
  };
  for (const Mode m : {
           Mode{640,  480},
           Mode{1280, 720}
  }) {
    // The 640x480 frame in the top-left corner of the mode's image.
    std::vector<uint16_t> z(size_t{m.w} * m.h, 0);
    for (uint32_t v = 0; v < 480; ++v)
      for (uint32_t u = 0; u < 640; ++u)
        z[size_t{v} * m.w + u] = static_cast<uint16_t>(img.pixels[size_t{v} * 640 + u] * 8);
    uvctest::RealTimeSr305 cam;
    cam.fake.node[0].modes.push_back({V4L2_PIX_FMT_Z16, 1280, 720, {30}});
    cam.fake.node[1].modes.push_back({V4L2_PIX_FMT_GREY, 1280, 720, {30}});
    cam.fake.depth_frames = {z};
    std::string why;
    ASSERT_TRUE(cam.start("SR305-M", "1-3", &why)) << why;
    cli::setRunUvcIo(cam.io.get());
    char dir[] = "/tmp/backreach_run_uvc_mem_XXXXXX";
    ASSERT_NE(mkdtemp(dir), nullptr);
    const std::string cfg = std::string(dir) + "/kiosk.toml", bb = std::string(dir) + "/bb";
    FILE* f = std::fopen(cfg.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(
        f,
        "[board]\nname = \"kiosk\"\n\n%s[camera.intrinsics]\nfx = 476.007\nfy = 476.007\ncx = 313.683\ncy = 242.755\n\n"
        "[tof]\ndriver = \"uvc\"\n\n[tof.uvc]\nwidth = %u\nheight = %u\nfps = 30\ndepth_unit_mm = 0.125\n\n"
        "[pipeline]\namplitude_min = 0\n",
        kGeometry, m.w, m.h);
    std::fclose(f);
    std::vector<std::string> out;
    const int rc = captureStdout(
        cli::cmdRun,
        {"--config", cfg, "--frames", "8", "--no-log", "--no-journal", "--no-physics", "--quiet", "--rt-priority", "0",
         "--no-mlock", "--blackbox", bb, "--uvc-sysfs", cam.emu.sysfsRoot(), "--state-dir", dir},
        out);
    cli::setRunUvcIo(nullptr);
    ASSERT_EQ(rc, 0);
    ASSERT_FALSE(out.empty());
    const std::string& live = out.back();
    std::printf(
        "[ memory   ] %ux%u: VmRSS %s kB, VmHWM %s kB at the end of the run; black box %s s, history %s + prefix %s bytes%s\n",
        m.w, m.h, field(live, "memory", "vm_rss_kb").c_str(), field(live, "memory", "vm_hwm_kb").c_str(),
        field(live, "black_box", "seconds").c_str(), field(live, "black_box", "history_bytes").c_str(),
        field(live, "black_box", "prefix_bytes").c_str(),
        field(live, "black_box", "capped") == "true" ? " (cut to the cap)" : "");
    ASSERT_EQ(field(live, nullptr, "config_source"), "file") << live;
    EXPECT_EQ(field(live, "memory", "width"), std::to_string(m.w));
    EXPECT_EQ(field(live, "memory", "height"), std::to_string(m.h));
    const app::BlackBoxPlan want =
        app::planBlackBox(fw::rec::BlackBoxConfig{}, m.w * m.h, cfg::kFramePeriodNs, app::kDefaultBlackBoxMemoryBytes,
                          /*depth_counts=*/true);  // the UVC camera records its Z16 counts
    EXPECT_EQ(field(live, "black_box", "history_bytes"), std::to_string(want.history_bytes));
    EXPECT_EQ(field(live, "black_box", "prefix_bytes"), std::to_string(want.prefix_bytes));
    EXPECT_GT(std::atoll(field(live, "uvc", "frames").c_str()), 0) << live;
    EXPECT_GT(std::atoll(field(live, "memory", "vm_hwm_kb").c_str()), 0);
    unlink(cfg.c_str());
    const std::string lg = std::string(dir) + "/" + fw::config::kLastGoodName;
    unlink(lg.c_str());
    for (int i = 0; i < 16; ++i) {  // dumps written on deadline misses (under emulation), at most max_dumps
      char name[32];
      std::snprintf(name, sizeof name, "/blackbox-%03d.brec", i);
      unlink((bb + name).c_str());
    }
    rmdir(bb.c_str());
    rmdir(dir);
  }
}

}  // namespace
