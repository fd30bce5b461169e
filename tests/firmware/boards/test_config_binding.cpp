// A loaded configuration as the boards' configuration and back (firmware/boards/config_binding.hpp): the
// configuration's defaults are the board's, field by field; every key survives boardConfigOf and
// settingsOf; a board's paths point into the configuration's buffers; the board and driver names pick the
// ToF camera.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "drivers/sim/sim_scene.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/boards/config_binding.hpp"
#include "firmware/config/config_file.hpp"
#include "firmware/config/schema.hpp"
#include "firmware/config/kiosk_defaults.hpp"
#include "render/projection.hpp"
#include "rt_pipeline/face/head_pose.hpp"

namespace {

using boards::BoardConfig;
using fw::config::BoardSettings;
using fw::config::LoadedConfig;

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

void expectPoseEq(const hal::Pose& a, const hal::Pose& b) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_EQ(a.r[i][j], b.r[i][j]) << "r[" << i << "][" << j << "]";
  EXPECT_EQ(a.t.x, b.t.x);
  EXPECT_EQ(a.t.y, b.t.y);
  EXPECT_EQ(a.t.z, b.t.z);
}

void expectPipelineEq(const rt::PipelineParams& a, const rt::PipelineParams& b) {
  EXPECT_EQ(a.amplitude_min, b.amplitude_min);
  EXPECT_EQ(a.min_range_m, b.min_range_m);
  EXPECT_EQ(a.max_range_m, b.max_range_m);
  EXPECT_EQ(a.background, b.background);
  EXPECT_EQ(a.background_frames, b.background_frames);
  EXPECT_EQ(a.background_margin_m, b.background_margin_m);
  EXPECT_EQ(a.downsample, b.downsample);
  EXPECT_EQ(a.point_budget, b.point_budget);
  EXPECT_EQ(a.k, b.k);
  EXPECT_EQ(a.outliers, b.outliers);
  EXPECT_EQ(a.k0, b.k0);
  EXPECT_EQ(a.alpha, b.alpha);
  EXPECT_EQ(a.cluster_tolerance_m, b.cluster_tolerance_m);
  EXPECT_EQ(a.min_cluster_points, b.min_cluster_points);
  EXPECT_EQ(a.rule, b.rule);
  EXPECT_EQ(a.volume.min.x, b.volume.min.x);
  EXPECT_EQ(a.volume.min.y, b.volume.min.y);
  EXPECT_EQ(a.volume.min.z, b.volume.min.z);
  EXPECT_EQ(a.volume.max.x, b.volume.max.x);
  EXPECT_EQ(a.volume.max.y, b.volume.max.y);
  EXPECT_EQ(a.volume.max.z, b.volume.max.z);
  EXPECT_EQ(a.min_hand_points, b.min_hand_points);
  EXPECT_EQ(a.min_hand_size_m, b.min_hand_size_m);
  EXPECT_EQ(a.tracking, b.tracking);
  EXPECT_EQ(a.gate_m, b.gate_m);
  EXPECT_EQ(a.lost_after_frames, b.lost_after_frames);
  EXPECT_EQ(a.workers, b.workers);
}

// Every field the configuration sets, compared between two board configurations.
void expectBoardFieldsEq(const BoardConfig& a, const BoardConfig& b) {
  expectPipelineEq(a.pipeline, b.pipeline);
  EXPECT_EQ(a.workers, b.workers);
  expectPoseEq(a.tof_to_display, b.tof_to_display);
  EXPECT_EQ(a.webcam.intrinsics.width, b.webcam.intrinsics.width);
  EXPECT_EQ(a.webcam.intrinsics.height, b.webcam.intrinsics.height);
  EXPECT_EQ(a.webcam.intrinsics.fx, b.webcam.intrinsics.fx);
  EXPECT_EQ(a.webcam.intrinsics.fy, b.webcam.intrinsics.fy);
  EXPECT_EQ(a.webcam.intrinsics.cx, b.webcam.intrinsics.cx);
  EXPECT_EQ(a.webcam.intrinsics.cy, b.webcam.intrinsics.cy);
  expectPoseEq(a.webcam.cam_to_display, b.webcam.cam_to_display);
  EXPECT_EQ(a.display_width_m, b.display_width_m);
  EXPECT_EQ(a.display_height_m, b.display_height_m);
  EXPECT_EQ(a.display, b.display);
  EXPECT_EQ(a.render.anaglyph, b.render.anaglyph);
  EXPECT_EQ(a.rt_priority, b.rt_priority);
  EXPECT_EQ(a.lock_memory, b.lock_memory);
  EXPECT_EQ(a.point_budget.adaptive, b.point_budget.adaptive);
  EXPECT_EQ(a.point_budget.min_points, b.point_budget.min_points);
  EXPECT_EQ(a.physics, b.physics);
  EXPECT_EQ(a.journal, b.journal);
  EXPECT_EQ(a.journal_interval_ns, b.journal_interval_ns);
  EXPECT_EQ(a.blackbox_memory_mb, b.blackbox_memory_mb);
  EXPECT_EQ(a.watchdog_timeout_s, b.watchdog_timeout_s);
  EXPECT_EQ(a.executive_fatal_ms, b.executive_fatal_ms);
  EXPECT_EQ(a.min_fatal_ms, b.min_fatal_ms);
  EXPECT_EQ(a.start_timeout_ns, b.start_timeout_ns);
  EXPECT_EQ(a.heartbeat_offset, b.heartbeat_offset);
  EXPECT_EQ(a.led_offset, b.led_offset);
  EXPECT_EQ(a.snapshot_every, b.snapshot_every);
  EXPECT_EQ(a.paced, b.paced);
  EXPECT_EQ(a.tof, b.tof);
  EXPECT_STREQ(a.usb.serial, b.usb.serial);
  EXPECT_EQ(a.uvc.vid, b.uvc.vid);
  EXPECT_EQ(a.uvc.pid, b.uvc.pid);
  EXPECT_STREQ(a.uvc.serial, b.uvc.serial);
  EXPECT_EQ(a.uvc.width, b.uvc.width);
  EXPECT_EQ(a.uvc.height, b.uvc.height);
  EXPECT_EQ(a.uvc.fps, b.uvc.fps);
  EXPECT_EQ(a.uvc.depth_unit_mm, b.uvc.depth_unit_mm);
  EXPECT_EQ(a.uvc.intrinsics.fx, b.uvc.intrinsics.fx);
  EXPECT_EQ(a.uvc.intrinsics.fy, b.uvc.intrinsics.fy);
  EXPECT_EQ(a.uvc.intrinsics.cx, b.uvc.intrinsics.cx);
  EXPECT_EQ(a.uvc.intrinsics.cy, b.uvc.intrinsics.cy);
  EXPECT_EQ(a.uvc.infrared, b.uvc.infrared);
  EXPECT_EQ(a.kinect2.decimate, b.kinect2.decimate);
  EXPECT_STREQ(a.kinect2.serial, b.kinect2.serial);
  EXPECT_EQ(a.calibration.on_start, b.calibration.on_start);
  EXPECT_EQ(a.calibration.columns, b.calibration.columns);
  EXPECT_EQ(a.calibration.rows, b.calibration.rows);
  EXPECT_EQ(a.calibration.depth_near_m, b.calibration.depth_near_m);
  EXPECT_EQ(a.calibration.depth_far_m, b.calibration.depth_far_m);
  EXPECT_EQ(a.calibration.hold_s, b.calibration.hold_s);
  EXPECT_EQ(a.calibration.width_m, b.calibration.width_m);
  EXPECT_EQ(a.calibration.height_m, b.calibration.height_m);
  EXPECT_EQ(a.calibration.strays, b.calibration.strays);
  EXPECT_EQ(a.calibration.finger_radius_mm, b.calibration.finger_radius_mm);
}

void expectPathEq(const char* a, const char* b, const char* what) {
  if (!a || !b) EXPECT_EQ(a, b) << what;
  else EXPECT_STREQ(a, b) << what;
}

TEST(ConfigBinding, TheConfigurationsDefaultsAreTheBoardsFieldByField) {
  auto c = std::make_unique<LoadedConfig>();
  c->board = BoardSettings{};  // without run's amplitude threshold: the board's own defaults
  const BoardConfig b = boards::boardConfigOf(*c);
  const BoardConfig d{};
  expectBoardFieldsEq(b, d);
  // The paths: the configuration's default buffers give the board's default pointers.
  expectPathEq(b.log_path, d.log_path, "log_path");
  expectPathEq(b.blackbox_dir, d.blackbox_dir, "blackbox_dir");
  expectPathEq(b.webcam_device, d.webcam_device, "webcam_device");
  expectPathEq(b.watchdog_device, d.watchdog_device, "watchdog_device");
  expectPathEq(b.gpio_chip, d.gpio_chip, "gpio_chip");
  expectPathEq(b.kms.device, d.kms.device, "kms.device");
  expectPathEq(b.video_path, d.video_path, "video_path");
  expectPathEq(b.snapshot_dir, d.snapshot_dir, "snapshot_dir");
  expectPathEq(b.contact_sheet_path, d.contact_sheet_path, "contact_sheet_path");
  expectPathEq(b.record_path, d.record_path, "record_path");
  expectPathEq(b.calibration.output, d.calibration.output, "calibration.output");
  // The other way: the board's defaults are the configuration's, written key by key.
  auto e = std::make_unique<LoadedConfig>();
  e->board = boards::settingsOf(d);
  EXPECT_EQ(written(*e), written(*c));
  // And run's default: the simulated sensor's threshold.
  EXPECT_EQ(LoadedConfig{}.board.pipeline.amplitude_min, drv::sim::kRecommendedAmplitudeThreshold);
}

TEST(ConfigBinding, TheConfigurationsNominalKioskIsTheDriversAndRenderers) {
  expectPoseEq(cfg::defaultCameraToDisplay(), drv::sim::kioskCameraToDisplay());
  expectPoseEq(cfg::defaultWebcamToDisplay(), rt::face::defaultWebcamPose());
  EXPECT_EQ(cfg::kDefaultDisplayWidthM, render::kDefaultPanelWidthM);
  EXPECT_EQ(cfg::kDefaultDisplayHeightM, render::kDefaultPanelHeightM);
}

// Every key set away from its default: through the board's configuration and back, the same file.
TEST(ConfigBinding, EveryKeySurvivesTheBoardAndBack) {
  auto a = std::make_unique<LoadedConfig>();
  fw::ErrorText errors[8];
  uint32_t n = 0;
  const char* text =
      "[board]\nname = \"kiosk\"\nframes = 1234\n"
      "[camera]\nserial = \"SN-0042\"\n"
      "[camera.pose]\nposition_m = [0.01, 0.25, 0.035]\nrotation_deg = [52.5, -1.25, 0.75]\n"
      "[camera.intrinsics]\nfx = 421.5\nfy = 421.25\ncx = 424.0\ncy = 239.75\n"
      "[tof]\ndriver = \"uvc\"\n"
      "[tof.uvc]\nvid = 0x8087\npid = 0x0ad3\nserial = \"817612070123\"\nwidth = 848\nheight = 400\nfps = 60\n"
      "depth_unit_mm = 1.0\ninfrared = \"off\"\n"
      "[tof.kinect2]\ndecimate = true\n"
      "[webcam]\ndevice = \"/dev/video2\"\n"
      "[webcam.pose]\nposition_m = [0.005, 0.21, -0.01]\nrotation_deg = [-3, 178, 1]\n"
      "[webcam.intrinsics]\nwidth = 1280\nheight = 720\nfx = 1000.5\nfy = 999.25\ncx = 640\ncy = 360.5\n"
      "[display]\nwidth_m = 0.5\nheight_m = 0.3\noutput = \"headless\"\ndrm_device = \"/dev/dri/card1\"\n"
      "anaglyph = \"dubois\"\n"
      "[executive]\nrt_priority = 10\nlock_memory = false\nstart_timeout_s = 280.0\n"
      "[pipeline]\namplitude_min = 180\nmin_range_m = 0.1\nmax_range_m = 1.2\nbackground = false\n"
      "background_frames = 30\nbackground_margin_m = 0.02\ndownsample = \"2x2\"\npoint_budget = 8000\nk = 24\n"
      "k0 = 8\nalpha = 0.3\ncluster_tolerance_m = 0.02\nmin_cluster_points = 40\nrule = \"volume\"\n"
      "volume_min_m = [-0.3, -0.25, 0.05]\nvolume_max_m = [0.3, 0.2, 0.7]\nmin_hand_points = 60\n"
      "min_hand_size_m = 0.07\ntracking = false\ngate_m = 0.2\nlost_after_frames = 5\nworkers = 3\nadaptive_budget = true\n"
      "min_points = 1500\n"
      "[physics]\nenabled = false\n"
      "[log]\ndeadline_log = \"/var/log/d.log\"\njournal = false\njournal_interval_s = 2.5\n"
      "blackbox_dir = \"/var/bb\"\nblackbox_memory_mb = 64\n"
      "[health]\nwatchdog_device = \"/dev/watchdog1\"\nwatchdog_timeout_s = 30\ngpio_chip = \"/dev/gpiochip2\"\n"
      "heartbeat_line = 7\nled_line = 8\nexecutive_fatal_ms = 6000\nmin_fatal_ms = 4000\n"
      "[output]\nvideo = \"v.y4m\"\nsnapshots = \"snaps\"\nsnapshot_every = 9\ncontact_sheet = \"sheet.png\"\n"
      "record = \"r.brec\"\n"
      "[calibration]\non_start = true\noutput = \"/var/lib/backreach/calibrated.toml\"\ncolumns = 2\nrows = 3\n"
      "depth_near_m = 0.2\ndepth_far_m = 0.3\nhold_s = 0.5\nwidth_m = 0.2\n"
      "height_m = 0.14\nstrays = 1\nfinger_radius_mm = 9.5\n";
  ASSERT_EQ(fw::config::parseConfig(text, "cfg.toml", *a, errors, 8, &n), fw::Status::Ok) << (n ? errors[0].text : "");
  const std::string before = written(*a);
  // Every key of the schema differs from its default (so a key that one direction drops is seen).
  const std::string defaults = written(LoadedConfig{});
  uint32_t differing = 0, keys = 0;
  {
    size_t p = 0, q = 0;
    while (p < before.size() && q < defaults.size()) {
      const size_t pe = before.find('\n', p), qe = defaults.find('\n', q);
      const std::string l = before.substr(p, pe - p), m = defaults.substr(q, qe - q);
      if (l == "paced = true") {  // the kiosk runs paced only: the one key that keeps its default
        p = pe + 1, q = qe + 1;
        continue;
      }
      if (l.find(" = ") != std::string::npos) {
        ++keys;
        if (l != m) ++differing;
        else ADD_FAILURE() << "a key at its default: " << l;
      }
      p = pe + 1, q = qe + 1;
    }
  }
  EXPECT_EQ(keys + 1, fw::config::schemaKeyCount());
  EXPECT_EQ(differing, keys);

  const BoardConfig b = boards::boardConfigOf(*a);
  EXPECT_EQ(b.tof, BoardConfig::Tof::Uvc);
  EXPECT_EQ(b.uvc.vid, 0x8087);
  EXPECT_EQ(b.uvc.infrared, drv::uvc::Infrared::Off);
  EXPECT_EQ(b.display, boards::DisplayOutput::Headless);
  EXPECT_EQ(b.render.anaglyph, render::AnaglyphMode::Dubois);
  EXPECT_TRUE(b.point_budget.adaptive);
  EXPECT_EQ(b.point_budget.min_points, 1500u);
  EXPECT_EQ(b.blackbox_memory_mb, 64u);
  EXPECT_TRUE(b.kinect2.decimate);
  EXPECT_STREQ(b.kinect2.serial, "SN-0042");  // the Kinect v2 is picked by camera.serial
  auto back = std::make_unique<LoadedConfig>(*a);
  back->board = boards::settingsOf(b);
  EXPECT_EQ(written(*back), before);
}

TEST(ConfigBinding, TheBoardsPathsPointIntoTheConfigurationsBuffers) {
  auto c = std::make_unique<LoadedConfig>();
  std::snprintf(c->deadline_log, sizeof c->deadline_log, "%s", "/tmp/x.log");
  std::snprintf(c->webcam_device, sizeof c->webcam_device, "%s", "/dev/video1");
  const BoardConfig b = boards::boardConfigOf(*c);
  EXPECT_EQ(b.log_path, c->deadline_log);
  EXPECT_EQ(b.webcam_device, c->webcam_device);
  EXPECT_EQ(b.kms.device, c->drm_device);
  EXPECT_EQ(b.blackbox_dir, nullptr);  // "" = none
  EXPECT_EQ(b.record_path, nullptr);
  c->deadline_log[0] = 0;
  EXPECT_EQ(boards::boardConfigOf(*c).log_path, nullptr);  // "" = no deadline log
  EXPECT_STREQ(b.log_path, "");                            // the board sees the buffer as it is now
}

TEST(ConfigBinding, TheBoardAndDriverNamesPickTheCamera) {
  EXPECT_EQ(boards::tofOf("sim", "usb"), BoardConfig::Tof::Sim);
  EXPECT_EQ(boards::tofOf("sim", "uvc"), BoardConfig::Tof::Sim);  // the sim board has its own camera
  EXPECT_EQ(boards::tofOf("kiosk", "usb"), BoardConfig::Tof::Usb);
  EXPECT_EQ(boards::tofOf("kiosk", "uvc"), BoardConfig::Tof::Uvc);
  EXPECT_EQ(boards::tofOf("kiosk", "kinect2"), BoardConfig::Tof::Kinect2);
  auto c = std::make_unique<LoadedConfig>();
  c->paced = false;
  std::snprintf(c->board_name, sizeof c->board_name, "%s", "kiosk");
  std::snprintf(c->tof_driver, sizeof c->tof_driver, "%s", "kinect2");
  const BoardConfig b = boards::boardConfigOf(*c);
  EXPECT_EQ(b.tof, BoardConfig::Tof::Kinect2);
  EXPECT_FALSE(b.paced);
}

}  // namespace
