// The renderer on Mesa's surfaceless EGL platform (llvmpipe): geometry against the projection maths, the
// anaglyph channels, Dubois against its CPU reference, golden images, no GL errors, bad input, the overlay
// switch. Suites are named Render* so that `ctest -R Render` selects them.
//
// Golden images (tests/render/golden/*.png, 200x120) come from a reviewed render of the stand-in run.
// To regenerate them after an intended change of the picture:
//   BACKREACH_RENDER_GOLDEN_OUT=/tmp/golden build/bin/test_render_gl --gtest_filter='RenderGolden.*'
// then look at /tmp/golden/*.png and copy them into tests/render/golden/ (the test still compares, so it
// fails on that run when the picture changed).
//
// The suite also runs under user-mode emulation (the arm64 build under qemu: llvmpipe JIT-compiles
// arm64 code that qemu translates; about 40 s for this file on a busy 2-core host), against the same goldens.
#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <stdlib.h>
#include <unistd.h>

#include "drivers/posix/posix_clock.hpp"
#include "firmware/config/last_good.hpp"
#include "firmware/io/png.hpp"
#include "render/egl_headless.hpp"
#include "render/font5x7.hpp"
#include "render/renderer.hpp"
#include "render/standin.hpp"
#include "tests/render/render_test_util.hpp"

namespace {

constexpr uint32_t kW = 200, kH = 120;

class RenderGl : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    surface_ = new render::HeadlessSurface();
    render::HeadlessConfig hc;
    hc.width = kW;
    hc.height = kH;
    fw::ErrorText err;
    open_status_ = surface_->open(hc, &err);
    open_error_ = err.text;
    if (open_status_ == fw::Status::Unsupported) {
      skip_ = "SKIPPED: no surfaceless Mesa EGL here (" + open_error_ + "); install libegl-mesa0 libgl1-mesa-dri";
    }
  }
  static void TearDownTestSuite() {
    delete surface_;
    surface_ = nullptr;
  }
  void SetUp() override {
    if (!skip_.empty()) GTEST_SKIP() << skip_;
    ASSERT_EQ(open_status_, fw::Status::Ok) << open_error_;
  }

  //! A renderer on the shared surface with a clock that stands still (the overlay text is deterministic).
  std::unique_ptr<render::Renderer> makeRenderer(const render::RenderConfig& cfg) {
    auto r = std::make_unique<render::Renderer>(clock_);
    render::RenderConfig c = cfg;
    c.gpu_wait_ns = 1'000'000'000;  // a loaded host's llvmpipe may need longer than the kiosk's bound
    fw::ErrorText err;
    EXPECT_EQ(r->init(c, *surface_, &err), fw::Status::Ok) << err.text;
    return r;
  }
  std::vector<uint8_t> grab() {
    std::vector<uint8_t> rgb(std::size_t{kW} * kH * 3, 0);
    fw::ErrorText err;
    EXPECT_EQ(surface_->readRgb(rgb.data(), rgb.size(), &err), fw::Status::Ok) << err.text;
    return rgb;
  }
  std::vector<uint8_t> renderOnce(render::Renderer& r, const rt::SceneSnapshot& s, const rt::EyePositions& e) {
    render::FrameStats fs;
    EXPECT_EQ(r.render(s, e, &fs), fw::Status::Ok);
    EXPECT_EQ(fs.gl_errors, 0u);
    return grab();
  }
  //! The stand-in scene at `frame`.
  static std::unique_ptr<rt::SceneSnapshot> standIn(uint32_t frame) {
    auto gen = std::make_unique<render::StandInScene>();
    auto s = std::make_unique<rt::SceneSnapshot>();
    for (uint32_t f = 0; f <= frame; ++f) gen->step(s.get());
    return s;
  }

  static render::HeadlessSurface* surface_;
  static fw::Status open_status_;
  static std::string open_error_, skip_;
  drv::ManualClock clock_;
};
render::HeadlessSurface* RenderGl::surface_ = nullptr;
fw::Status RenderGl::open_status_ = fw::Status::NotReady;
std::string RenderGl::open_error_, RenderGl::skip_;

using RenderGeometry = RenderGl;
using RenderAnaglyphGl = RenderGl;
using RenderGolden = RenderGl;
using RenderRobustness = RenderGl;

render::RenderConfig bareConfig(render::AnaglyphMode m) {
  render::RenderConfig c;
  c.anaglyph = m;
  c.overlay = c.table = c.hand_box = false;
  c.points = true;
  c.point_size_px = 3;
  c.eye_separation_m = 0;  // the eyes exactly as given
  return c;
}

// The centroid of the lit pixels; false when none is lit.
bool litCentroid(const std::vector<uint8_t>& rgb, float* cx, float* cy, int* count) {
  double sx = 0, sy = 0;
  int n = 0;
  for (uint32_t y = 0; y < kH; ++y) {
    for (uint32_t x = 0; x < kW; ++x) {
      const uint8_t* p = &rgb[3 * (y * kW + x)];
      if (p[0] + p[1] + p[2] > 60) {
        sx += x + 0.5;
        sy += y + 0.5;
        ++n;
      }
    }
  }
  *count = n;
  if (n == 0) return false;
  *cx = static_cast<float>(sx / n);
  *cy = static_cast<float>(sy / n);
  return true;
}

TEST_F(RenderGeometry, KnownPointsLandOnThePredictedPixelsForSeveralEyePositions) {
  const hal::Vec3 eyes[] = {
      {0,      0,      -0.6f},
      {0.15f,  0.08f,  -0.5f},
      {-0.18f, -0.04f, -0.8f},
      {0.05f,  0.2f,   -0.4f}
  };
  const hal::Vec3 points[] = {
      {0,      0,     0.3f },
      {0.1f,   -0.1f, 0.6f },
      {-0.12f, 0.05f, 0.2f },
      {0.05f,  -0.2f, 0.5f },
      {-0.05f, 0.08f, -0.1f}
  };
  auto scene = std::make_unique<rt::SceneSnapshot>();
  scene->point_count = 1;
  int checked = 0;
  for (const render::AnaglyphMode mode : {render::AnaglyphMode::LeftOnly, render::AnaglyphMode::RightOnly}) {
    auto r = makeRenderer(bareConfig(mode));
    for (const hal::Vec3& e : eyes) {
      rt::EyePositions eye;
      eye.left = e;
      eye.right = e + hal::Vec3{0.064f, 0, 0};
      const hal::Vec3 used = mode == render::AnaglyphMode::LeftOnly ? eye.left : eye.right;
      for (const hal::Vec3& p : points) {
        float px = 0, py = 0;
        ASSERT_TRUE(render::predictPixel(r->config().screen, used, p, kW, kH, &px, &py));
        if (px < 4 || py < 4 || px > kW - 4 || py > kH - 4) continue;  // off the panel from this eye
        scene->points[0] = p;
        const std::vector<uint8_t> img = renderOnce(*r, *scene, eye);
        float cx = 0, cy = 0;
        int n = 0;
        ASSERT_TRUE(litCentroid(img, &cx, &cy, &n)) << "point not drawn";
        EXPECT_EQ(n, 9) << "a 3 px point covers 3x3 pixels";
        // A 3x3 square's centroid is a pixel centre: at most half a pixel from the exact position.
        EXPECT_NEAR(cx, px, 0.55f) << render::anaglyphName(mode) << " eye " << used.x << "," << used.y << "," << used.z
                                   << " point " << p.x << "," << p.y << "," << p.z;
        EXPECT_NEAR(cy, py, 0.55f);
        ++checked;
      }
    }
    r->shutdown();
  }
  EXPECT_GE(checked, 30);
}

TEST_F(RenderGeometry, DefaultSeparationPlacesTheEyesAroundTheTrackedMidpoint) {
  render::RenderConfig c = bareConfig(render::AnaglyphMode::LeftOnly);
  c.eye_separation_m = 0.07f;
  auto r = makeRenderer(c);
  auto scene = std::make_unique<rt::SceneSnapshot>();
  rt::EyePositions eye;
  eye.left = {0.01f, 0.02f, -0.6f};
  eye.right = {0.05f, 0.02f, -0.6f};  // 40 mm apart as tracked
  render::FrameStats fs;
  ASSERT_EQ(r->render(*scene, eye, &fs), fw::Status::Ok);
  const rt::EyePositions used = r->lastEyes();
  EXPECT_NEAR(used.left.x, 0.03f - 0.035f, 1e-5f);
  EXPECT_NEAR(used.right.x, 0.03f + 0.035f, 1e-5f);
  EXPECT_NEAR(used.left.y, 0.02f, 1e-6f);
  r->shutdown();
}

TEST_F(RenderAnaglyphGl, LeftAndRightViewsSitInSeparateChannels) {
  auto scene = standIn(250);  // the hand in the wall: depth everywhere
  const rt::EyePositions eyes = render::scriptedEyes(250);
  render::RenderConfig c;
  c.overlay = false;  // the overlay is drawn in full colour over both views
  c.anaglyph = render::AnaglyphMode::LeftOnly;
  auto r = makeRenderer(c);
  const std::vector<uint8_t> left = renderOnce(*r, *scene, eyes);
  r->setMode(render::AnaglyphMode::RightOnly);
  const std::vector<uint8_t> right = renderOnce(*r, *scene, eyes);
  r->setMode(render::AnaglyphMode::ColourMask);
  const std::vector<uint8_t> ana = renderOnce(*r, *scene, eyes);
  uint64_t views_differ = 0, red_mismatch = 0, cyan_mismatch = 0;
  for (std::size_t i = 0; i < ana.size(); i += 3) {
    views_differ += std::abs(int(left[i]) - int(right[i])) > 8;
    red_mismatch += std::abs(int(ana[i]) - int(left[i])) > 1;
    cyan_mismatch +=
        std::abs(int(ana[i + 1]) - int(right[i + 1])) > 1 || std::abs(int(ana[i + 2]) - int(right[i + 2])) > 1;
  }
  EXPECT_GT(views_differ, uint64_t{kW} * kH / 50) << "the two eyes must see different images";
  EXPECT_EQ(red_mismatch, 0u) << "red must be the left view's red";
  EXPECT_EQ(cyan_mismatch, 0u) << "green and blue must be the right view's";
  r->shutdown();
}

TEST_F(RenderAnaglyphGl, DuboisMatchesItsCpuReference) {
  auto scene = standIn(250);
  const rt::EyePositions eyes = render::scriptedEyes(250);
  render::RenderConfig c;
  c.overlay = false;
  c.anaglyph = render::AnaglyphMode::LeftOnly;
  auto r = makeRenderer(c);
  const std::vector<uint8_t> left = renderOnce(*r, *scene, eyes);
  r->setMode(render::AnaglyphMode::RightOnly);
  const std::vector<uint8_t> right = renderOnce(*r, *scene, eyes);
  r->setMode(render::AnaglyphMode::Dubois);
  const std::vector<uint8_t> dub = renderOnce(*r, *scene, eyes);
  int worst = 0;
  uint64_t lit = 0;
  for (std::size_t i = 0; i < dub.size(); i += 3) {
    uint8_t want[3];
    render::duboisPixel(&left[i], &right[i], want);
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(int(want[k]) - int(dub[i + k])));
    lit += dub[i] + dub[i + 1] + dub[i + 2] > 30;
  }
  EXPECT_LE(worst, 2);
  EXPECT_GT(lit, uint64_t{kW} * kH / 10);
  r->shutdown();
}

TEST_F(RenderAnaglyphGl, NoGlErrorsInAnyModeOverARun) {
  render::RenderConfig c;
  auto r = makeRenderer(c);
  auto gen = std::make_unique<render::StandInScene>();
  auto scene = std::make_unique<rt::SceneSnapshot>();
  const render::AnaglyphMode modes[] = {render::AnaglyphMode::ColourMask, render::AnaglyphMode::Dubois,
                                        render::AnaglyphMode::LeftOnly, render::AnaglyphMode::RightOnly};
  for (uint32_t f = 0; f < 400; ++f) {
    gen->step(scene.get());
    if (f % 10 != 0) continue;  // every 10th frame of the script: start, hand entering, toppling, after
    r->setMode(modes[(f / 10) % 4]);
    r->setOverlay((f / 40) % 2 == 0);
    render::FrameStats fs;
    ASSERT_EQ(r->render(*scene, render::scriptedEyes(f), &fs), fw::Status::Ok) << "frame " << f;
    EXPECT_EQ(fs.gl_errors, 0u);
    EXPECT_GT(fs.draw_calls, 0u);
  }
  EXPECT_EQ(r->counters().gl_errors, 0u);
  EXPECT_EQ(r->counters().gpu_timeouts, 0u);
  EXPECT_EQ(r->counters().frames, 40u);
  r->shutdown();
}

TEST_F(RenderAnaglyphGl, OverlaySwitchesOff) {
  auto scene = std::make_unique<rt::SceneSnapshot>();  // nothing but the overlay
  render::RenderConfig c = bareConfig(render::AnaglyphMode::ColourMask);
  c.overlay = true;
  c.overlay_scale = 1;
  auto r = makeRenderer(c);
  const std::vector<uint8_t> on = renderOnce(*r, *scene, rt::EyePositions{});
  r->setOverlay(false);
  const std::vector<uint8_t> off = renderOnce(*r, *scene, rt::EyePositions{});
  uint64_t white_on = 0, lit_off = 0;
  for (std::size_t i = 0; i < on.size(); i += 3) {
    white_on += on[i] > 200 && on[i + 1] > 200 && on[i + 2] > 200;
    lit_off += off[i] + off[i + 1] + off[i + 2] > 0;
  }
  EXPECT_GT(white_on, 200u);  // the overlay's text
  EXPECT_EQ(lit_off, 0u);
  r->shutdown();
}

// ---- Golden images --------------------------------------------------------------------------------
// Per-channel tolerance and the share of pixels allowed beyond it: llvmpipe on another CPU (other SIMD
// width) or architecture rounds a few edge pixels differently; a changed picture moves thousands.
constexpr int kChannelTol = 24;
constexpr double kMaxDifferingShare = 0.004;
constexpr double kMaxMeanAbs = 1.0;

struct GoldenCase {
  const char* name;
  uint32_t frame;
  render::AnaglyphMode mode;
  bool overlay;
};
constexpr GoldenCase kGoldens[] = {
    {"standin_f000_mask_overlay", 0,   render::AnaglyphMode::ColourMask, true },
    {"standin_f250_mask",         250, render::AnaglyphMode::ColourMask, false},
    {"standin_f330_dubois",       330, render::AnaglyphMode::Dubois,     false},
};

bool withinTolerance(const rtest::Diff& d) {
  return static_cast<double>(d.differing) <= kMaxDifferingShare * kW * kH && d.mean_abs <= kMaxMeanAbs;
}

TEST_F(RenderGolden, StandInFramesMatchTheReviewedGoldens) {
  const char* out_dir = std::getenv("BACKREACH_RENDER_GOLDEN_OUT");
  for (const GoldenCase& g : kGoldens) {
    auto scene = standIn(g.frame);
    render::RenderConfig c;
    c.anaglyph = g.mode;
    c.overlay = g.overlay;
    c.overlay_scale = 1;
    auto r = makeRenderer(c);
    const std::vector<uint8_t> img = renderOnce(*r, *scene, render::scriptedEyes(g.frame));
    r->shutdown();
    if (out_dir != nullptr) {
      fw::io::ImageRgb8 png{kW, kH, img};
      fw::ErrorText ioe;
      const std::string path = std::string(out_dir) + "/" + g.name + ".png";
      ASSERT_EQ(fw::io::writePng(path.c_str(), png, &ioe), fw::Status::Ok) << ioe.text;
    }
    const std::string golden = std::string(BACKREACH_RENDER_GOLDEN_DIR) + "/" + g.name + ".png";
    uint32_t gw = 0, gh = 0;
    std::vector<uint8_t> want;
    std::string why;
    if (!rtest::readPngRgb(golden, &gw, &gh, &want, &why)) {
      ADD_FAILURE() << why << " (see this file's header for how to generate the goldens)";
      continue;
    }
    EXPECT_EQ(gw, kW);
    EXPECT_EQ(gh, kH);
    const rtest::Diff d = rtest::compare(img, want, kChannelTol);
    EXPECT_TRUE(withinTolerance(d)) << g.name << ": " << d.differing << " pixels differ by more than " << kChannelTol
                                    << ", mean abs " << d.mean_abs << ", max " << d.max_abs;
  }
}

TEST_F(RenderGolden, ToleranceCatchesASmallChangeOfViewpoint) {
  // The comparison is sensitive enough to matter: the same frame seen from 1 cm to the side fails it.
  const GoldenCase& g = kGoldens[1];
  auto scene = standIn(g.frame);
  render::RenderConfig c;
  c.overlay = false;
  auto r = makeRenderer(c);
  const std::vector<uint8_t> a = renderOnce(*r, *scene, render::scriptedEyes(g.frame));
  rt::EyePositions moved = render::scriptedEyes(g.frame);
  moved.left = moved.left + hal::Vec3{0.01f, 0, 0};
  moved.right = moved.right + hal::Vec3{0.01f, 0, 0};
  const std::vector<uint8_t> b = renderOnce(*r, *scene, moved);
  r->shutdown();
  EXPECT_FALSE(withinTolerance(rtest::compare(a, b, kChannelTol)));
  EXPECT_TRUE(withinTolerance(rtest::compare(a, a, kChannelTol)));
}

// ---- Bad input ------------------------------------------------------------------------------------
TEST_F(RenderRobustness, NonFiniteValuesAndBadEyesAreSkippedAndCounted) {
  auto scene = standIn(250);
  scene->dice[3].x = NAN;
  scene->dice[4].size = -1;
  scene->points[0] = {INFINITY, 0, 0};
  scene->hand_box.extents[1] = NAN;  // the wireframe is skipped, the spheres still drawn
  render::RenderConfig c;
  auto r = makeRenderer(c);
  rt::EyePositions behind;
  behind.left = {0, 0, 0.3f};  // behind the panel: no valid projection
  behind.right = {0.064f, 0, 0.3f};
  render::FrameStats fs;
  ASSERT_EQ(r->render(*scene, behind, &fs), fw::Status::Ok);
  EXPECT_EQ(fs.gl_errors, 0u);
  EXPECT_EQ(r->counters().bad_items, 3u);
  EXPECT_EQ(r->counters().bad_eyes, 1u);
  EXPECT_EQ(r->lastEyes().tracked, 0);
  EXPECT_LT(r->lastEyes().left.z, 0.0f);  // fell back to a viewing position in front of the panel
  rt::EyePositions nan_eyes;
  nan_eyes.left.x = NAN;
  ASSERT_EQ(r->render(*scene, nan_eyes, &fs), fw::Status::Ok);
  EXPECT_EQ(r->counters().bad_eyes, 2u);
  scene->die_count = rt::kMaxDice + 1000;  // counts beyond the capacities are clamped
  scene->point_count = rt::kMaxScenePoints + 1;
  ASSERT_EQ(r->render(*scene, render::scriptedEyes(250), &fs), fw::Status::Ok);
  EXPECT_EQ(r->counters().clamped_counts, 1u);
  EXPECT_EQ(r->counters().gl_errors, 0u);
  r->shutdown();
}

TEST_F(RenderRobustness, BadConfigurationIsRefusedWithAReason) {
  render::RenderConfig c;
  c.eye_separation_m = -1;
  render::Renderer r(clock_);
  fw::ErrorText err;
  EXPECT_EQ(r.init(c, *surface_, &err), fw::Status::InvalidArg);
  EXPECT_NE(std::strstr(err.text, "eye separation"), nullptr) << err.text;
  c = render::RenderConfig{};
  c.screen.pc = c.screen.pa;
  EXPECT_EQ(r.init(c, *surface_, &err), fw::Status::InvalidArg);
  EXPECT_NE(std::strstr(err.text, "screen corners"), nullptr) << err.text;
  rt::SceneSnapshot* none = nullptr;
  (void)none;
  auto scene = std::make_unique<rt::SceneSnapshot>();
  EXPECT_EQ(r.render(*scene, rt::EyePositions{}, nullptr), fw::Status::NotReady);  // not initialised
}

TEST_F(RenderRobustness, ReadbackChecksTheBufferSize) {
  std::vector<uint8_t> small(10);
  fw::ErrorText err;
  EXPECT_EQ(surface_->readRgb(small.data(), small.size(), &err), fw::Status::InvalidArg);
  EXPECT_NE(std::strstr(err.text, "needed"), nullptr) << err.text;
}

}  // namespace

namespace {

// A presenter in front of the shared headless surface: draws into it, and presents as a display would that
// flips, times out or fails, as the test says (a KMS display that never receives the frames is the failure
// this guards against: every frame drawn must be handed to present()).
class ScriptedPresenter final : public render::Surface {
 public:
  explicit ScriptedPresenter(render::Surface& inner) : inner_(inner) {}
  uint32_t width() const override { return inner_.width(); }
  uint32_t height() const override { return inner_.height(); }
  unsigned framebuffer() const override { return inner_.framebuffer(); }
  fw::Status present(render::PresentStats* stats, fw::ErrorText* err) override {
    ++calls;
    render::PresentStats st{};
    if (next == fw::Status::Ok) {
      st.flipped = true;
      ++counters.flips;
    } else if (next == fw::Status::Timeout) {
      st.timed_out = true;
      ++counters.flip_timeouts;
    } else {
      ++counters.flip_errors;
    }
    if (stats) *stats = st;
    (void)err;
    return next;
  }
  fw::Status readRgb(uint8_t* rgb, std::size_t bytes, fw::ErrorText* err) override {
    return inner_.readRgb(rgb, bytes, err);
  }
  render::PresentCounters presentCounters() const override { return counters; }

  render::Surface& inner_;
  fw::Status next = fw::Status::Ok;
  int calls = 0;
  render::PresentCounters counters{};
};

}  // namespace

TEST_F(RenderRobustness, EveryFrameIsPresentedAndPresentingFailuresAreReported) {
  ScriptedPresenter presenter(*surface_);
  render::Renderer r(clock_);
  render::RenderConfig c;
  c.gpu_wait_ns = 1'000'000'000;
  fw::ErrorText err;
  ASSERT_EQ(r.init(c, presenter, &err), fw::Status::Ok) << err.text;
  auto scene = standIn(120);
  render::FrameStats fs;
  for (int i = 0; i < 3; ++i) ASSERT_EQ(r.render(*scene, render::scriptedEyes(120), &fs), fw::Status::Ok);
  EXPECT_EQ(presenter.calls, 3);
  EXPECT_TRUE(fs.present_stats.flipped);
  EXPECT_EQ(r.counters().display.flips, 3u);
  EXPECT_EQ(r.counters().present_failures, 0u);
  // A display that stops taking frames: the renderer says so, frame by frame and in its counters.
  presenter.next = fw::Status::Timeout;
  EXPECT_EQ(r.render(*scene, render::scriptedEyes(120), &fs), fw::Status::Timeout);
  EXPECT_EQ(fs.present, fw::Status::Timeout);
  EXPECT_TRUE(fs.present_stats.timed_out);
  presenter.next = fw::Status::IoError;
  EXPECT_EQ(r.render(*scene, render::scriptedEyes(120), &fs), fw::Status::IoError);
  EXPECT_EQ(fs.gl_errors, 0u);
  EXPECT_EQ(presenter.calls, 5);
  EXPECT_EQ(r.counters().present_failures, 2u);
  EXPECT_EQ(r.counters().display.flip_timeouts, 1u);
  EXPECT_EQ(r.counters().display.flip_errors, 1u);
  EXPECT_EQ(r.counters().display.flips, 3u);
  r.shutdown();
}

// ---- The overlay's notice (the fourth line) -------------------------------------------------------
// The kiosk's own notice for a configuration that does not load (firmware/config/last_good), on a
// kiosk-sized surface at the kiosk's overlay scale, read back from the pixels glyph by glyph against the
// font: what a person in front of the display reads.
namespace {
constexpr uint32_t kKioskW = 800, kKioskH = 480;

//! The characters drawn in one overlay line, decoded from an RGB image (top row first): each font pixel
//! sampled at its centre, lit when white; a cell no glyph matches reads as '#'.
std::string readOverlayLine(const std::vector<uint8_t>& rgb, uint32_t w, uint32_t scale, uint32_t line) {
  const uint32_t px = scale, x0 = 6 * px, y0 = 6 * px, line_h = (render::kGlyphHeight + 3) * px,
                 adv = (render::kGlyphWidth + 1) * px;
  static const char kAlphabet[] = " 0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ.:-/%_?()";
  std::string out;
  for (uint32_t col = 0; x0 + col * adv + render::kGlyphWidth * px <= w; ++col) {
    uint8_t cell[render::kGlyphHeight] = {};
    for (int row = 0; row < render::kGlyphHeight; ++row) {
      for (int bit = 0; bit < render::kGlyphWidth; ++bit) {
        const uint32_t x = x0 + col * adv + uint32_t(bit) * px + px / 2;
        const uint32_t y = y0 + line * line_h + uint32_t(row) * px + px / 2;
        const uint8_t* p = &rgb[(std::size_t{y} * w + x) * 3];
        if (p[0] > 200 && p[1] > 200 && p[2] > 200) cell[row] |= uint8_t(0x10 >> bit);
      }
    }
    char got = '#';
    for (const char* a = kAlphabet; *a; ++a) {
      if (std::memcmp(render::glyph(*a), cell, sizeof cell) == 0) {
        got = *a;
        break;
      }
    }
    out += got;
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

std::string upper(std::string s) {
  for (char& c : s) c = char(std::toupper(static_cast<unsigned char>(c)));
  return s;
}
}  // namespace

TEST(RenderOverlayNotice, FourthLineShowsTheLastGoodConfigurationNotice) {
  // A configuration that does not load, beside a last good copy: the notice the kiosk starts with.
  char tmpl[] = "/tmp/overlay-notice-XXXXXX";
  ASSERT_NE(mkdtemp(tmpl), nullptr);
  const std::string dir = tmpl, good = dir + "/good.toml", bad = dir + "/backreach.toml";
  { std::ofstream(good) << "[board]\nframes = 10\n"; }
  { std::ofstream(bad) << "frames = [\n"; }
  fw::ErrorText why;
  ASSERT_EQ(fw::config::saveLastGood(good.c_str(), dir.c_str(), &why), fw::Status::Ok) << why.text;
  auto startup = std::make_unique<fw::config::StartupConfig>();
  ASSERT_EQ(fw::config::loadForStartup(bad.c_str(), dir.c_str(), (dir + "/none.toml").c_str(), *startup),
            fw::Status::Ok);
  ASSERT_EQ(startup->source, fw::config::ConfigSource::LastGood);
  const std::string notice = startup->notice;
  ASSERT_NE(notice.find("LAST GOOD"), std::string::npos) << notice;

  render::HeadlessSurface surface;
  render::HeadlessConfig hc;
  hc.width = kKioskW;
  hc.height = kKioskH;
  fw::ErrorText err;
  const fw::Status os = surface.open(hc, &err);
  if (os == fw::Status::Unsupported) GTEST_SKIP() << "SKIPPED: no surfaceless Mesa EGL here: " << err.text;
  ASSERT_EQ(os, fw::Status::Ok) << err.text;
  auto scene = std::make_unique<rt::SceneSnapshot>();  // nothing but the overlay
  std::vector<uint8_t> rgb(std::size_t{kKioskW} * kKioskH * 3);
  auto renderWith = [&](const char* text, uint32_t scale) {
    render::RenderConfig c = bareConfig(render::AnaglyphMode::ColourMask);
    c.overlay = true;
    c.overlay_scale = scale;
    c.notice = text;
    c.gpu_wait_ns = 1'000'000'000;
    drv::ManualClock clock;
    render::Renderer r(clock);
    ASSERT_EQ(r.init(c, surface, &err), fw::Status::Ok) << err.text;
    render::FrameStats fs;
    ASSERT_EQ(r.render(*scene, rt::EyePositions{}, &fs), fw::Status::Ok);
    EXPECT_EQ(fs.gl_errors, 0u);
    ASSERT_EQ(surface.readRgb(rgb.data(), rgb.size(), &err), fw::Status::Ok) << err.text;
    r.shutdown();
  };

  // At the kiosk's scale (2) the notice is wider than the 800-pixel panel (65 characters): it wraps at a
  // space onto the fifth line, and the two lines read back as the whole notice.
  renderWith(startup->notice, 2);
  ASSERT_FALSE(HasFatalFailure());
  EXPECT_EQ(readOverlayLine(rgb, kKioskW, 2, 0).rfind("RENDER", 0), 0u) << "the reader reads the first line";
  const std::string l4 = readOverlayLine(rgb, kKioskW, 2, 3), l5 = readOverlayLine(rgb, kKioskW, 2, 4);
  EXPECT_FALSE(l4.empty());
  EXPECT_FALSE(l5.empty()) << "the notice (" << notice.size() << " characters) wraps";
  EXPECT_EQ(l4 + " " + l5, upper(notice)) << "line 4: " << l4 << "\nline 5: " << l5;
  EXPECT_EQ(readOverlayLine(rgb, kKioskW, 2, 5), "") << "nothing below the notice";

  // At scale 1 the panel has room for more, but a line holds at most 63 characters: the two lines still
  // read back as the whole notice. Without a notice the fourth line is empty.
  renderWith(startup->notice, 1);
  ASSERT_FALSE(HasFatalFailure());
  const std::string s4 = readOverlayLine(rgb, kKioskW, 1, 3), s5 = readOverlayLine(rgb, kKioskW, 1, 4);
  EXPECT_LE(s4.size(), 63u);
  EXPECT_EQ(s5.empty() ? s4 : s4 + " " + s5, upper(notice)) << "line 4: " << s4 << "\nline 5: " << s5;
  renderWith(nullptr, 2);
  ASSERT_FALSE(HasFatalFailure());
  EXPECT_EQ(readOverlayLine(rgb, kKioskW, 2, 3), "");
  EXPECT_FALSE(readOverlayLine(rgb, kKioskW, 2, 2).empty()) << "the third line is still drawn";
  std::remove(bad.c_str());
  std::remove(good.c_str());
  std::remove((dir + "/last-good.toml").c_str());
  rmdir(dir.c_str());
}
