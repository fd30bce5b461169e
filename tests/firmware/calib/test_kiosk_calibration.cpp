// The start-up calibration (`[calibration] on_start`) on the kiosk board: `backreach run --board kiosk` with
// tof.driver = "uvc" against the emulated UVC depth camera (tests/drivers/uvc_depth/fake_uvc.hpp, under umockdev),
// whose Z16 frames are synthesised from the simulated ToF camera: the simulated kiosk's scene, its sensor
// noise, and the simulated installer's hand holding the fingertip at the target the procedure shows (the
// run's calibration-target hook moves it, as an installer follows the display). The board knows only its
// HAL camera; the configured pose is about 35 mm and 4 degrees off the simulated camera's true one. The
// written file must hold a pose near the truth and pass `config check`, the configuration itself must stay
// as it was, and the game must run after; a layout out of the camera's view is refused with its message.
// Runs only under umockdev's preload library (ctest sets LD_PRELOAD); otherwise it SKIPs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_installer.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/calib/calibration.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/config/config_file.hpp"
#include "firmware/config/last_good.hpp"
#include "tests/firmware/cli/cli_capture.hpp"
#include "tests/drivers/emulated_run.hpp"
#include "tests/drivers/uvc_depth/fake_uvc.hpp"

namespace {

using emutest::preloadActive;

constexpr float kDepthUnitMm = 0.125f;  // tof.uvc.depth_unit_mm: Z16 counts of 1/8 mm
// Noisy frames cycled per scene (the background; the hand at a target). A camera's noise is new in every frame
// and a 0.3 s hold averages about 9 of them; with 3 cycled frames each target was the mean of 3 noise draws
// (the fingertip's own noise along the finger, 3-4 mm at 0.3-0.4 m, stayed in the pose: 6-8 mm, 1.2-1.5 deg).
constexpr uint32_t kFramesPerScene = 10;

// The simulated camera's frames as the UVC camera's Z16 images, with the simulated installer's hand going to
// the target the calibration shows (calibration-target hook, on the calibrating thread).
class EmulatedInstaller {
 public:
  explicit EmulatedInstaller(uvctest::FakeUvcCamera& fake) : fake_(fake), cam_(config(), clock_) {
    cam_.setHandScript(&installer_);
    installer_.gap_ = 0;  // the emulated frames follow the procedure: the hand goes straight on
    info_ = cam_.info();
    frame_ = std::make_unique<hal::TofFrame>();
    ok_ = frame_->reserve(info_.width, info_.height) == fw::Status::Ok && cam_.startStream() == fw::Status::Ok;
    if (ok_) show(-1, {});
  }
  bool ok() const { return ok_; }
  const hal::TofDeviceInfo& info() const { return info_; }
  hal::Pose truth() const { return cam_.cameraToDisplay(); }
  int targetsShown() const { return shown_; }

  static void hook(void* ctx, int index, hal::Vec3 target) {
    static_cast<EmulatedInstaller*>(ctx)->show(index, target);
  }

 private:
  static drv::sim::SimConfig config() {
    drv::sim::SimConfig c;
    c.noise = true;
    return c;
  }
  // The next few frames of the simulated camera (the hand at `target`, or out of view) become the stream.
  void show(int index, hal::Vec3 target) {
    if (index >= 0) {
      installer_.aim(frame_index_ + 1, target);
      shown_ = index + 1;
    } else {
      installer_.leave();
    }
    std::vector<std::vector<uint16_t>> frames;
    while (frames.size() < kFramesPerScene) {
      ++frame_index_;
      clock_.advanceNs(cfg::kFramePeriodNs);
      if (cam_.poll(*frame_) != fw::Status::Ok) continue;
      const hal::TofFrameView v = frame_->view();
      std::vector<uint16_t> z(size_t{v.width} * v.height);
      for (size_t k = 0; k < z.size(); ++k) {
        const float mm = v.z[k] * 1e3f / kDepthUnitMm;
        z[k] = !(std::isfinite(mm) && mm > 0) ? 0 : mm >= 65535.0f ? 65535 : static_cast<uint16_t>(std::lround(mm));
      }
      frames.push_back(std::move(z));
    }
    std::lock_guard<std::mutex> lock(fake_.m);
    fake_.depth_frames = std::move(frames);
  }

  uvctest::FakeUvcCamera& fake_;
  drv::ManualClock clock_;
  drv::sim::SimTofCamera cam_;  // after clock_, which it holds
  drv::sim::SimInstaller installer_;
  hal::TofDeviceInfo info_{};
  std::unique_ptr<hal::TofFrame> frame_;
  uint32_t frame_index_ = 0;
  int shown_ = 0;
  bool ok_ = false;
};

// `cmd(args)` with stderr captured too (the calibration's log).
int runCaptured(std::vector<std::string> args, std::vector<std::string>& out, std::string& err) {
  char path[] = "/tmp/backreach_kiosk_cal_err_XXXXXX";
  const int fd = mkstemp(path);
  if (fd < 0) return -1;
  std::fflush(stderr);
  const int saved = dup(STDERR_FILENO);
  dup2(fd, STDERR_FILENO);
  const int rc = clitest::captureStdout(cli::cmdRun, std::move(args), out);
  std::fflush(stderr);
  dup2(saved, STDERR_FILENO);
  close(saved);
  close(fd);
  err.clear();
  if (FILE* f = std::fopen(path, "r")) {
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) err.append(buf, n);
    std::fclose(f);
  }
  unlink(path);
  return rc;
}

std::string readFile(const std::string& path) {
  std::string s;
  if (FILE* f = std::fopen(path.c_str(), "r")) {
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) s.append(buf, n);
    std::fclose(f);
  }
  return s;
}

class KioskCalibration : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!preloadActive()) GTEST_SKIP() << "skipped: not under umockdev's preload library (run through ctest)";
    installer_ = std::make_unique<EmulatedInstaller>(fake_);
    ASSERT_TRUE(installer_->ok());
    const hal::TofDeviceInfo& info = installer_->info();
    // The simulated camera's mode as the UVC camera's only one.
    fake_.node[0].modes = {
        {V4L2_PIX_FMT_Z16, info.width, info.height, {30}}
    };
    fake_.node[1].modes = {
        {V4L2_PIX_FMT_GREY, info.width, info.height, {30}}
    };
    fake_.real_time = true;
    std::string why;
    ASSERT_TRUE(emu_.setUp(fake_, &why)) << why;
    const int roles[uvctest::kSlots] = {0, 1, -1, -1};
    emu_.plug(0x8086, 0x0b48, "SR305-R", "1-2", roles);
    io_ = std::make_unique<uvctest::UvcTestIo>(fake_);
    cli::setRunUvcIo(io_.get());
    cli::setRunCalibrationTarget(&EmulatedInstaller::hook, installer_.get());
    ASSERT_NE(mkdtemp(dir_), nullptr);
    made_dir_ = true;
  }
  void TearDown() override {
    cli::setRunUvcIo(nullptr);
    cli::setRunCalibrationTarget(nullptr, nullptr);
    for (const std::string& f : files_) unlink(f.c_str());
    if (made_dir_) {
      unlink((std::string(dir_) + "/" + fw::config::kLastGoodName).c_str());
      rmdir(dir_);
    }
  }
  std::string path(const char* name) {
    files_.push_back(std::string(dir_) + "/" + name);
    return files_.back();
  }
  // The kiosk's configuration: the UVC camera with the simulated camera's intrinsics and mode, the pose 35 mm
  // and 4 degrees off the truth, 2 x 2 targets at two depths (none: on the glass), 0.3 s holds.
  std::string writeConfig(const char* name, const std::string& output, float near_m, float far_m, int columns) {
    const std::string p = path(name);
    const hal::TofDeviceInfo& info = installer_->info();
    FILE* f = std::fopen(p.c_str(), "w");
    if (!f) return p;
    std::fprintf(f,
                 "[board]\nname = \"kiosk\"\n\n"
                 "[camera.pose]\nposition_m = [0.02, 0.26, 0.02]\nrotation_deg = [58.0, 2.0, -1.5]\n\n"
                 "[display]\nwidth_m = 0.480\nheight_m = 0.288\n\n"
                 "[camera.intrinsics]\nfx = %.4f\nfy = %.4f\ncx = %.4f\ncy = %.4f\n\n"
                 "[tof]\ndriver = \"uvc\"\n\n"
                 "[tof.uvc]\nvid = 0x8086\npid = 0x0b48\nwidth = %u\nheight = %u\nfps = 30\ndepth_unit_mm = %.3f\n\n"
                 "[pipeline]\namplitude_min = 0\nbackground_frames = 10\n\n"
                 "[calibration]\non_start = true\noutput = \"%s\"\ncolumns = %d\nrows = 2\n"
                 "depth_near_m = %.2f\ndepth_far_m = %.2f\nwidth_m = 0.2\nheight_m = 0.14\nhold_s = 0.3\nstrays = 1\n"
                 "finger_radius_mm = 9.5\n",
                 double(info.intrinsics.fx), double(info.intrinsics.fy), double(info.intrinsics.cx),
                 double(info.intrinsics.cy), unsigned(info.width), unsigned(info.height), double(kDepthUnitMm),
                 output.c_str(), columns, double(near_m), double(far_m));
    std::fclose(f);
    return p;
  }
  std::vector<std::string> runArgs(const std::string& config) {
    return {"--config", config,          "--frames", "3",          "--no-log",    "--no-journal",   "--no-physics",
            "--quiet",  "--rt-priority", "0",        "--no-mlock", "--uvc-sysfs", emu_.sysfsRoot(), "--state-dir",
            dir_};
  }

  uvctest::FakeUvcCamera fake_;
  uvctest::EmulatedUvc emu_;
  std::unique_ptr<uvctest::UvcTestIo> io_;
  std::unique_ptr<EmulatedInstaller> installer_;
  char dir_[40] = "/tmp/backreach_kiosk_cal_XXXXXX";
  std::vector<std::string> files_;
  bool made_dir_ = false;
};

TEST_F(KioskCalibration, TheKiosksUvcCameraGivesThePoseAndTheFile) {
  const std::string out = path("calibrated.toml");
  const std::string conf = writeConfig("kiosk.toml", out, 0.25f, 0.35f, 2);
  const std::string before = readFile(conf);
  std::vector<std::string> lines;
  std::string err;
  const int rc = runCaptured(runArgs(conf), lines, err);
  path("calibrated.toml.tmp");  // none is expected; removed if one was left
  std::printf("%s", err.c_str());
  ASSERT_EQ(rc, 0) << err;
  EXPECT_NE(err.find("calibration: target 8/8 taken"), std::string::npos) << err;
  EXPECT_GE(installer_->targetsShown(), 8) << "each target handed to the installer (a retake again)";
  EXPECT_NE(err.find("calibration: wrote " + out), std::string::npos) << err;
  EXPECT_EQ(err.find("not available"), std::string::npos) << err;
  EXPECT_EQ(readFile(conf), before) << "the configuration itself was changed";

  // The written file: `config check` accepts it; its pose is the simulated camera's true one (the bounds of
  // the simulated board's start-up test, 8 short holds: 4 mm and 1 degree), on_start is off there.
  std::vector<std::string> check;
  EXPECT_EQ(clitest::captureStdout(cli::cmdConfig, {"check", out}, check), 0);
  auto loaded = std::make_unique<fw::config::LoadedConfig>();
  fw::ErrorText why;
  ASSERT_EQ(fw::config::loadConfig(out.c_str(), *loaded, &why, 1, nullptr), fw::Status::Ok) << why.text;
  const fw::calib::PoseDelta d = fw::calib::poseDelta(loaded->board.tof_to_display, installer_->truth());
  auto configured = std::make_unique<fw::config::LoadedConfig>();
  ASSERT_EQ(fw::config::loadConfig(conf.c_str(), *configured, &why, 1, nullptr), fw::Status::Ok) << why.text;
  const fw::calib::PoseDelta d0 = fw::calib::poseDelta(configured->board.tof_to_display, installer_->truth());
  std::printf("[ kiosk    ] configured pose %.1f mm, %.2f deg from the truth; calibrated %.2f mm, %.3f deg\n",
              double(d0.distance_mm), double(d0.angle_deg), double(d.distance_mm), double(d.angle_deg));
  EXPECT_GT(d0.distance_mm, 20.0f);
  EXPECT_LT(d.distance_mm, 4.0f);
  EXPECT_LT(d.angle_deg, 1.0f);
  EXPECT_FALSE(loaded->board.calibration.on_start);

  // The game ran on the same camera after it.
  ASSERT_FALSE(lines.empty());
  EXPECT_NE(lines.back().find("\"board\":\"kiosk\""), std::string::npos) << lines.back();
  EXPECT_NE(lines.back().find("\"frames\":3,"), std::string::npos) << lines.back();
}

TEST_F(KioskCalibration, TargetsOutOfTheCamerasViewAreRefusedAndTheGameStarts) {
  const std::string out = path("glass-cal.toml");
  const std::string conf = writeConfig("glass.toml", out, 0, 0, 3);  // on the glass: the camera does not see it
  std::vector<std::string> lines;
  std::string err;
  const int rc = runCaptured(runArgs(conf), lines, err);
  std::printf("%s", err.c_str());
  ASSERT_EQ(rc, 0) << err;
  EXPECT_NE(err.find("calibration: refused: target 1 "), std::string::npos) << err;
  EXPECT_NE(err.find("is outside the ToF camera's view as configured; mount a depth guide"), std::string::npos) << err;
  EXPECT_NE(access(out.c_str(), F_OK), 0) << "a file was written after a refusal";
  EXPECT_EQ(installer_->targetsShown(), 0);
  ASSERT_FALSE(lines.empty());
  EXPECT_NE(lines.back().find("\"frames\":3,"), std::string::npos) << lines.back();
}

}  // namespace
