// The calibration's display: the current target is drawn (through the anaglyph renderer, headless EGL)
// where the viewer sees it, taken targets stay marked, and the notice line tells the progress.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "firmware/calib/calib_scene.hpp"
#include "render/egl_headless.hpp"
#include "render/renderer.hpp"

namespace {

using hal::Vec3;

TEST(CalibScene, MarksCurrentTakenAndPendingTargets) {
  fw::calib::LayoutParams lp;
  lp.depth_guide = true;
  Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = fw::calib::layoutTargets(lp, t);
  fw::calib::Procedure pr({}, {t, n}, hal::Pose{});
  auto scene = std::make_unique<rt::SceneSnapshot>();
  char notice[64];
  fw::calib::calibrationScene(pr, 0, false, rt::HandBox{}, *scene, notice, sizeof notice);
  ASSERT_EQ(scene->die_count, n);
  EXPECT_EQ(scene->dice[0].size, fw::calib::kCurrentTargetSize);
  EXPECT_EQ(scene->dice[1].size, fw::calib::kPendingTargetSize);
  EXPECT_EQ(scene->dice[0].z, t[0].z);
  EXPECT_STREQ(notice, "TARGET 1/18  HOLD   0%  TAKEN 0");
  // Take the first target: a fingertip held still (identity prior: camera point = display point).
  int64_t ts = 0;
  fw::calib::Procedure::Event e = fw::calib::Procedure::Event::None;
  for (int i = 0; i < 40 && e != fw::calib::Procedure::Event::Taken; ++i, ts += 45'000'000) e = pr.feed(ts, true, t[0]);
  ASSERT_EQ(e, fw::calib::Procedure::Event::Taken);
  fw::calib::calibrationScene(pr, ts, false, rt::HandBox{}, *scene, notice, sizeof notice);
  EXPECT_EQ(scene->dice[0].size, fw::calib::kTakenTargetSize);
  EXPECT_EQ(scene->dice[0].moved, 1);
  EXPECT_EQ(scene->dice[1].size, fw::calib::kCurrentTargetSize);
  EXPECT_STREQ(notice, "TARGET 2/18  HOLD   0%  TAKEN 1");
}

TEST(CalibScene, TheCurrentTargetIsDrawnWhereTheViewerSeesIt) {
  render::HeadlessConfig hc;
  hc.width = 480;
  hc.height = 288;
  fw::ErrorText err;
  auto surface = std::make_unique<render::HeadlessSurface>();
  const fw::Status os = surface->open(hc, &err);
  if (os != fw::Status::Ok) GTEST_SKIP() << "skipped: no surfaceless Mesa EGL here: " << err.text;
  drv::PosixClock clock;
  render::RenderConfig rc;  // the default panel: 0.48 x 0.288 m, one pixel per millimetre here
  rc.overlay = false;
  rc.points = false;
  rc.table = false;
  rc.gpu_wait_ns = 1'000'000'000;  // llvmpipe under emulation needs longer than the kiosk's bound
  auto renderer = std::make_unique<render::Renderer>(clock);
  ASSERT_EQ(renderer->init(rc, *surface, &err), fw::Status::Ok) << err.text;

  fw::calib::LayoutParams lp;
  lp.width_m = 0.48f;
  lp.height_m = 0.288f;
  lp.depth_guide = true;
  Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = fw::calib::layoutTargets(lp, t);
  fw::calib::Procedure pr({}, {t, n}, hal::Pose{});
  auto scene = std::make_unique<rt::SceneSnapshot>();
  fw::calib::calibrationScene(pr, 0, false, rt::HandBox{}, *scene, nullptr, 0);
  auto draw = [&](std::vector<uint8_t>& rgb) {
    rgb.assign(size_t{hc.width} * hc.height * 3, 0);
    ASSERT_EQ(renderer->render(*scene, rt::EyePositions{}, nullptr), fw::Status::Ok);
    ASSERT_EQ(surface->readRgb(rgb.data(), rgb.size(), &err), fw::Status::Ok) << err.text;
  };
  std::vector<uint8_t> with, without;
  draw(with);
  scene->dice[0].size = fw::calib::kPendingTargetSize;  // the same scene with target 1 not current
  draw(without);

  // Where the target appears on the panel seen from the default eyes (midpoint (0, 0, -0.6)).
  const float k = 0.6f / (0.6f + t[0].z);
  const float u_exp = (t[0].x * k / 0.48f + 0.5f) * float(hc.width);
  const float v_exp = (0.5f - t[0].y * k / 0.288f) * float(hc.height);
  double su = 0, sv = 0;
  uint32_t changed = 0;
  for (uint32_t v = 0; v < hc.height; ++v)
    for (uint32_t u = 0; u < hc.width; ++u) {
      const size_t i = (size_t{v} * hc.width + u) * 3;
      if (std::abs(int(with[i]) - int(without[i])) + std::abs(int(with[i + 1]) - int(without[i + 1])) +
              std::abs(int(with[i + 2]) - int(without[i + 2])) >
          30) {
        su += u, sv += v, ++changed;
      }
    }
  // A 30 mm die about 0.57 of its size on the panel: some 17 x 17 pixels per eye.
  ASSERT_GT(changed, 100u) << "the target is not drawn";
  EXPECT_LT(changed, 4000u);
  EXPECT_NEAR(su / changed, u_exp, 12.0);
  EXPECT_NEAR(sv / changed, v_exp, 12.0);
  renderer->shutdown();
}

}  // namespace
