// The kiosk application on a display that fails: Renderer::render's status is counted, never dropped, and a
// display that fails frame after frame makes the kiosk unhealthy (the render thread stops beating; the
// supervisor grades it dead). The application runs on a hand-built HAL: the simulated camera and a display
// whose surface starts to fail once the test arms it (its framebuffer becomes a name GL never made, so every
// frame ends in GL errors, and its present() fails).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <memory>
#include <thread>
#include <unistd.h>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_stream_camera.hpp"
#include "firmware/app/kiosk_app.hpp"
#include "render/egl_headless.hpp"

namespace {

class FailingSurface final : public render::Surface {
 public:
  explicit FailingSurface(render::Surface& inner) : inner_(inner) {}
  uint32_t width() const override { return inner_.width(); }
  uint32_t height() const override { return inner_.height(); }
  unsigned framebuffer() const override { return armed.load() ? 0xdead0u : inner_.framebuffer(); }
  fw::Status present(render::PresentStats* stats, fw::ErrorText* err) override {
    if (armed.load()) return fw::Status::IoError;
    return inner_.present(stats, err);
  }
  fw::Status readRgb(uint8_t* rgb, std::size_t bytes, fw::ErrorText* err) override {
    return inner_.readRgb(rgb, bytes, err);
  }
  std::atomic<bool> armed{false};

 private:
  render::Surface& inner_;
};

class FailingDisplay final : public app::Display {
 public:
  fw::Status open(fw::ErrorText* err) override {
    const fw::Status s = headless_.open(render::HeadlessConfig{}, err);
    opened = s == fw::Status::Ok;
    return s;
  }
  render::Surface& surface() override { return failing_; }
  void close() override { headless_.close(); }
  std::atomic<bool> opened{false};
  FailingSurface failing_{headless_};

 private:
  render::HeadlessSurface headless_;
};

TEST(AppDisplay, AFailingDisplayIsCountedAndMakesTheKioskUnhealthy) {
  drv::PosixClock clock;
  auto camera = std::make_unique<drv::sim::SimStreamCamera>(drv::sim::SimConfig{}, clock);
  ASSERT_EQ(camera->reserve(), fw::Status::Ok);
  FailingDisplay display;
  app::Hal hal{clock, *camera};
  hal.tof_width = camera->info().width;
  hal.tof_height = camera->info().height;
  hal.tof_trigger = camera.get();
  hal.board = camera.get();
  hal.first_capture_ns = [](void* c) { return static_cast<drv::sim::SimStreamCamera*>(c)->firstCaptureNs(); };
  hal.display = &display;
  hal.display_readback = true;
  app::AppConfig c;
  c.display = app::DisplayOutput::Headless;
  c.log_path = nullptr;
  c.journal = false;
  c.rt_priority = 0;
  c.lock_memory = false;
  c.physics = false;
  auto a = std::make_unique<app::KioskApp>(hal);
  fw::ErrorText what;
  ASSERT_EQ(a->init(c, &what), fw::Status::Ok) << what.text;
  // Paced: 100 frames are 4.5 s of wall time on any machine, more than the render thread's 2 s fatal
  // threshold after the display starts to fail.
  uint64_t rendered_before = 0, failures_before = 0;
  std::thread arm([&] {
    while (a->framesDone() < 15 && a->framesDone() < 100) usleep(2000);
    rendered_before = a->framesRendered();
    failures_before = a->renderFaults().render_failures;
    display.failing_.armed.store(true);
  });
  const fw::Status s = a->run(100);
  arm.join();
  if (s == fw::Status::IoError && !display.opened.load() && std::strstr(a->renderError(), "EGL"))
    GTEST_SKIP() << "skipped: no surfaceless EGL on this machine (" << a->renderError() << ")";
  ASSERT_EQ(s, fw::Status::Ok) << a->renderError();
  const app::RenderFaults f = a->renderFaults();
  const rt::health::Supervisor& sv = a->supervisor();
  uint32_t render_fatals = 0;
  for (uint32_t t = 0; t < sv.threadCount(); ++t) {
    const rt::health::ThreadHealth th = sv.thread(static_cast<rt::health::ThreadId>(t));
    if (!std::strcmp(th.name, "render")) render_fatals = th.fatals;
  }
  std::printf(
      "[ figures  ] before arming: %llu frames rendered, %llu failures; after: %llu rendered, %llu failures, "
      "%llu late; render thread fatals %u; health %s\n",
      (unsigned long long)rendered_before, (unsigned long long)failures_before, (unsigned long long)a->framesRendered(),
      (unsigned long long)f.render_failures, (unsigned long long)f.render_timeouts, render_fatals,
      rt::health::stateName(a->lastHealth().state));
  // While the display worked, frames rendered and none failed.
  EXPECT_GT(rendered_before, 0u);
  EXPECT_EQ(failures_before, 0u);
  // Once it failed, every frame it tried failed and was counted; none counted as rendered.
  EXPECT_GT(f.render_failures, 3u);
  EXPECT_LE(a->framesRendered(), rendered_before + 1);  // a frame already under way when armed
  EXPECT_GT(f.consecutive_render_failures, 3u);
  // The kiosk is not healthy: the render thread was graded dead and the watchdog kicks stopped.
  EXPECT_GE(render_fatals, 1u);
  EXPECT_EQ(a->lastHealth().state, rt::health::State::Fault);
  EXPECT_GE(sv.counters().kicks_withheld, 1u);
}

}  // namespace
