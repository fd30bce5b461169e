// Renderer tests that need no GL: the off-axis projection maths (Kooima's matrix against plain ray-plane
// geometry), Dubois' composition reference, the Y4M writer, the stand-in scene and the overlay font.
// Suites are named Render* so that `ctest -R Render` selects them.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "render/anaglyph.hpp"
#include "render/font5x7.hpp"
#include "render/projection.hpp"
#include "render/standin.hpp"
#include "render/y4m_writer.hpp"

namespace {

using render::ScreenCorners;

// NDC of the matrix, converted to the same pixel convention as predictPixel.
bool matrixPixel(const render::Mat4& m, hal::Vec3 p, int w, int h, float* px, float* py, float* ndc_z) {
  float x = 0, y = 0, z = 0;
  if (!render::projectNdc(m, p, &x, &y, &z)) return false;
  *px = (x + 1) * 0.5f * static_cast<float>(w);
  *py = (1 - (y + 1) * 0.5f) * static_cast<float>(h);
  *ndc_z = z;
  return true;
}

TEST(RenderProjection, MatrixAgreesWithRayPlaneGeometryForManyEyes) {
  const ScreenCorners s = render::centredPanel(render::kDefaultPanelWidthM, render::kDefaultPanelHeightM);
  const hal::Vec3 eyes[] = {
      {0,     0,      -0.6f },
      {0.15f, 0.1f,   -0.5f },
      {-0.2f, -0.05f, -0.9f },
      {0.3f,  0.25f,  -0.35f}
  };
  const hal::Vec3 pts[] = {
      {0,      0,      0.4f },
      {0.1f,   -0.28f, 0.5f },
      {-0.25f, 0.1f,   0.8f },
      {0.05f,  0.05f,  -0.1f},
      {0.24f,  0.144f, 0    },
      {-0.3f,  -0.2f,  1.5f }
  };
  for (const hal::Vec3& e : eyes) {
    render::Mat4 m;
    ASSERT_EQ(render::viewProjection(s, e, {}, &m), fw::Status::Ok);
    for (const hal::Vec3& p : pts) {
      float ex = 0, ey = 0, mx = 0, my = 0, z = 0;
      ASSERT_TRUE(render::predictPixel(s, e, p, 800, 480, &ex, &ey));
      ASSERT_TRUE(matrixPixel(m, p, 800, 480, &mx, &my, &z));
      EXPECT_NEAR(mx, ex, 0.02f) << "eye " << e.x << "," << e.y << "," << e.z << " point " << p.x << "," << p.y << ","
                                 << p.z;
      EXPECT_NEAR(my, ey, 0.02f);
      EXPECT_GT(z, -1.0f);
      EXPECT_LT(z, 1.0f);
    }
  }
}

TEST(RenderProjection, PanelCornersMapToImageCornersAndDepthOrdersPoints) {
  const ScreenCorners s = render::centredPanel(0.48f, 0.288f);
  const hal::Vec3 eye{0.07f, -0.03f, -0.55f};
  render::Mat4 m;
  ASSERT_EQ(render::viewProjection(s, eye, {}, &m), fw::Status::Ok);
  float x = 0, y = 0, z = 0;
  ASSERT_TRUE(render::projectNdc(m, s.pa, &x, &y, &z));  // lower left
  EXPECT_NEAR(x, -1, 1e-4);
  EXPECT_NEAR(y, -1, 1e-4);
  ASSERT_TRUE(render::projectNdc(m, s.pb + (s.pc - s.pa), &x, &y, &z));  // upper right
  EXPECT_NEAR(x, 1, 1e-4);
  EXPECT_NEAR(y, 1, 1e-4);
  // A point farther behind the panel on the same ray gets a larger depth.
  float z_near = 0, z_far = 0;
  ASSERT_TRUE(render::projectNdc(m, eye + 1.2f * (hal::Vec3{0, 0, 0.2f} - eye), &x, &y, &z_near));
  ASSERT_TRUE(render::projectNdc(m, eye + 2.0f * (hal::Vec3{0, 0, 0.2f} - eye), &x, &y, &z_far));
  EXPECT_LT(z_near, z_far);
}

TEST(RenderProjection, CalibratedRotatedOffsetPanel) {
  // A panel 2 degrees rotated about the view axis and off-centre: the matrix still agrees with geometry.
  const float a = 2.0f * 3.14159265f / 180.0f;
  const hal::Vec3 r{std::cos(a), std::sin(a), 0}, u{-std::sin(a), std::cos(a), 0};
  ScreenCorners s;
  s.pa = hal::Vec3{0.02f, -0.01f, 0.01f} - (0.25f * r) - (0.15f * u);
  s.pb = s.pa + 0.5f * r;
  s.pc = s.pa + 0.3f * u;
  ASSERT_EQ(render::validate(s, nullptr), fw::Status::Ok);
  const hal::Vec3 eye{-0.1f, 0.12f, -0.7f};
  render::Mat4 m;
  ASSERT_EQ(render::viewProjection(s, eye, {}, &m), fw::Status::Ok);
  for (const hal::Vec3 p : {
           hal::Vec3{0.1f,  -0.2f, 0.5f},
           hal::Vec3{-0.2f, 0.1f,  0.3f}
  }) {
    float ex = 0, ey = 0, mx = 0, my = 0, z = 0;
    ASSERT_TRUE(render::predictPixel(s, eye, p, 640, 384, &ex, &ey));
    ASSERT_TRUE(matrixPixel(m, p, 640, 384, &mx, &my, &z));
    EXPECT_NEAR(mx, ex, 0.02f);
    EXPECT_NEAR(my, ey, 0.02f);
  }
}

TEST(RenderProjection, MotionParallaxMovesDeepPointsWithTheViewer) {
  // Points behind the panel move on screen in the direction the viewer moves; a point on the panel stays.
  const ScreenCorners s = render::centredPanel(0.48f, 0.288f);
  float x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  ASSERT_TRUE(render::predictPixel(s, {0, 0, -0.6f}, {0, 0, 0.5f}, 800, 480, &x0, &y0));
  ASSERT_TRUE(render::predictPixel(s, {0.1f, 0, -0.6f}, {0, 0, 0.5f}, 800, 480, &x1, &y1));
  EXPECT_GT(x1, x0 + 10);
  ASSERT_TRUE(render::predictPixel(s, {0, 0, -0.6f}, {0.1f, 0.05f, 0}, 800, 480, &x0, &y0));
  ASSERT_TRUE(render::predictPixel(s, {0.1f, 0, -0.6f}, {0.1f, 0.05f, 0}, 800, 480, &x1, &y1));
  EXPECT_NEAR(x1, x0, 1e-3);
  EXPECT_NEAR(y1, y0, 1e-3);
}

TEST(RenderProjection, RejectsBadInput) {
  const ScreenCorners s = render::centredPanel(0.48f, 0.288f);
  render::Mat4 m;
  EXPECT_EQ(render::viewProjection(s, {0, 0, 0.3f}, {}, &m), fw::Status::InvalidArg);             // behind the panel
  EXPECT_EQ(render::viewProjection(s, {0, 0, 0.0f}, {}, &m), fw::Status::InvalidArg);             // in its plane
  EXPECT_EQ(render::viewProjection(s, {0, 0, -0.6f}, {0.5f, 0.1f}, &m), fw::Status::InvalidArg);  // far < near
  ScreenCorners bad = s;
  bad.pc = bad.pa;
  fw::ErrorText why;
  EXPECT_EQ(render::validate(bad, &why), fw::Status::InvalidArg);
  ASSERT_FALSE(why.empty());
  EXPECT_NE(std::strstr(why.text, "degenerate"), nullptr);
  bad = s;
  bad.pc = bad.pa + hal::Vec3{0.1f, 0.3f, 0};  // sheared
  EXPECT_EQ(render::validate(bad, &why), fw::Status::InvalidArg);
  EXPECT_NE(std::strstr(why.text, "perpendicular"), nullptr);
  EXPECT_EQ(render::viewProjection(bad, {0, 0, -0.6f}, {}, &m), fw::Status::InvalidArg);
}

TEST(RenderAnaglyph, DuboisReferenceSeparatesTheEyes) {
  // The left image drives red almost alone, the right image green and blue: a white left eye over a black
  // right eye gives mostly red, and the reverse mostly cyan.
  const uint8_t white[3] = {255, 255, 255}, black[3] = {0, 0, 0};
  uint8_t out[3];
  render::duboisPixel(white, black, out);
  EXPECT_GT(out[0], 200);
  EXPECT_EQ(out[1], 0);
  EXPECT_EQ(out[2], 0);
  render::duboisPixel(black, white, out);
  EXPECT_EQ(out[0], 0);
  EXPECT_GT(out[1], 200);
  EXPECT_GT(out[2], 200);
  // Linear below saturation: the sum of the rows, as the matrices say.
  const uint8_t grey[3] = {100, 100, 100};
  render::duboisPixel(grey, grey, out);
  float want_g = 0;
  for (int k = 0; k < 3; ++k) want_g += (render::kDuboisLeft[1][k] + render::kDuboisRight[1][k]) * 100.0f;
  EXPECT_NEAR(out[1], want_g, 0.6f);
}

// ---- Y4M ------------------------------------------------------------------------------------------
std::string tempPath(const char* name) {
  char dir[] = "/tmp/render_test_XXXXXX";
  const char* d = mkdtemp(dir);
  return std::string(d ? d : "/tmp") + "/" + name;
}

std::vector<uint8_t> slurp(const std::string& path) {
  std::vector<uint8_t> b;
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return b;
  uint8_t buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) b.insert(b.end(), buf, buf + n);
  std::fclose(f);
  return b;
}

// BT.601 limited range back to RGB (the inverse of the writer's conversion).
void ycbcrToRgb(uint8_t y, uint8_t cb, uint8_t cr, float rgb[3]) {
  const float ey = (y - 16.0f) / 219.0f, pb = (cb - 128.0f) / 224.0f, pr = (cr - 128.0f) / 224.0f;
  rgb[0] = 255.0f * (ey + 1.402f * pr);
  rgb[2] = 255.0f * (ey + 1.772f * pb);
  rgb[1] = 255.0f * (ey - (0.299f * 1.402f * pr + 0.114f * 1.772f * pb) / 0.587f);
}

TEST(RenderY4m, FixedPointConversionIsWithinOneLevelOfBt601) {
  int worst = 0;
  for (int r = 0; r < 256; r += 15) {
    for (int g = 0; g < 256; g += 15) {
      for (int b = 0; b < 256; b += 15) {
        uint8_t y = 0, cb = 0, cr = 0;
        render::rgbToYcbcr(static_cast<uint8_t>(r), static_cast<uint8_t>(g), static_cast<uint8_t>(b), &y, &cb, &cr);
        const double ey = (0.299 * r + 0.587 * g + 0.114 * b) / 255.0;
        const double want[3] = {16 + 219 * ey, 128 + 224 * (b / 255.0 - ey) / 1.772,
                                128 + 224 * (r / 255.0 - ey) / 1.402};
        const uint8_t got[3] = {y, cb, cr};
        for (int k = 0; k < 3; ++k) worst = std::max(worst, static_cast<int>(std::lround(std::fabs(got[k] - want[k]))));
      }
    }
  }
  EXPECT_LE(worst, 1);
}

TEST(RenderY4m, FourFourFourRoundTripsColours) {
  const std::string path = tempPath("a.y4m");
  constexpr uint32_t w = 6, h = 4;
  std::vector<uint8_t> rgb(w * h * 3);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>((i * 37 + 11) % 256);
  render::Y4mWriter y4m;
  fw::ErrorText err;
  ASSERT_EQ(y4m.open(path.c_str(), w, h, 200, 9, render::Chroma::C444, &err), fw::Status::Ok) << err.text;
  ASSERT_EQ(y4m.writeFrame(rgb.data(), rgb.size(), &err), fw::Status::Ok);
  ASSERT_EQ(y4m.writeFrame(rgb.data(), rgb.size(), &err), fw::Status::Ok);
  ASSERT_EQ(y4m.close(&err), fw::Status::Ok);
  const std::vector<uint8_t> b = slurp(path);
  const std::string header = "YUV4MPEG2 W6 H4 F200:9 Ip A1:1 C444\n";
  ASSERT_GE(b.size(), header.size());
  EXPECT_EQ(std::string(b.begin(), b.begin() + header.size()), header);
  const std::size_t frame = 6 + 3 * w * h;
  ASSERT_EQ(b.size(), header.size() + 2 * frame);
  const uint8_t* f = b.data() + header.size();
  EXPECT_EQ(std::memcmp(f, "FRAME\n", 6), 0);
  const uint8_t *Y = f + 6, *Cb = Y + w * h, *Cr = Cb + w * h;
  for (std::size_t i = 0; i < w * h; ++i) {
    float back[3];
    ycbcrToRgb(Y[i], Cb[i], Cr[i], back);
    for (int c = 0; c < 3; ++c) {
      const float want = rgb[3 * i + c];
      // Out-of-gamut round trips clamp; 8-bit quantisation of three channels costs a couple of levels.
      EXPECT_NEAR(std::fmin(std::fmax(back[c], 0.0f), 255.0f), want, 3.5f) << "pixel " << i << " channel " << c;
    }
  }
}

TEST(RenderY4m, FourTwoZeroAveragesChromaOverTwoByTwoBlocks) {
  const std::string path = tempPath("b.y4m");
  constexpr uint32_t w = 4, h = 2;
  // Left block pure red, right block pure blue.
  std::vector<uint8_t> rgb(w * h * 3, 0);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) rgb[3 * (y * w + x) + (x < 2 ? 0 : 2)] = 255;
  render::Y4mWriter y4m;
  fw::ErrorText err;
  ASSERT_EQ(y4m.open(path.c_str(), w, h, 30, 1, render::Chroma::C420, &err), fw::Status::Ok);
  ASSERT_EQ(y4m.writeFrame(rgb.data(), rgb.size(), &err), fw::Status::Ok);
  ASSERT_EQ(y4m.close(&err), fw::Status::Ok);
  const std::vector<uint8_t> b = slurp(path);
  const std::string header = "YUV4MPEG2 W4 H2 F30:1 Ip A1:1 C420jpeg\n";
  ASSERT_EQ(b.size(), header.size() + 6 + w * h + 2 * (w * h / 4));
  const uint8_t* Cb = b.data() + header.size() + 6 + w * h;
  const uint8_t* Cr = Cb + 2;
  uint8_t y = 0, cb = 0, cr = 0;
  render::rgbToYcbcr(255, 0, 0, &y, &cb, &cr);
  EXPECT_EQ(Cb[0], cb);
  EXPECT_EQ(Cr[0], cr);
  EXPECT_GT(Cr[0], 200);  // red: strong Cr
  render::rgbToYcbcr(0, 0, 255, &y, &cb, &cr);
  EXPECT_EQ(Cb[1], cb);
  EXPECT_GT(Cb[1], 200);  // blue: strong Cb
}

TEST(RenderY4m, ErrorsAreClear) {
  render::Y4mWriter y4m;
  fw::ErrorText err;
  EXPECT_EQ(y4m.open("/nonexistent-dir/x.y4m", 8, 8, 1, 1, render::Chroma::C444, &err), fw::Status::IoError);
  EXPECT_NE(std::strstr(err.text, "/nonexistent-dir/x.y4m"), nullptr) << err.text;
  EXPECT_EQ(y4m.open(tempPath("c.y4m").c_str(), 7, 8, 1, 1, render::Chroma::C420, &err), fw::Status::InvalidArg);
  EXPECT_NE(std::strstr(err.text, "even"), nullptr) << err.text;
  EXPECT_EQ(y4m.open(tempPath("d.y4m").c_str(), 0, 8, 1, 1, render::Chroma::C444, &err), fw::Status::InvalidArg);
  uint8_t px[3] = {};
  EXPECT_EQ(y4m.writeFrame(px, 3, &err), fw::Status::NotReady);
  ASSERT_EQ(y4m.open(tempPath("e.y4m").c_str(), 2, 2, 1, 1, render::Chroma::C444, &err), fw::Status::Ok);
  EXPECT_EQ(y4m.writeFrame(px, 3, &err), fw::Status::InvalidArg);  // short frame
  EXPECT_EQ(y4m.close(&err), fw::Status::Ok);
}

TEST(RenderY4m, FullDiskIsReported) {
  if (access("/dev/full", W_OK) != 0) GTEST_SKIP() << "SKIPPED: /dev/full is not available here";
  render::Y4mWriter y4m;
  fw::ErrorText err;
  ASSERT_EQ(y4m.open("/dev/full", 64, 64, 1, 1, render::Chroma::C444, &err), fw::Status::Ok);
  std::vector<uint8_t> rgb(64 * 64 * 3, 128);
  fw::Status s = fw::Status::Ok;
  for (int i = 0; i < 4 && s == fw::Status::Ok; ++i) s = y4m.writeFrame(rgb.data(), rgb.size(), &err);
  if (s == fw::Status::Ok) s = y4m.close(&err);
  EXPECT_EQ(s, fw::Status::IoError);
  EXPECT_NE(std::strstr(err.text, "/dev/full"), nullptr) << err.text;
}

// ---- Stand-ins ------------------------------------------------------------------------------------
TEST(RenderStandIn, ScriptIsDeterministicAndTheHandTopplesTheWall) {
  auto a = std::make_unique<render::StandInScene>();
  auto b = std::make_unique<render::StandInScene>();
  auto sa = std::make_unique<rt::SceneSnapshot>();
  auto sb = std::make_unique<rt::SceneSnapshot>();
  uint32_t hand_frames = 0, fallen_at_start = 99, max_fallen = 0;
  for (uint32_t f = 0; f < 620; ++f) {
    a->step(sa.get());
    b->step(sb.get());
    ASSERT_EQ(sa->die_count, sb->die_count);
    for (uint32_t i = 0; i < sa->die_count; ++i) {
      ASSERT_EQ(sa->dice[i].x, sb->dice[i].x);
      ASSERT_EQ(sa->dice[i].y, sb->dice[i].y);
      ASSERT_EQ(sa->dice[i].angle, sb->dice[i].angle);
      // Never below the table, never outside the capacity's die size.
      ASSERT_GE(sa->dice[i].y, sa->table_y + 0.5f * sa->dice[i].size - 1e-4f);
    }
    hand_frames += sa->hand;
    if (f == 99) fallen_at_start = sa->dice_fallen;
    max_fallen = std::max(max_fallen, sa->dice_fallen);
    if (sa->hand) {
      EXPECT_NEAR(hal::norm(sa->hand_box.sphere_centres[0] - sa->hand_box.sphere_centres[1]), 0.11f, 1e-3f);
    }
  }
  EXPECT_EQ(sa->die_count, 24u);
  EXPECT_EQ(fallen_at_start, 0u);  // the wall stands until the hand arrives
  EXPECT_GE(max_fallen, 12u);      // and the hand knocks at least half of it over
  EXPECT_GT(hand_frames, 400u);
  EXPECT_LT(hand_frames, 460u);
}

TEST(RenderStandIn, ScriptedViewerMovesInFrontOfThePanel) {
  float min_x = 1, max_x = -1;
  for (uint32_t f = 0; f < 620; ++f) {
    const rt::EyePositions e = render::scriptedEyes(f);
    EXPECT_LT(e.left.z, -0.5f);
    EXPECT_NEAR(hal::norm(e.right - e.left), 0.064f, 1e-5f);
    min_x = std::min(min_x, e.left.x);
    max_x = std::max(max_x, e.left.x);
  }
  EXPECT_GT(max_x - min_x, 0.2f);  // enough sway to show parallax
}

TEST(RenderFont, EveryOverlayCharacterHasAGlyph) {
  const char* text = "RENDER 12.34 MS EXEC MISSES TRACKING COASTING ACQUIRED NO_HAND LOST FRAME DICE GL ERR /%:-";
  const uint8_t* unknown = render::glyph('~');
  for (const char* c = text; *c; ++c) {
    const uint8_t* g = render::glyph(*c);
    if (*c == ' ') {
      for (int r = 0; r < render::kGlyphHeight; ++r) EXPECT_EQ(g[r], 0);
    } else {
      EXPECT_NE(g, unknown) << "no glyph for '" << *c << "'";
    }
  }
  EXPECT_EQ(render::glyph('a'), render::glyph('A'));
  EXPECT_NE(render::glyph('0'), render::glyph('O'));
}

}  // namespace
