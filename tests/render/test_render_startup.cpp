// Renderer start-up failures give a clear error, never a crash: the EGL display unavailable (forced two
// ways: a platform Mesa does not offer, and Mesa's driver directory pointed at nothing), bad sizes, and
// the kiosk's KMS presenter on a missing or non-KMS device node. This binary opens no GL context before
// the forced failures, so the process-wide driver search path is not already resolved.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>

#include "render/egl_headless.hpp"
#include "render/kms_surface.hpp"
#include "tests/render/render_test_util.hpp"

namespace {

TEST(RenderStartup, EglDisplayUnavailableIsAClearError) {
  // A platform enum no EGL offers: eglGetPlatformDisplayEXT gives EGL_NO_DISPLAY.
  render::HeadlessSurface s;
  render::HeadlessConfig hc;
  hc.egl_platform = 0x7FFF;
  fw::ErrorText err;
  const fw::Status st = s.open(hc, &err);
  EXPECT_NE(st, fw::Status::Ok);
  EXPECT_EQ(st, fw::Status::Unsupported);
  EXPECT_NE(std::strstr(err.text, "EGL"), nullptr) << err.text;
  EXPECT_FALSE(s.isOpen());
}

TEST(RenderStartup, MissingMesaDriverIsAClearErrorAndTheSurfaceRecovers) {
  render::HeadlessConfig hc;
  hc.width = 64;
  hc.height = 32;
  // Mesa finds its DRI drivers (llvmpipe's swrast_dri.so) through LIBGL_DRIVERS_PATH.
  ASSERT_EQ(setenv("LIBGL_DRIVERS_PATH", "/nonexistent-dri-drivers", 1), 0);
  setenv("EGL_LOG_LEVEL", "fatal", 1);
  fw::ErrorText err;
  {
    render::HeadlessSurface s;
    const fw::Status st = s.open(hc, &err);
    if (st == fw::Status::Unsupported && std::strstr(err.text, "not offered") != nullptr) {
      unsetenv("LIBGL_DRIVERS_PATH");
      GTEST_SKIP() << "SKIPPED: no surfaceless Mesa EGL here: " << err.text;
    }
    EXPECT_EQ(st, fw::Status::NotReady) << err.text;
    EXPECT_NE(std::strstr(err.text, "eglInitialize"), nullptr) << err.text;
    EXPECT_NE(std::strstr(err.text, "LIBGL_DRIVERS_PATH"), nullptr) << err.text;
    EXPECT_FALSE(s.isOpen());
  }
  // The control: with the driver path restored the same code opens (so the failure above was the forced one).
  unsetenv("LIBGL_DRIVERS_PATH");
  render::HeadlessSurface s;
  ASSERT_EQ(s.open(hc, &err), fw::Status::Ok) << err.text;
  EXPECT_TRUE(s.isOpen());
  EXPECT_GT(std::strlen(s.rendererName()), 0u);
  s.close();
  EXPECT_FALSE(s.isOpen());
}

TEST(RenderStartup, BadSurfaceSizeIsRefused) {
  render::HeadlessSurface s;
  render::HeadlessConfig hc;
  hc.width = 0;
  fw::ErrorText err;
  EXPECT_EQ(s.open(hc, &err), fw::Status::InvalidArg);
  EXPECT_NE(std::strstr(err.text, "size"), nullptr) << err.text;
  hc.width = render::kMaxSurfaceSide + 1;
  hc.height = 10;
  EXPECT_EQ(s.open(hc, &err), fw::Status::InvalidArg);
}

TEST(RenderStartup, KmsMissingDeviceNodeIsAClearError) {
  render::KmsSurface k;
  render::KmsConfig kc;
  kc.device = "/nonexistent/dri/card0";
  fw::ErrorText err;
  EXPECT_EQ(k.open(kc, &err), fw::Status::Disconnected);
  EXPECT_NE(std::strstr(err.text, "/nonexistent/dri/card0"), nullptr) << err.text;
  EXPECT_NE(std::strstr(err.text, "No such file"), nullptr) << err.text;
  EXPECT_EQ(k.width(), 0u);
  render::PresentStats ps;
  EXPECT_EQ(k.present(&ps, &err), fw::Status::NotReady);
  uint8_t px[3];
  EXPECT_EQ(k.readRgb(px, 3, &err), fw::Status::Unsupported);
}

TEST(RenderStartup, KmsDefaultCardAbsentOnThisHost) {
  if (access("/dev/dri/card0", F_OK) == 0)
    GTEST_SKIP() << "SKIPPED: /dev/dri/card0 exists here; opening it would take over a real display";
  render::KmsSurface k;
  fw::ErrorText err;
  EXPECT_EQ(k.open(render::KmsConfig{}, &err), fw::Status::Disconnected);
  EXPECT_NE(std::strstr(err.text, "/dev/dri/card0"), nullptr) << err.text;
}

TEST(RenderStartup, KmsNodeThatIsNotADisplayIsAClearError) {
  render::KmsSurface k;
  render::KmsConfig kc;
  kc.device = "/dev/null";
  fw::ErrorText err;
  EXPECT_EQ(k.open(kc, &err), fw::Status::Unsupported);
  EXPECT_NE(std::strstr(err.text, "not a KMS display device"), nullptr) << err.text;
  kc.flip_wait_ns = 0;
  EXPECT_EQ(k.open(kc, &err), fw::Status::InvalidArg);
}

}  // namespace
