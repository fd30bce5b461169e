// The configuration file (firmware/config): the shipped files load, every error class names its key and
// line, all errors are collected, a failed load changes nothing, writeConfig round-trips, and the pose
// convention reproduces the kiosk's default poses.
#include <gtest/gtest.h>

#include <dirent.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>
#include <utility>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "firmware/config/config_file.hpp"
#include "firmware/config/kiosk_defaults.hpp"
#include "firmware/config/last_good.hpp"
#include "firmware/config/schema.hpp"
#include "firmware/config/toml_syntax.hpp"

namespace {

using fw::ErrorText;
using fw::Status;
using fw::config::BoardSettings;
using fw::config::LoadedConfig;
using fw::config::PoseSpec;

const std::string kDist = std::string(BACKREACH_SOURCE_DIR) + "/firmware/dist/";

struct Outcome {
  Status status = Status::Ok;
  uint32_t n = 0;
  fw::ErrorText errors[32]{};
  std::string all;  // every error, one a line
  bool has(const char* s) const { return all.find(s) != std::string::npos; }
  //! An error that contains every one of the given strings.
  bool hasError(std::initializer_list<const char*> parts) const {
    for (uint32_t i = 0; i < n; ++i) {
      bool ok = true;
      for (const char* p : parts) ok = ok && std::strstr(errors[i].text, p) != nullptr;
      if (ok) return true;
    }
    return false;
  }
};

std::unique_ptr<Outcome> parse(const char* text, LoadedConfig& c, uint32_t max_errors = 32) {
  auto o = std::make_unique<Outcome>();
  o->status = fw::config::parseConfig(text, "cfg.toml", c, o->errors, max_errors, &o->n);
  for (uint32_t i = 0; i < o->n; ++i) o->all += std::string(o->errors[i].text) + "\n";
  return o;
}
std::unique_ptr<Outcome> parse(const char* text) {
  auto c = std::make_unique<LoadedConfig>();
  return parse(text, *c);
}
std::unique_ptr<Outcome> load(const std::string& path, LoadedConfig& c) {
  auto o = std::make_unique<Outcome>();
  o->status = fw::config::loadConfig(path.c_str(), c, o->errors, 32, &o->n);
  for (uint32_t i = 0; i < o->n; ++i) o->all += std::string(o->errors[i].text) + "\n";
  return o;
}

std::string written(const LoadedConfig& c) {
  char* buf = nullptr;
  size_t len = 0;
  FILE* f = open_memstream(&buf, &len);
  fw::config::writeConfig(c, f);
  std::fclose(f);
  std::string s(buf, len);
  std::free(buf);
  return s;
}

void expectPoseNear(const hal::Pose& a, const hal::Pose& b, float tol = 1e-5f) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(a.r[i][j], b.r[i][j], tol) << "r[" << i << "][" << j << "]";
  EXPECT_NEAR(a.t.x, b.t.x, tol);
  EXPECT_NEAR(a.t.y, b.t.y, tol);
  EXPECT_NEAR(a.t.z, b.t.z, tol);
}
void expectVecNear(hal::Vec3 a, hal::Vec3 b, float tol = 1e-6f) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

// ---- The shipped files ------------------------------------------------------------------------------------

TEST(ConfigFiles, ShippedKioskFileLoadsWithTheSimulatedKiosksCalibration) {
  auto c = std::make_unique<LoadedConfig>();
  auto o = load(kDist + "backreach.toml", *c);
  ASSERT_EQ(o->status, Status::Ok) << o->all;
  EXPECT_EQ(o->n, 0u);
  EXPECT_STREQ(c->board_name, "kiosk");
  EXPECT_STREQ(c->tof_driver, "usb");
  EXPECT_EQ(c->frames, 0u);
  EXPECT_TRUE(c->paced);
  EXPECT_STREQ(c->deadline_log, "/var/lib/backreach/deadline.log");
  EXPECT_STREQ(c->blackbox_dir, "/var/lib/backreach/blackbox");
  EXPECT_STREQ(c->watchdog_device, "/dev/watchdog");
  EXPECT_STREQ(c->webcam_device, "/dev/video0");
  EXPECT_EQ(c->board.display, BoardSettings::Display::Kms);
  EXPECT_STREQ(c->drm_device, "/dev/dri/card0");
  EXPECT_STREQ(c->gpio_chip, "");
  EXPECT_STREQ(c->video_path, "");
  EXPECT_FLOAT_EQ(c->board.display_width_m, cfg::kDefaultDisplayWidthM);
  EXPECT_FLOAT_EQ(c->board.display_height_m, cfg::kDefaultDisplayHeightM);
  expectPoseNear(c->board.tof_to_display, cfg::defaultCameraToDisplay());
  expectPoseNear(c->board.webcam.cam_to_display, cfg::defaultWebcamToDisplay());
}

TEST(ConfigFiles, SimExampleLoads) {
  auto c = std::make_unique<LoadedConfig>();
  auto o = load(kDist + "sim.toml", *c);
  ASSERT_EQ(o->status, Status::Ok) << o->all;
  EXPECT_STREQ(c->board_name, "sim");
  EXPECT_FALSE(c->paced);
  EXPECT_EQ(c->board.display, BoardSettings::Display::Headless);
  EXPECT_EQ(c->board.render.anaglyph, BoardSettings::Render::Anaglyph::Dubois);
  EXPECT_STREQ(c->watchdog_device, "");
  expectPoseNear(c->board.tof_to_display, cfg::defaultCameraToDisplay());  // sim defaults
}

TEST(ConfigFiles, EmptyTextAndEmptyFileGiveTheDefaults) {
  auto c = std::make_unique<LoadedConfig>();
  const std::string before = written(*c);
  auto o = parse("", *c);
  EXPECT_EQ(o->status, Status::Ok) << o->all;
  EXPECT_EQ(written(*c), before);
  char path[] = "/tmp/backreach-config-XXXXXX";
  const int fd = mkstemp(path);
  ASSERT_GE(fd, 0);
  close(fd);
  auto o2 = load(path, *c);
  std::remove(path);
  EXPECT_EQ(o2->status, Status::Ok) << o2->all;
  EXPECT_EQ(written(*c), before);
  // Comments and blank lines only.
  EXPECT_EQ(parse("# nothing here\n\n   # still nothing\n", *c)->status, Status::Ok);
}

// The board's defaults field by field: tests/firmware/boards/test_config_binding.cpp (the boards' side).
TEST(ConfigFiles, DefaultsAreRunsDefaults) {
  LoadedConfig c;
  EXPECT_STREQ(c.board_name, "sim");
  EXPECT_EQ(c.frames, 444u);
  EXPECT_TRUE(c.paced);
  EXPECT_STREQ(c.deadline_log, "backreach-deadline.log");
  EXPECT_STREQ(c.webcam_device, "");
  EXPECT_EQ(c.board.pipeline.amplitude_min, fw::config::kSimAmplitudeThreshold);
  EXPECT_NE(BoardSettings{}.pipeline.amplitude_min, fw::config::kSimAmplitudeThreshold) << "only run's default differs";
  EXPECT_EQ(c.board.executive_fatal_ms, 1000u);
  EXPECT_EQ(c.board.min_fatal_ms, 0u);
  EXPECT_EQ(c.board.start_timeout_ns, 120'000'000'000);
  expectPoseNear(c.board.tof_to_display, cfg::defaultCameraToDisplay(), 0);
}

// ---- Poses ------------------------------------------------------------------------------------------------

TEST(ConfigPose, DefaultPosesConvertBackAndForth) {
  const hal::Pose tof = cfg::defaultCameraToDisplay();
  const PoseSpec ts = fw::config::specFromPose(tof);
  EXPECT_NEAR(ts.rotation_deg[0], 55.0f, 1e-4f);
  EXPECT_NEAR(ts.rotation_deg[1], 0.0f, 1e-4f);
  EXPECT_NEAR(ts.rotation_deg[2], 0.0f, 1e-4f);
  EXPECT_NEAR(ts.position_m[1], 0.24f, 1e-7f);
  EXPECT_NEAR(ts.position_m[2], 0.04f, 1e-7f);
  expectPoseNear(fw::config::poseFromSpec(ts), tof);
  expectPoseNear(fw::config::poseFromSpec({
                     {0.0f,  0.24f, 0.04f},
                     {55.0f, 0.0f,  0.0f }
  }),
                 tof);

  const hal::Pose web = cfg::defaultWebcamToDisplay();
  const PoseSpec ws = fw::config::specFromPose(web);
  EXPECT_NEAR(ws.rotation_deg[0], 0.0f, 1e-4f);
  EXPECT_NEAR(std::fabs(ws.rotation_deg[1]), 180.0f, 1e-4f);
  EXPECT_NEAR(ws.rotation_deg[2], 0.0f, 1e-4f);
  expectPoseNear(fw::config::poseFromSpec(ws), web);
  expectPoseNear(fw::config::poseFromSpec({
                     {0.0f, 0.20f,  0.0f},
                     {0.0f, 180.0f, 0.0f}
  }),
                 web);
}

TEST(ConfigPose, NinetyDegreeExamplesFollowTheDocumentedConvention) {
  using fw::config::poseFromSpec;
  const hal::Vec3 optical{0, 0, 1}, image_down{0, 1, 0}, image_right{1, 0, 0};
  // Zero angles: upright, looking into the space behind the display; image down = display down.
  const hal::Pose z = poseFromSpec({
      {0, 0, 0},
      {0, 0, 0}
  });
  expectVecNear(z.rotate(optical), {0, 0, 1});
  expectVecNear(z.rotate(image_down), {0, -1, 0});
  expectVecNear(z.rotate(image_right), {1, 0, 0});
  // rx = 90: looking straight down; the image's top points away from the viewer.
  const hal::Pose rx = poseFromSpec({
      {0,  0, 0},
      {90, 0, 0}
  });
  expectVecNear(rx.rotate(optical), {0, -1, 0});
  expectVecNear(rx.rotate(image_down), {0, 0, -1});
  // ry = 90: looking to the right (+x).
  expectVecNear(poseFromSpec({
                                 {0, 0,  0},
                                 {0, 90, 0}
  })
                    .rotate(optical),
                {1, 0, 0});
  // rz = 90: the image's right points up.
  expectVecNear(poseFromSpec({
                                 {0, 0, 0 },
                                 {0, 0, 90}
  })
                    .rotate(image_right),
                {0, 1, 0});
  // Order: Rz * Ry * Rx (x first). rx = 90 then rz = 90 turns the downward axis to +x; the other order
  // would leave it pointing down.
  expectVecNear(poseFromSpec({
                                 {0,  0, 0 },
                                 {90, 0, 90}
  })
                    .rotate(optical),
                {1, 0, 0});
  // p_display = R p_camera + t.
  const hal::Pose t = poseFromSpec({
      {0.1f, 0.2f, 0.3f},
      {90,   0,    0   }
  });
  expectVecNear(t.apply({0, 0, 1}), {0.1f, -0.8f, 0.3f});
  // Every pose from the file is a reflection (camera frames are right-handed, display coordinates not).
  const hal::Pose g = poseFromSpec({
      {0,  0,   0 },
      {12, -34, 56}
  });
  const float det = g.r[0][0] * (g.r[1][1] * g.r[2][2] - g.r[1][2] * g.r[2][1]) -
                    g.r[0][1] * (g.r[1][0] * g.r[2][2] - g.r[1][2] * g.r[2][0]) +
                    g.r[0][2] * (g.r[1][0] * g.r[2][1] - g.r[1][1] * g.r[2][0]);
  EXPECT_NEAR(det, -1.0f, 1e-5f);
}

TEST(ConfigPose, SpecFromPoseInvertsPoseFromSpecEverywhere) {
  for (float rx = -170; rx <= 180; rx += 37)
    for (float ry = -89; ry <= 89; ry += 22)
      for (float rz = -175; rz <= 180; rz += 41) {
        const hal::Pose p = fw::config::poseFromSpec({
            {0.1f, -0.2f, 0.3f},
            {rx,   ry,    rz  }
        });
        expectPoseNear(fw::config::poseFromSpec(fw::config::specFromPose(p)), p);
      }
  // Gimbal lock (ry = +-90) still reproduces the matrix.
  for (float ry : {90.0f, -90.0f}) {
    const hal::Pose p = fw::config::poseFromSpec({
        {0,  0,  0 },
        {30, ry, 20}
    });
    expectPoseNear(fw::config::poseFromSpec(fw::config::specFromPose(p)), p);
  }
}

// ---- Errors -----------------------------------------------------------------------------------------------

TEST(ConfigErrors, SyntaxErrorHasToml_sPositionAndMessage) {
  auto o = parse("[board]\nframes = \n");
  EXPECT_EQ(o->status, Status::BadData);
  ASSERT_EQ(o->n, 1u);
  EXPECT_TRUE(o->hasError({"cfg.toml:2:", "syntax error"})) << o->all;
  auto o2 = parse("[board\n");
  EXPECT_EQ(o2->status, Status::BadData);
  EXPECT_TRUE(o2->hasError({"cfg.toml:1:", "syntax error"})) << o2->all;
}

TEST(ConfigErrors, UnknownTablesAndKeysWithDidYouMean) {
  auto o = parse("[pipline]\nk = 3\n[display]\nwidht_m = 0.5\n[camera.pse]\nx = 1\n[board]\nspeed = 3\n");
  EXPECT_EQ(o->status, Status::InvalidArg);
  EXPECT_EQ(o->n, 4u) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:1:", "unknown table [pipline]", "did you mean [pipeline]"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:4:1:", "unknown key 'widht_m' in [display]", "did you mean 'width_m'"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:5:", "[camera.pse]", "did you mean [camera.pose]"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:8:", "unknown key 'speed' in [board]"})) << o->all;
  // A key outside any table, or in the wrong table.
  auto o2 = parse("frames = 3\n[display]\nrt_priority = 5\n");
  EXPECT_TRUE(o2->hasError({"cfg.toml:1:", "'frames'", "[board]"})) << o2->all;
  EXPECT_TRUE(o2->hasError({"cfg.toml:3:", "'rt_priority'", "it belongs in [executive]"})) << o2->all;
  // A section that is not a table.
  auto o3 = parse("board = 3\n");
  EXPECT_TRUE(o3->hasError({"cfg.toml:1:", "board", "must be a table"})) << o3->all;
}

TEST(ConfigErrors, WrongTypesAndLengths) {
  auto o = parse(
      "[pipeline]\n"
      "k = \"thirty\"\n"  // 2
      "[camera.pose]\n"
      "position_m = [0, 1]\n"           // 4
      "rotation_deg = [0, \"x\", 0]\n"  // 5
      "[board]\n"
      "paced = 1\n"  // 7
      "[camera]\n"
      "serial = \"0123456789012345678901234\"\n"  // 9: longer than the module's 20
      "[display]\n"
      "output = \"kmss\"\n"     // 11
      "width_m = \"wide\"\n");  // 12
  EXPECT_EQ(o->status, Status::InvalidArg);
  EXPECT_EQ(o->n, 7u) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:2:", "pipeline.k", "expected an integer, got a string"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:4:", "camera.pose.position_m", "got 2 elements"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:5:", "camera.pose.rotation_deg", "element 2 is a string"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:7:", "board.paced", "true or false"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:9:", "camera.serial", "at most 20"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:11:", "display.output", "did you mean \"kms\""})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:12:", "display.width_m", "expected a number"})) << o->all;
}

TEST(ConfigErrors, OutOfRangeValuesGiveTheRange) {
  auto o = parse(
      "[display]\nwidth_m = 5.0\n"          // 2
      "[board]\nframes = -1\n"              // 4
      "[executive]\nrt_priority = 120\n"    // 6
      "[pipeline]\nmax_range_m = 0.01\n"    // 8
      "[health]\nwatchdog_timeout_s = 0\n"  // 10
      "executive_fatal_ms = 50\n");         // 11
  EXPECT_EQ(o->status, Status::InvalidArg);
  EXPECT_EQ(o->n, 6u) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:2:", "display.width_m", "0.05..3 m"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:4:", "board.frames", "0..100000000"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:6:", "executive.rt_priority", "0..99"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:8:", "pipeline.max_range_m", "0.1..10"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:10:", "health.watchdog_timeout_s", "1..600"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:11:", "health.executive_fatal_ms", "100..60000"})) << o->all;
}

TEST(ConfigErrors, PipelineCrossChecksComeFromRtValidate) {
  auto o = parse("[pipeline]\nk = 10\nk0 = 10\n");
  EXPECT_EQ(o->status, Status::InvalidArg);
  EXPECT_TRUE(o->hasError({"cfg.toml:1:", "pipeline: k0"})) << o->all;
}

TEST(ConfigErrors, KioskNeedsItsCalibration) {
  auto o = parse("[board]\nname = \"kiosk\"\n");
  EXPECT_EQ(o->status, Status::InvalidArg);
  EXPECT_EQ(o->n, 4u) << o->all;
  for (const char* k : {"camera.pose.position_m", "camera.pose.rotation_deg", "display.width_m", "display.height_m"})
    EXPECT_TRUE(o->hasError({"cfg.toml:2:", "missing calibration", k})) << k << "\n" << o->all;
  // With a webcam the webcam's pose too; the position points at the table that lacks it.
  auto o2 = parse(
      "[board]\nname = \"kiosk\"\n"
      "[camera.pose]\nposition_m = [0, 0.24, 0.04]\nrotation_deg = [55, 0, 0]\n"
      "[display]\nwidth_m = 0.48\nheight_m = 0.288\n"
      "[webcam]\ndevice = \"/dev/video0\"\n"
      "[webcam.pose]\nposition_m = [0, 0.2, 0]\n");  // 11: rotation_deg missing
  EXPECT_EQ(o2->status, Status::InvalidArg);
  EXPECT_EQ(o2->n, 1u) << o2->all;
  EXPECT_TRUE(o2->hasError({"cfg.toml:11:", "missing calibration", "webcam.pose.rotation_deg"})) << o2->all;
  // Without a webcam the kiosk needs no webcam pose; the sim board needs nothing.
  auto o3 = parse(
      "[board]\nname = \"kiosk\"\n"
      "[camera.pose]\nposition_m = [0, 0.24, 0.04]\nrotation_deg = [55, 0, 0]\n"
      "[display]\nwidth_m = 0.48\nheight_m = 0.288\n");
  EXPECT_EQ(o3->status, Status::Ok) << o3->all;
  EXPECT_EQ(parse("[board]\nname = \"sim\"\n[webcam]\ndevice = \"/dev/video0\"\n")->status, Status::Ok);
}

TEST(ConfigKinect2, AKinect2IsPickedBySerialWithItsDecimation) {
  const std::string kiosk =
      "[board]\nname = \"kiosk\"\n"
      "[camera]\nserial = \"012345614712\"\n"
      "[camera.pose]\nposition_m = [0, 0.24, 0.04]\nrotation_deg = [55, 0, 0]\n"
      "[display]\nwidth_m = 0.48\nheight_m = 0.288\n"
      "[tof]\ndriver = \"kinect2\"\n";
  // No intrinsics needed (the sensor reports its own); full grid by default.
  auto c = std::make_unique<LoadedConfig>();
  auto o = parse(kiosk.c_str(), *c);
  ASSERT_EQ(o->status, Status::Ok) << o->all;
  EXPECT_STREQ(c->tof_driver, "kinect2");
  EXPECT_STREQ(c->board.usb.serial, "012345614712");  // the board picks the Kinect v2 by it
  EXPECT_FALSE(c->board.kinect2.decimate);
  // Decimated, written back and read again: the same values.
  auto d = std::make_unique<LoadedConfig>();
  ASSERT_EQ(parse((kiosk + "[tof.kinect2]\ndecimate = true\n").c_str(), *d)->status, Status::Ok);
  EXPECT_TRUE(d->board.kinect2.decimate);
  const std::string text = written(*d);
  EXPECT_NE(text.find("driver = \"kinect2\""), std::string::npos) << text;
  auto e = std::make_unique<LoadedConfig>();
  ASSERT_EQ(parse(text.c_str(), *e)->status, Status::Ok) << text;
  EXPECT_STREQ(e->tof_driver, "kinect2");
  EXPECT_TRUE(e->board.kinect2.decimate);
  EXPECT_EQ(written(*e), text);
  // A misspelt key of the section is named.
  auto bad = parse((kiosk + "[tof.kinect2]\ndecimat = true\n").c_str());
  EXPECT_TRUE(bad->hasError({"decimat", "did you mean 'decimate'"})) << bad->all;
}

TEST(ConfigUvc, AUvcDepthCameraIsConfiguredAndNeedsItsIntrinsics) {
  const char* kiosk =
      "[board]\nname = \"kiosk\"\n"
      "[camera.pose]\nposition_m = [0, 0.24, 0.04]\nrotation_deg = [55, 0, 0]\n"
      "[display]\nwidth_m = 0.48\nheight_m = 0.288\n"
      "[tof]\ndriver = \"uvc\"\n";  // line 9
  // Without intrinsics and depth unit: each named.
  auto o = parse(kiosk);
  EXPECT_EQ(o->status, Status::InvalidArg);
  EXPECT_EQ(o->n, 5u) << o->all;
  for (const char* k : {"camera.intrinsics.fx", "camera.intrinsics.fy", "camera.intrinsics.cx", "camera.intrinsics.cy",
                        "tof.uvc.depth_unit_mm"})
    EXPECT_TRUE(o->hasError({"missing calibration", k})) << k << "\n" << o->all;
  // Complete: the board gets the UVC camera with every value.
  const std::string full = std::string(kiosk) +
                           "[tof.uvc]\nvid = 0x8086\npid = 0x0ad3\nserial = \"817612070123\"\nwidth = 848\n"
                           "height = 480\nfps = 60\ndepth_unit_mm = 1.0\ninfrared = \"off\"\n"
                           "[camera.intrinsics]\nfx = 421.5\nfy = 421.25\ncx = 424.0\ncy = 239.75\n";
  auto c = std::make_unique<LoadedConfig>();
  auto o2 = parse(full.c_str(), *c);
  ASSERT_EQ(o2->status, Status::Ok) << o2->all;
  EXPECT_STREQ(c->tof_driver, "uvc");
  EXPECT_EQ(c->board.uvc.vid, 0x8086);
  EXPECT_EQ(c->board.uvc.pid, 0x0ad3);
  EXPECT_STREQ(c->board.uvc.serial, "817612070123");
  EXPECT_EQ(c->board.uvc.width, 848u);
  EXPECT_EQ(c->board.uvc.fps, 60u);
  EXPECT_FLOAT_EQ(c->board.uvc.depth_unit_mm, 1.0f);
  EXPECT_EQ(c->board.uvc.infrared, BoardSettings::Uvc::Infrared::Off);
  EXPECT_FLOAT_EQ(c->board.uvc.intrinsics.fy, 421.25f);
  EXPECT_FLOAT_EQ(c->board.uvc.intrinsics.cx, 424.0f);
  // Written back and read again: the same values (a fixed point).
  const std::string text = written(*c);
  EXPECT_NE(text.find("pid = 0x0ad3"), std::string::npos) << text;
  auto d = std::make_unique<LoadedConfig>();
  auto o3 = parse(text.c_str(), *d);
  ASSERT_EQ(o3->status, Status::Ok) << o3->all << text;
  EXPECT_EQ(written(*d), text);
  EXPECT_STREQ(d->tof_driver, "uvc");
  // The USB driver is the default; a wrong driver name is named.
  auto u = std::make_unique<LoadedConfig>();
  ASSERT_EQ(parse("[board]\nname = \"sim\"\n[tof]\ndriver = \"usb\"\n", *u)->status, Status::Ok);
  EXPECT_STREQ(u->board_name, "sim");
  EXPECT_STREQ(u->tof_driver, "usb");
  auto bad = parse("[tof]\ndriver = \"uvcc\"\n[tof.uvc]\ndepth_unit_mm = 0\nwidht = 3\n");
  EXPECT_TRUE(bad->hasError({"cfg.toml:2:", "tof.driver", "did you mean \"uvc\""})) << bad->all;
  EXPECT_TRUE(bad->hasError({"cfg.toml:4:", "tof.uvc.depth_unit_mm"})) << bad->all;
  EXPECT_TRUE(bad->hasError({"cfg.toml:5:", "widht", "did you mean 'width'"})) << bad->all;
}

TEST(ConfigErrors, NonFiniteRotationAndImplausiblePose) {
  auto o = parse("[camera.pose]\nrotation_deg = [nan, 0, inf]\n[webcam.pose]\nposition_m = [0, 4, 4]\n");
  EXPECT_EQ(o->status, Status::InvalidArg);
  EXPECT_EQ(o->n, 3u) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:2:", "camera.pose.rotation_deg", "element 1 is not finite"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:2:", "camera.pose.rotation_deg", "element 3 is not finite"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:4:", "webcam.pose.position_m", "more than 5 m"})) << o->all;
  // Millimetres by mistake.
  auto o2 = parse("[camera.pose]\nposition_m = [0, 240, 40]\n");
  EXPECT_TRUE(o2->hasError({"cfg.toml:2:", "camera.pose.position_m", "out of range"})) << o2->all;
}

TEST(ConfigErrors, PipelineWorkers) {
  auto d = std::make_unique<LoadedConfig>();
  ASSERT_EQ(parse("[pipeline]\nk = 30\n", *d)->status, Status::Ok);
  EXPECT_EQ(d->board.workers, 0u) << "default: the board's cores less those of I/O and rendering";
  auto o = parse("[pipeline]\nworkers = 9\n");
  EXPECT_EQ(o->status, Status::InvalidArg);
  EXPECT_TRUE(o->hasError({"cfg.toml:2:", "pipeline.workers"})) << o->all;
}

TEST(ConfigErrors, BoardLevelConflicts) {
  auto o = parse(
      "[display]\noutput = \"kms\"\n"
      "[output]\nvideo = \"x.y4m\"\n"
      "[health]\ngpio_chip = \"/dev/gpiochip0\"\nheartbeat_line = 3\nled_line = 3\n");
  EXPECT_EQ(o->status, Status::InvalidArg);
  EXPECT_TRUE(o->hasError({"cfg.toml:2:", "display.output", "headless"})) << o->all;
  EXPECT_TRUE(o->hasError({"cfg.toml:8:", "health.led_line", "must differ"})) << o->all;
}

TEST(ConfigErrors, UnreadableFileIsAnIoErrorWithStrerror) {
  auto c = std::make_unique<LoadedConfig>();
  auto o = load("/nonexistent/backreach.toml", *c);
  EXPECT_EQ(o->status, Status::IoError);
  ASSERT_EQ(o->n, 1u);
  EXPECT_TRUE(o->hasError({"/nonexistent/backreach.toml", std::strerror(ENOENT)})) << o->all;
  auto o2 = load("/", *c);  // a directory: opens, but cannot be read
  EXPECT_EQ(o2->status, Status::IoError) << o2->all;
}

TEST(ConfigErrors, EveryErrorIsReportedAndTheOverflowIsCounted) {
  const char* text =
      "[board]\nframes = -5\n"       // 2
      "[pipeline]\nk = 0\n"          // 4
      "[pipline]\n"                  // 5
      "[display]\nheight_m = 9\n"    // 7
      "[log]\njournal = \"yes\"\n";  // 9
  auto o = parse(text);
  EXPECT_EQ(o->n, 5u) << o->all;
  for (const char* line : {"cfg.toml:2:", "cfg.toml:4:", "cfg.toml:5:", "cfg.toml:7:", "cfg.toml:9:"})
    EXPECT_TRUE(o->has(line)) << line << "\n" << o->all;
  // Sorted by line, as a maintainer reads the file.
  unsigned prev = 0;
  for (uint32_t i = 0; i < o->n; ++i) {
    unsigned line = 0;
    ASSERT_EQ(std::sscanf(o->errors[i].text, "cfg.toml:%u:", &line), 1) << o->errors[i].text;
    EXPECT_GE(line, prev) << o->all;
    prev = line;
  }
  auto c = std::make_unique<LoadedConfig>();
  auto o2 = parse(text, *c, 2);
  EXPECT_EQ(o2->status, Status::InvalidArg);
  ASSERT_EQ(o2->n, 2u);
  EXPECT_TRUE(std::strstr(o2->errors[1].text, "4 more errors not shown")) << o2->all;
  uint32_t n = 7;
  EXPECT_EQ(fw::config::parseConfig(text, "cfg.toml", *c, nullptr, 0, &n), Status::InvalidArg);
  EXPECT_EQ(n, 0u);
}

TEST(ConfigErrors, AFailedLoadLeavesTheOutputUntouched) {
  auto c = std::make_unique<LoadedConfig>();
  auto o = parse("[board]\nframes = 12\n[log]\ndeadline_log = \"/tmp/a.log\"\n", *c);
  ASSERT_EQ(o->status, Status::Ok) << o->all;
  const std::string before = written(*c);
  // Valid values next to a bad one: none of them is applied.
  auto o2 =
      parse("[board]\nframes = 99\npaced = false\n[log]\ndeadline_log = \"/tmp/b.log\"\n[pipeline]\nk = 999\n", *c);
  EXPECT_EQ(o2->status, Status::InvalidArg);
  EXPECT_EQ(c->frames, 12u);
  EXPECT_STREQ(c->deadline_log, "/tmp/a.log");
  EXPECT_EQ(written(*c), before);
  EXPECT_EQ(parse("[board\n", *c)->status, Status::BadData);
  EXPECT_EQ(written(*c), before);
  EXPECT_EQ(load("/nonexistent.toml", *c)->status, Status::IoError);
  EXPECT_EQ(written(*c), before);
}

// ---- Round trip and ownership -----------------------------------------------------------------------------

TEST(ConfigRoundTrip, WriteThenParseGivesTheSameValues) {
  auto a = std::make_unique<LoadedConfig>();
  auto o = parse(
      "[board]\nname = \"kiosk\"\nframes = 1234\n"
      "[camera]\nserial = \"SN-0042\"\n"
      "[camera.pose]\nposition_m = [0.01, 0.25, 0.035]\nrotation_deg = [52.5, -1.25, 0.75]\n"
      "[webcam]\ndevice = \"/dev/video2\"\n"
      "[webcam.pose]\nposition_m = [0.005, 0.21, -0.01]\nrotation_deg = [-3, 178, 1]\n"
      "[webcam.intrinsics]\nwidth = 1280\nheight = 720\nfx = 1000.5\nfy = 999.25\ncx = 640\ncy = 360.5\n"
      "[display]\nwidth_m = 0.5\nheight_m = 0.3\noutput = \"headless\"\ndrm_device = \"/dev/dri/card1\"\n"
      "anaglyph = \"dubois\"\n"
      "[executive]\nrt_priority = 10\nlock_memory = false\nstart_timeout_s = 280\n"
      "[pipeline]\namplitude_min = 180\nmin_range_m = 0.1\nmax_range_m = 1.2\nbackground = false\n"
      "background_frames = 30\nbackground_margin_m = 0.02\ndownsample = \"2x2\"\npoint_budget = 8000\nk = 24\n"
      "k0 = 8\nalpha = 0.3\ncluster_tolerance_m = 0.02\nmin_cluster_points = 40\nrule = \"volume\"\n"
      "volume_min_m = [-0.3, -0.25, 0.05]\nvolume_max_m = [0.3, 0.2, 0.7]\nmin_hand_points = 60\n"
      "tracking = false\ngate_m = 0.2\nlost_after_frames = 5\nworkers = 3\n"
      "[physics]\nenabled = false\n"
      "[log]\ndeadline_log = \"/var/log/with \\\"quotes\\\" and \\\\ backslash.log\"\njournal = false\n"
      "journal_interval_s = 2.5\nblackbox_dir = \"/var/bb\"\n"
      "[health]\nwatchdog_device = \"/dev/watchdog1\"\nwatchdog_timeout_s = 30\ngpio_chip = \"/dev/gpiochip2\"\n"
      "heartbeat_line = 7\nled_line = 8\nexecutive_fatal_ms = 6000\nmin_fatal_ms = 4000\n"
      "[output]\nvideo = \"v.y4m\"\nsnapshots = \"snaps\"\nsnapshot_every = 9\ncontact_sheet = \"sheet.png\"\n"
      "record = \"r.brec\"\n",
      *a);
  ASSERT_EQ(o->status, Status::Ok) << o->all;
  const std::string text = written(*a);
  auto b = std::make_unique<LoadedConfig>();
  auto o2 = parse(text.c_str(), *b);
  ASSERT_EQ(o2->status, Status::Ok) << o2->all << text;
  EXPECT_EQ(written(*b), text);  // a fixed point
  EXPECT_STREQ(b->board_name, "kiosk");
  EXPECT_EQ(b->frames, 1234u);
  EXPECT_STREQ(b->board.usb.serial, "SN-0042");
  EXPECT_STREQ(b->deadline_log, "/var/log/with \"quotes\" and \\ backslash.log");
  EXPECT_EQ(b->board.webcam.intrinsics.width, 1280u);
  EXPECT_FLOAT_EQ(b->board.webcam.intrinsics.fy, 999.25f);
  EXPECT_EQ(b->board.pipeline.rule, rt::ClusterRule::InVolume);
  EXPECT_EQ(b->board.workers, 3u);
  EXPECT_EQ(b->board.pipeline.downsample, rt::DownsampleMode::TwoByTwo);
  EXPECT_FLOAT_EQ(b->board.pipeline.volume.min.y, -0.25f);
  EXPECT_FLOAT_EQ(b->board.pipeline.alpha, a->board.pipeline.alpha);
  EXPECT_FLOAT_EQ(b->board.pipeline.background_margin_m, a->board.pipeline.background_margin_m);
  EXPECT_EQ(b->board.journal_interval_ns, 2'500'000'000);
  EXPECT_EQ(b->board.heartbeat_offset, 7u);
  EXPECT_EQ(b->board.executive_fatal_ms, 6000u);
  EXPECT_EQ(b->board.min_fatal_ms, 4000u);
  EXPECT_EQ(b->board.start_timeout_ns, 280'000'000'000);
  EXPECT_STREQ(b->record_path, "r.brec");
  EXPECT_STREQ(b->drm_device, "/dev/dri/card1");
  expectPoseNear(b->board.tof_to_display, a->board.tof_to_display);
  expectPoseNear(b->board.webcam.cam_to_display, a->board.webcam.cam_to_display);
  const PoseSpec s = fw::config::specFromPose(b->board.tof_to_display);
  EXPECT_NEAR(s.rotation_deg[0], 52.5f, 1e-3f);
  EXPECT_NEAR(s.rotation_deg[1], -1.25f, 1e-3f);
  EXPECT_NEAR(s.rotation_deg[2], 0.75f, 1e-3f);
}

TEST(ConfigRoundTrip, DefaultsWrittenBackReproduceTheDefaultPoses) {
  auto a = std::make_unique<LoadedConfig>();
  const std::string text = written(*a);
  EXPECT_NE(text.find("rotation_deg = [55.0, 0.0, 0.0]"), std::string::npos) << text;
  EXPECT_NE(text.find("rotation_deg = [0.0, 180.0, 0.0]"), std::string::npos) << text;
  auto b = std::make_unique<LoadedConfig>();
  // Parse into a config whose poses differ, so the file's values must be the ones that land.
  b->board.tof_to_display = hal::Pose{};
  b->board.webcam.cam_to_display = hal::Pose{};
  auto o = parse(text.c_str(), *b);
  ASSERT_EQ(o->status, Status::Ok) << o->all;
  expectPoseNear(b->board.tof_to_display, cfg::defaultCameraToDisplay());
  expectPoseNear(b->board.webcam.cam_to_display, cfg::defaultWebcamToDisplay());
  EXPECT_EQ(written(*b), text);
}

// A board's paths point into the configuration's buffers: tests/firmware/boards/test_config_binding.cpp.

TEST(ConfigRoundTrip, TheFileLayersOverTheBase) {
  auto c = std::make_unique<LoadedConfig>();
  c->board.pipeline.k = 20;
  auto o = parse("[board]\nframes = 5\n", *c);
  ASSERT_EQ(o->status, Status::Ok) << o->all;
  EXPECT_EQ(c->frames, 5u);
  EXPECT_EQ(c->board.pipeline.k, 20u);
  // A key given alone keeps the other half of its pose.
  auto o2 = parse("[camera.pose]\nposition_m = [0.1, 0.3, 0.0]\n", *c);
  ASSERT_EQ(o2->status, Status::Ok) << o2->all;
  const hal::Pose def = cfg::defaultCameraToDisplay();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(c->board.tof_to_display.r[i][j], def.r[i][j], 1e-5f);
  EXPECT_FLOAT_EQ(c->board.tof_to_display.t.y, 0.3f);
}

}  // namespace

// ---- Malformed files: the syntax recogniser in front of toml++ (firmware/config/toml_syntax.hpp) ---------

namespace fuzzcorpus {

const std::string kCorpus = std::string(BACKREACH_SOURCE_DIR) + "/tests/fuzz/corpus/config/";

std::vector<std::string> filesIn(const std::string& dir, const char* suffix) {
  std::vector<std::string> out;
  if (DIR* d = opendir(dir.c_str())) {
    while (const dirent* e = readdir(d)) {
      const std::string n = e->d_name;
      if (n.size() > std::strlen(suffix) && n.compare(n.size() - std::strlen(suffix), std::string::npos, suffix) == 0)
        out.push_back(dir + n);
    }
    closedir(d);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string slurp(const std::string& path) {
  std::string s;
  if (FILE* f = std::fopen(path.c_str(), "rb")) {
    char b[4096];
    size_t n;
    while ((n = std::fread(b, 1, sizeof b, f)) > 0) s.append(b, n);
    std::fclose(f);
  }
  return s;
}

}  // namespace fuzzcorpus

// Each input that aborted toml++ 3.3.0 (or reached its undefined behaviour) is refused with its line and
// column, as BadData, and leaves the configuration untouched.
TEST(ConfigMalformed, EveryReproducerIsASyntaxErrorWithLineAndColumn) {
  const auto files = fuzzcorpus::filesIn(fuzzcorpus::kCorpus, ".min");
  ASSERT_GE(files.size(), 7u) << "the checked-in reproducers in " << fuzzcorpus::kCorpus;
  for (const std::string& f : files) {
    auto c = std::make_unique<LoadedConfig>();
    c->frames = 12345;
    auto o = load(f, *c);
    EXPECT_EQ(o->status, Status::BadData) << f << "\n" << o->all;
    ASSERT_EQ(o->n, 1u) << f << "\n" << o->all;
    // "FILE:LINE:COL: syntax error: ..."
    unsigned line = 0, col = 0;
    ASSERT_EQ(std::strncmp(o->errors[0].text, f.c_str(), f.size()), 0) << o->all;
    EXPECT_EQ(std::sscanf(o->errors[0].text + f.size(), ":%u:%u: ", &line, &col), 2) << o->all;
    EXPECT_GE(line, 1u);
    EXPECT_GE(col, 1u);
    EXPECT_TRUE(o->has(": syntax error: ")) << o->all;
    EXPECT_EQ(c->frames, 12345u);
  }
}

// The shared inputs themselves, where they are beside the checkout (they are also checked in, above).
TEST(ConfigMalformed, SharedReproducersAreSyntaxErrors) {
  const std::string dir = std::string(BACKREACH_DATA_DIR) + "/../fuzz/config/";
  const auto files = fuzzcorpus::filesIn(dir, ".min");
  if (files.empty()) GTEST_SKIP() << "skipped: no shared reproducers in " << dir;
  for (const std::string& f : files) {
    auto c = std::make_unique<LoadedConfig>();
    auto o = load(f, *c);
    EXPECT_EQ(o->status, Status::BadData) << f << "\n" << o->all;
    EXPECT_TRUE(o->hasError({f.c_str(), ":1:", ": syntax error: "})) << o->all;
  }
}

// Every TOML file of the project (the shipped files and the corpus' seeds) is accepted by the recogniser:
// its strictness does not refuse what the kiosk ships.
TEST(ConfigMalformed, TheRecogniserAcceptsEveryTomlFileOfTheProject) {
  std::vector<std::string> files = fuzzcorpus::filesIn(kDist, ".toml");
  for (const auto& f : fuzzcorpus::filesIn(fuzzcorpus::kCorpus, ".toml")) files.push_back(f);
  ASSERT_GE(files.size(), 4u);
  for (const std::string& f : files) {
    const std::string text = fuzzcorpus::slurp(f);
    ASSERT_FALSE(text.empty()) << f;
    fw::config::TomlSyntaxError e;
    EXPECT_TRUE(fw::config::checkTomlSyntax(text, e)) << f << ":" << e.line << ":" << e.col << ": " << e.what;
  }
}

TEST(ConfigMalformed, TheRecogniserAcceptsTomlsValueForms) {
  const char* good[] = {
      "",
      "\n\n",
      "# c\n",
      "a=1",
      "a = 1 # c\r\n",
      "\"\" = 1",
      "'k' = 2",
      "a.b . c = 3",
      "[t]\n[t.u]\n",
      "[ t . \"x y\" ]",
      "[[arr]]\n[[arr]]\n",
      "s = \"\\u00e9\\U0001F600\\t\\\"\"",
      "s = 'C:\\p'",
      "s = \"\"\"\nx \"\" y\\\n   z\"\"\"\"\"",
      "s = '''a\n''b'''''",
      "i = [+1, -0, 0, 1_000, 0xdead_BEEF, 0o7, 0b1]",
      "f = [1.0, -3.5e+2, 5E22, 1e-3, inf, -inf, +nan, 9_224.617_445]",
      "b = [true, false,]",
      "d = [1979-05-27T07:32:00Z, 1979-05-27 07:32:00.5-07:00, 1979-05-27t07:32:00, 2024-02-29, 07:32:00.999]",
      "a = [ [1, 2], [\"x\", 'y'], [ { p = 1, q.r = 2 } ] ]",
      "a = [\n 1, # one\n 2\n]",
      "t = {}",
      "s = \"caf\xc3\xa9\" # \xc2\xb0"
      "C",
      "\xef\xbb\xbf"
      "a = 1",
  };
  for (const char* t : good) {
    fw::config::TomlSyntaxError e;
    EXPECT_TRUE(fw::config::checkTomlSyntax(t, e)) << "'" << t << "' " << e.line << ":" << e.col << ": " << e.what;
  }
}

TEST(ConfigMalformed, TheRecogniserRefusesWithThePosition) {
  struct Bad {
    const char* text;
    uint32_t line, col;
  } bad[] = {
      {"[\n",                                1, 2 },
      {"[.pose]\n",                          1, 2 },
      {"a=[}",                               1, 4 },
      {"i=1979-05-27T:",                     1, 14},
      {"a=1978-05-27 2\n",                   1, 14},
      {"\xd0\xa2",                           1, 1 },
      {"a = 1\nb = 01\n",                    2, 6 },
      {"a = 1_\n",                           1, 6 },
      {"a = 1.\n",                           1, 7 },
      {"a = .5\n",                           1, 5 },
      {"a = 0x\n",                           1, 7 },
      {"a = 1979-13-01\n",                   1, 10},
      {"a = 2023-02-29\n",                   1, 13},
      {"a = 24:00:00\n",                     1, 5 },
      {"a = 07:32\n",                        1, 10},
      {"a = \"x\n",                          1, 7 },
      {"a = \"\\q\"\n",                      1, 7 },
      {"a = \"\\uD800\"\n",                  1, 6 },
      {"a = {b = 1,}\n",                     1, 12},
      {"a = {b = 1\n",                       1, 11},
      {"a = 1 b\n",                          1, 7 },
      {"a = 1\r\n\r",                        2, 1 },
      {"a = \"\x01\"",                       1, 6 },
      {"# \x7f\n",                           1, 3 },
      {"a = \"\xc0\xaf\"",                   1, 6 },
      {"a = \"\xed\xa0\x80\"",               1, 6 },
      {"\"\"\"k\"\"\" = 1",                  1, 1 },
      {"a = \"\"\"\\\n\xe3\x80\x81\"\"\"\n", 2, 1 },
      {"a = \"\"\"\\ x\n\"\"\"",             1, 10},
      {"[[a] ]\n",                           1, 5 },
      {"a = truex\n",                        1, 9 },
      {"a = \"\"\"\"\"\"\"\"\"\n",           1, 8 },
  };
  for (const Bad& b : bad) {
    fw::config::TomlSyntaxError e;
    EXPECT_FALSE(fw::config::checkTomlSyntax(b.text, e)) << "'" << b.text << "'";
    EXPECT_EQ(e.line, b.line) << "'" << b.text << "': " << e.what;
    EXPECT_EQ(e.col, b.col) << "'" << b.text << "': " << e.what;
    EXPECT_STRNE(e.what, "");
  }
  std::string deep = "a = ";
  for (int i = 0; i < 40; ++i) deep += "[";
  fw::config::TomlSyntaxError e;
  EXPECT_FALSE(fw::config::checkTomlSyntax(deep, e));
  EXPECT_EQ(e.col, 5u + 32u);
  std::string ok = "a = ";
  for (int i = 0; i < 32; ++i) ok += "[";
  for (int i = 0; i < 32; ++i) ok += "]";
  EXPECT_TRUE(fw::config::checkTomlSyntax(ok, e)) << e.what;
  EXPECT_FALSE(fw::config::checkTomlSyntax("a = " + std::string(65, '1'), e));
}

// ---- The schema (firmware/config/schema.hpp): one table drives the parse, `config show` and CONFIG.md ----------

using SectionKey = std::pair<std::string, std::string>;

std::set<SectionKey> schemaKeys() {
  std::set<SectionKey> keys;
  for (uint32_t i = 0; i < fw::config::schemaKeyCount(); ++i)
    keys.insert({fw::config::schemaKey(i).section, fw::config::schemaKey(i).key});
  return keys;
}

// The keys CONFIG.md documents: the first column of the tables under each "### [section]" heading, where a
// cell may name several keys ("`fx`, `fy`").
std::set<SectionKey> documentedKeys(const std::string& path, std::vector<std::string>* repeated) {
  std::ifstream in(path);
  std::set<SectionKey> keys;
  std::string line, section;
  while (std::getline(in, line)) {
    if (line.rfind("#", 0) == 0) {
      section.clear();
      if (line.rfind("### [", 0) == 0) section = line.substr(5, line.find(']') - 5);
      continue;
    }
    if (section.empty() || line.rfind("| `", 0) != 0) continue;
    const std::string cell = line.substr(2, line.find('|', 2) - 2);
    for (size_t a = cell.find('`'); a != std::string::npos; a = cell.find('`', a)) {
      const size_t b = cell.find('`', a + 1);
      if (b == std::string::npos) break;
      if (!keys.insert({section, cell.substr(a + 1, b - a - 1)}).second && repeated)
        repeated->push_back(section + "." + cell.substr(a + 1, b - a - 1));
      a = b + 1;
    }
  }
  return keys;
}

// The (section, key) -> value lines of a TOML text as writeConfig prints it: "[section]" headers and
// "key = value" lines. Every line that is neither (but blank lines and comments) is reported in `other`.
std::vector<std::pair<SectionKey, std::string>> shownKeys(const std::string& text, std::vector<std::string>& other) {
  std::vector<std::pair<SectionKey, std::string>> out;
  std::istringstream in(text);
  std::string line, section;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (line[0] == '[' && line.back() == ']') {
      section = line.substr(1, line.size() - 2);
      continue;
    }
    const size_t eq = line.find(" = ");
    if (eq == std::string::npos || section.empty()) {
      other.push_back(line);
      continue;
    }
    out.push_back({
        {section, line.substr(0, eq)},
        line.substr(eq + 3)
    });
  }
  return out;
}

TEST(ConfigSchema, TheTableIsWellFormed) {
  const uint32_t n = fw::config::schemaKeyCount();
  ASSERT_GT(n, 60u);
  std::set<SectionKey> seen;
  std::set<std::string> closed;  // sections whose run of keys has ended
  std::string prev;
  for (uint32_t i = 0; i < n; ++i) {
    const fw::config::KeyInfo& k = fw::config::schemaKey(i);
    const std::string name = std::string(k.section) + "." + k.key;
    EXPECT_TRUE(seen.insert({k.section, k.key}).second) << name << " appears twice";
    // writeConfig starts a table at each change of section: a section's keys must be one run.
    if (prev != k.section) {
      EXPECT_EQ(closed.count(k.section), 0u)
          << name << ": [" << k.section << "] already ended; keep a section's keys together";
      if (!prev.empty()) closed.insert(prev);
      prev = k.section;
    }
    EXPECT_TRUE(k.doc && k.doc[0]) << name << " has no documentation";
    EXPECT_LE(k.lo, k.hi) << name;
    const bool is_choice = k.type == fw::config::KeyType::Choice;
    EXPECT_EQ(is_choice, k.names != nullptr && k.n_names > 0) << name << ": names belong to choices only";
  }
}

TEST(ConfigSchema, ConfigMdDocumentsEveryKeyOfTheTableAndNoOther) {
  const std::string md = std::string(BACKREACH_SOURCE_DIR) + "/firmware/config/CONFIG.md";
  std::vector<std::string> repeated;
  const std::set<SectionKey> doc = documentedKeys(md, &repeated);
  ASSERT_FALSE(doc.empty()) << "no key tables found in " << md;
  const std::set<SectionKey> schema = schemaKeys();
  for (const SectionKey& k : schema)
    EXPECT_EQ(doc.count(k), 1u) << "CONFIG.md does not document " << k.first << "." << k.second
                                << " (a row under \"### [" << k.first << "]\")";
  for (const SectionKey& k : doc)
    EXPECT_EQ(schema.count(k), 1u) << "CONFIG.md documents " << k.first << "." << k.second
                                   << ", which is not a key of the schema";
  EXPECT_TRUE(repeated.empty()) << "documented twice: " << repeated.front();
}

TEST(ConfigSchema, ShowPrintsEveryKeyOnceAndLoadsBackToTheSameValues) {
  // The defaults, the shipped files and a file that changes every kind of key.
  std::vector<std::unique_ptr<LoadedConfig>> configs;
  configs.push_back(std::make_unique<LoadedConfig>());
  for (const char* f : {"backreach.toml", "sim.toml"}) {
    configs.push_back(std::make_unique<LoadedConfig>());
    auto o = load(kDist + f, *configs.back());
    ASSERT_EQ(o->status, Status::Ok) << f << "\n" << o->all;
  }
  configs.push_back(std::make_unique<LoadedConfig>());
  auto o = parse(
      "[board]\nname = \"kiosk\"\nframes = 7\n[camera]\nserial = \"SN-1\"\n"
      "[camera.pose]\nposition_m = [0.01, 0.2, 0.05]\nrotation_deg = [50, 1, -2]\n"
      "[camera.intrinsics]\nfx = 385.5\nfy = 385.25\ncx = 320.5\ncy = 240.75\n"
      "[tof]\ndriver = \"uvc\"\n[tof.uvc]\nvid = 0x8086\npid = 0x0b07\nserial = \"123\"\nwidth = 848\n"
      "height = 480\nfps = 15\ndepth_unit_mm = 1\ninfrared = \"off\"\n"
      "[display]\nwidth_m = 0.5\nheight_m = 0.3\nanaglyph = \"right\"\n"
      "[log]\njournal_interval_s = 12.5\n[pipeline]\nvolume_max_m = [0.4, 0.45, 0.55]\n",
      *configs.back());
  ASSERT_EQ(o->status, Status::Ok) << o->all;

  const std::set<SectionKey> schema = schemaKeys();
  for (size_t i = 0; i < configs.size(); ++i) {
    SCOPED_TRACE("configuration " + std::to_string(i));
    const std::string text = written(*configs[i]);
    std::vector<std::string> other;
    const auto shown = shownKeys(text, other);
    EXPECT_TRUE(other.empty()) << "not a key line: " << other.front();
    std::set<SectionKey> keys;
    for (const auto& kv : shown)
      EXPECT_TRUE(keys.insert(kv.first).second) << kv.first.first << "." << kv.first.second << " printed twice";
    EXPECT_EQ(keys, schema);
    EXPECT_EQ(shown.size(), schema.size());
    // Loaded back over a configuration that differs in every key the files above change, the text gives
    // the same values: the same text again, key by key.
    auto back = std::make_unique<LoadedConfig>(*configs[(i + 1) % configs.size()]);
    auto ob = parse(text.c_str(), *back);
    ASSERT_EQ(ob->status, Status::Ok) << ob->all << text;
    std::vector<std::string> other2;
    const auto again = shownKeys(written(*back), other2);
    ASSERT_EQ(again.size(), shown.size());
    for (size_t k = 0; k < shown.size(); ++k)
      EXPECT_EQ(again[k], shown[k]) << shown[k].first.first << "." << shown[k].first.second;
  }
}

// Every key's type and range from the table is what the parse enforces, with the key's name and position.
TEST(ConfigSchema, EveryKeyRefusesAValueOutsideItsTypeOrRange) {
  using fw::config::KeyType;
  for (uint32_t i = 0; i < fw::config::schemaKeyCount(); ++i) {
    const fw::config::KeyInfo& k = fw::config::schemaKey(i);
    const std::string name = std::string(k.section) + "." + k.key;
    char hi[64];
    std::snprintf(hi, sizeof hi, "%.17g", k.hi + 1.0 + std::fabs(k.hi) * 0.01);
    std::string value, want;
    switch (k.type) {
      case KeyType::Bool: value = "3", want = "expected true or false, got an integer"; break;
      case KeyType::Int:
      case KeyType::Hex: value = std::to_string(static_cast<long long>(k.hi) + 1), want = "is out of range"; break;
      case KeyType::Number:
      case KeyType::Seconds: value = hi, want = "is out of range"; break;
      case KeyType::String:
        value = "\"" + std::string(static_cast<size_t>(k.hi) + 1, 'x') + "\"", want = "characters, at most";
        break;
      case KeyType::Path:
        value = "\"" + std::string(fw::config::kMaxPathChars, 'x') + "\"", want = "characters, at most";
        break;
      case KeyType::Choice: value = "\"no-such-value\"", want = "is not one of"; break;
      case KeyType::Vec3:
      case KeyType::PosePosition:
      case KeyType::PoseRotation: value = std::string("[0, ") + hi + ", 0]", want = "element 2 = "; break;
    }
    const std::string text = std::string("[") + k.section + "]\n" + k.key + " = " + value + "\n";
    auto o = parse(text.c_str());
    EXPECT_EQ(o->status, Status::InvalidArg) << name << ": " << text;
    EXPECT_TRUE(o->hasError({"cfg.toml:2:", (name + ":").c_str(), want.c_str()})) << name << ": " << text << o->all;
    if (k.type == KeyType::Int || k.type == KeyType::Hex || k.type == KeyType::Number || k.type == KeyType::Seconds) {
      char lo[64];  // the low end too
      const bool integer = k.type == KeyType::Int || k.type == KeyType::Hex;
      std::snprintf(lo, sizeof lo, "%.17g", integer ? k.lo - 1.0 : k.lo - 1.0 - std::fabs(k.lo) * 0.01);
      const std::string t2 = std::string("[") + k.section + "]\n" + k.key + " = " + lo + "\n";
      auto o2 = parse(t2.c_str());
      EXPECT_TRUE(o2->hasError({"cfg.toml:2:", (name + ":").c_str(), "is out of range"}))
          << name << ": " << t2 << o2->all;
    }
  }
}

// ---- The last good configuration (firmware/config/last_good.hpp) -------------------------------------------

namespace lastgood {

std::string tempDir() {
  char tmpl[] = "/tmp/backreach-lastgood-XXXXXX";
  const char* d = mkdtemp(tmpl);
  return d ? d : "/tmp";
}
void writeFile(const std::string& path, const std::string& text) {
  FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr) << path;
  std::fwrite(text.data(), 1, text.size(), f);
  std::fclose(f);
}
// A start as `backreach run` makes it: load (with the fallback), then keep the file when it loaded.
std::unique_ptr<fw::config::StartupConfig> start(const std::string& file, const std::string& state,
                                                 const std::string& packaged) {
  auto s = std::make_unique<fw::config::StartupConfig>();
  EXPECT_EQ(fw::config::loadForStartup(file.c_str(), state.c_str(), packaged.c_str(), *s), Status::Ok);
  if (s->source == fw::config::ConfigSource::File) {
    fw::ErrorText why;
    EXPECT_EQ(fw::config::saveLastGood(file.c_str(), state.c_str(), &why), Status::Ok) << why.text;
  }
  return s;
}

}  // namespace lastgood

TEST(LastGood, ABadFileAtStartRunsOnTheLastGoodCopy) {
  const std::string dir = lastgood::tempDir(), cfg = dir + "/backreach.toml";
  lastgood::writeFile(cfg, "[board]\nframes = 111\n");
  auto s1 = lastgood::start(cfg, dir, dir + "/no-packaged.toml");
  EXPECT_EQ(s1->source, fw::config::ConfigSource::File);
  EXPECT_STREQ(s1->notice, "");
  EXPECT_EQ(fuzzcorpus::slurp(dir + "/last-good.toml"), "[board]\nframes = 111\n");
  // Every reproducer of the fuzzing campaign, in turn, as the configured file.
  for (const std::string& bad : fuzzcorpus::filesIn(fuzzcorpus::kCorpus, ".min")) {
    lastgood::writeFile(cfg, fuzzcorpus::slurp(bad));
    auto s2 = lastgood::start(cfg, dir, dir + "/no-packaged.toml");
    EXPECT_EQ(s2->source, fw::config::ConfigSource::LastGood) << bad;
    EXPECT_EQ(s2->file_status, Status::BadData) << bad;
    EXPECT_EQ(s2->config.frames, 111u) << bad;
    EXPECT_EQ(s2->n_errors, 1u);
    EXPECT_NE(std::strstr(s2->errors[0].text, "syntax error"), nullptr) << s2->errors[0].text;
    EXPECT_NE(std::strstr(s2->notice, "LAST GOOD"), nullptr) << s2->notice;
    EXPECT_EQ(s2->used_path, dir + "/last-good.toml");
  }
  // The bad file is never kept: the copy is still the good one.
  EXPECT_EQ(fuzzcorpus::slurp(dir + "/last-good.toml"), "[board]\nframes = 111\n");
}

TEST(LastGood, ABadFileWithNoCopyTakesThePackagedThenTheBuiltInDefaults) {
  const std::string dir = lastgood::tempDir(), cfg = dir + "/backreach.toml";
  lastgood::writeFile(cfg, "[board]\nframes = -3\n");  // a value error: InvalidArg, not syntax
  auto s = lastgood::start(cfg, dir, kDist + "backreach.toml");
  EXPECT_EQ(s->file_status, Status::InvalidArg);
  EXPECT_EQ(s->source, fw::config::ConfigSource::Packaged);
  auto packaged = std::make_unique<LoadedConfig>();
  ASSERT_EQ(load(kDist + "backreach.toml", *packaged)->status, Status::Ok);
  EXPECT_STREQ(s->config.board_name, packaged->board_name);
  EXPECT_EQ(s->config.frames, packaged->frames);
  EXPECT_NE(std::strstr(s->notice, "PACKAGED DEFAULTS"), nullptr) << s->notice;
  auto s2 = lastgood::start(cfg, dir, dir + "/absent.toml");
  EXPECT_EQ(s2->source, fw::config::ConfigSource::BuiltIn);
  EXPECT_EQ(s2->config.frames, LoadedConfig{}.frames);
  EXPECT_NE(std::strstr(s2->notice, "BUILT-IN DEFAULTS"), nullptr) << s2->notice;
  // A kept copy that no longer loads (damaged) is passed over for the packaged defaults.
  lastgood::writeFile(dir + "/last-good.toml", "a=[}");
  EXPECT_EQ(lastgood::start(cfg, dir, kDist + "backreach.toml")->source, fw::config::ConfigSource::Packaged);
}

TEST(LastGood, AFileThatBecomesBadAfterAnUpdateRunsOnTheUpdatedGoodOne) {
  const std::string dir = lastgood::tempDir(), cfg = dir + "/backreach.toml";
  lastgood::writeFile(cfg, "[board]\nframes = 100\n");
  EXPECT_EQ(lastgood::start(cfg, dir, "")->source, fw::config::ConfigSource::File);
  lastgood::writeFile(cfg, "[board]\nframes = 200\n");  // an update that loads: it becomes the last good
  EXPECT_EQ(lastgood::start(cfg, dir, "")->config.frames, 200u);
  lastgood::writeFile(cfg, "[board]\nframes = 300\nname = \"kiosk\"\n[display\n");  // the next edit is cut
  auto s = lastgood::start(cfg, dir, "");
  EXPECT_EQ(s->source, fw::config::ConfigSource::LastGood);
  EXPECT_EQ(s->config.frames, 200u);
  EXPECT_TRUE(std::strstr(s->errors[0].text, (cfg + ":4:").c_str()) != nullptr) << s->errors[0].text;
}

TEST(LastGood, NoStateDirectoryKeepsNothing) {
  fw::ErrorText why;
  EXPECT_EQ(fw::config::saveLastGood("/nonexistent.toml", "", &why), Status::InvalidArg);
  const std::string dir = lastgood::tempDir(), cfg = dir + "/c.toml";
  lastgood::writeFile(cfg, "");
  EXPECT_EQ(fw::config::saveLastGood(cfg.c_str(), (dir + "/missing-dir").c_str(), &why), Status::IoError);
  EXPECT_NE(std::strstr(why.text, "missing-dir"), nullptr) << why.text;
  EXPECT_STREQ(fw::config::stateDir("/x"), "/x");
}

// ---- Writing a configuration atomically (writeConfigAtomically: checked in memory, then one atomic writer) ----

TEST(ConfigWrite, ReplacesTheFileWithOneThatLoadsBackAndLeavesNoTemporaryFile) {
  const std::string dir = lastgood::tempDir(), cfg = dir + "/out.toml";
  lastgood::writeFile(cfg, "[board]\nframes = 1\n");
  auto c = std::make_unique<LoadedConfig>();
  c->frames = 4321;
  char why[320] = "";
  ASSERT_TRUE(fw::config::writeConfigAtomically(*c, cfg.c_str(), "a header line", why, sizeof why)) << why;
  const std::string text = fuzzcorpus::slurp(cfg);
  EXPECT_EQ(text.rfind("# a header line\n", 0), 0u) << text;
  auto back = std::make_unique<LoadedConfig>();
  ASSERT_EQ(load(cfg, *back)->status, Status::Ok);
  EXPECT_EQ(back->frames, 4321u);
  EXPECT_NE(access(cfg.c_str(), F_OK), -1);
  EXPECT_EQ(access((cfg + ".tmp").c_str(), F_OK), -1) << "a temporary file is left";
}

TEST(ConfigWrite, AConfigurationThatDoesNotLoadBackLeavesTheFileAsItWas) {
  const std::string dir = lastgood::tempDir(), cfg = dir + "/out.toml";
  lastgood::writeFile(cfg, "[board]\nframes = 7\n");
  auto c = std::make_unique<LoadedConfig>();
  c->frames = 200000000;  // outside board.frames' range (0..100000000): written, it would not load
  char why[320] = "";
  EXPECT_FALSE(fw::config::writeConfigAtomically(*c, cfg.c_str(), nullptr, why, sizeof why));
  EXPECT_NE(std::strstr(why, "does not load back"), nullptr) << why;
  EXPECT_NE(std::strstr(why, "board.frames"), nullptr) << why;
  EXPECT_EQ(fuzzcorpus::slurp(cfg), "[board]\nframes = 7\n");
  EXPECT_EQ(access((cfg + ".tmp").c_str(), F_OK), -1) << "a temporary file is left";
  // A directory that cannot be written: the reason names the file.
  c->frames = 5;
  EXPECT_FALSE(fw::config::writeConfigAtomically(*c, (dir + "/missing/out.toml").c_str(), nullptr, why, sizeof why));
  EXPECT_NE(std::strstr(why, "cannot write"), nullptr) << why;
  EXPECT_NE(std::strstr(why, "missing/out.toml"), nullptr) << why;
}
