// rt::PixelStage and rt::BackgroundModel (steps 1-4): the range gate and the amplitude threshold, invalid
// pixels (NaN, infinite, zero), the background's minimum depth and margin, the down-sampling strides (first
// foreground pixel of each block, in raster order) and the adaptive point budget, the capacity checks.
// Frames are small synthetic planes built here, so every expected count follows from the layout.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "rt_pipeline/pixel_stage.hpp"

namespace {

//! A w x h frame on the image plane: x = u, y = v (so a cloud point names its pixel), z per pixel.
struct Planes {
  uint16_t w, h;
  std::vector<float> x, y, z;
  std::vector<uint16_t> amp;
  Planes(uint16_t width, uint16_t height, float depth)
      : w(width), h(height), x(size_t{width} * height), y(x.size()), z(x.size(), depth), amp(x.size(), 1000) {
    for (uint32_t i = 0; i < x.size(); ++i) {
      x[i] = float(i % w);
      y[i] = float(i / w);
    }
  }
  float& at(uint32_t u, uint32_t v) { return z[v * w + u]; }
  hal::TofFrameView view(bool with_amplitude = true) const {
    hal::TofFrameView f;
    f.x = x.data(), f.y = y.data(), f.z = z.data();
    f.amplitude = with_amplitude ? amp.data() : nullptr;
    f.width = w, f.height = h;
    return f;
  }
};

rt::PipelineParams noBackground(rt::DownsampleMode mode = rt::DownsampleMode::None) {
  rt::PipelineParams p;
  p.background = false;
  p.downsample = mode;
  return p;
}

struct Stage {
  rt::PixelStage px;
  rt::BackgroundModel bg;
  explicit Stage(uint32_t pixels = 64 * 64, uint32_t points = 64 * 64) {
    EXPECT_EQ(px.reserve(pixels, points), fw::Status::Ok);
    EXPECT_EQ(bg.reserve(pixels), fw::Status::Ok);
  }
};

TEST(PixelStage, ReserveRejectsZeroAndAboveTheCeiling) {
  rt::PixelStage px;
  EXPECT_EQ(px.reserve(0, 10), fw::Status::InvalidArg);
  EXPECT_EQ(px.reserve(10, 0), fw::Status::InvalidArg);
  EXPECT_EQ(px.reserve(cfg::kMaxFramePixels + 1, 10), fw::Status::InvalidArg);
  EXPECT_EQ(px.reserve(100, 50), fw::Status::Ok);
  EXPECT_EQ(px.maxPixels(), 100u);
  EXPECT_EQ(px.maxPoints(), 50u);
}

TEST(PixelStage, InvalidPixelsAndTheRangeGateAreCountedAndDropped) {
  Stage s;
  Planes f(8, 4, 1.0f);
  f.at(0, 0) = NAN;
  f.at(1, 0) = INFINITY;
  f.at(2, 0) = 0.0f;   // a camera's "no depth"
  f.at(3, 0) = 0.05f;  // at min_range_m: outside (the gate is z > min)
  f.at(4, 0) = 3.0f;   // at max_range_m: inside (z <= max)
  f.at(5, 0) = 3.01f;  // beyond
  rt::StageCounts c;
  ASSERT_EQ(s.px.run(f.view(), noBackground(), s.bg, c), fw::Status::Ok);
  EXPECT_EQ(c.input_pixels, 32u);
  EXPECT_EQ(c.valid, 32u - 5u);
  EXPECT_EQ(c.amplitude, c.valid);
  EXPECT_EQ(c.background, c.valid);  // no background model: every strong pixel is foreground
  EXPECT_EQ(c.cloud, c.valid);
  EXPECT_EQ(c.downsample_stride, 1u);
  for (const rt::Point& q : s.px.cloud()) {
    EXPECT_TRUE(std::isfinite(q.z));
    EXPECT_GT(q.z, 0.05f);
    EXPECT_LE(q.z, 3.0f);
  }
}

TEST(PixelStage, WeakPixelsFallBelowTheAmplitudeThresholdOnlyWhenThereIsAnAmplitudePlane) {
  Stage s;
  Planes f(8, 4, 1.0f);
  for (uint32_t i = 0; i < 10; ++i) f.amp[i] = 199;  // just below the default 200
  f.amp[10] = 200;                                   // at it: kept
  rt::StageCounts c;
  ASSERT_EQ(s.px.run(f.view(), noBackground(), s.bg, c), fw::Status::Ok);
  EXPECT_EQ(c.valid, 32u);
  EXPECT_EQ(c.amplitude, 22u);
  EXPECT_EQ(c.cloud, 22u);
  ASSERT_EQ(s.px.run(f.view(false), noBackground(), s.bg, c), fw::Status::Ok);  // a depth camera: none weak
  EXPECT_EQ(c.amplitude, 32u);
}

TEST(PixelStage, TheBackgroundIsLearnedThenOnlyNearerPixelsAreForeground) {
  Stage s;
  rt::PipelineParams p;
  p.downsample = rt::DownsampleMode::None;
  p.background_frames = 3;
  p.background_margin_m = 0.03f;
  s.bg.relearn(p.background_frames);
  Planes f(8, 8, 2.0f);
  rt::StageCounts c;
  for (int i = 0; i < 3; ++i) {
    f.at(7, 7) = 2.0f - 0.1f * float(i);  // the minimum over the learned frames is kept: 1.8
    EXPECT_EQ(s.px.run(f.view(), p, s.bg, c), fw::Status::NotReady) << i;
    EXPECT_EQ(c.background, 0u);
  }
  EXPECT_TRUE(s.bg.ready());
  EXPECT_FLOAT_EQ(s.bg.depth(7 * 8 + 7), 1.8f);
  f.at(7, 7) = 1.78f;   // nearer than its background, but within the margin
  f.at(0, 0) = 1.96f;   // nearer than 2.0 by more than the margin
  f.at(1, 0) = 1.975f;  // by less
  ASSERT_EQ(s.px.run(f.view(), p, s.bg, c), fw::Status::Ok);
  EXPECT_EQ(c.valid, 64u);
  EXPECT_EQ(c.background, 1u);
  ASSERT_EQ(c.cloud, 1u);
  EXPECT_EQ(s.px.pixelOf(0), 0u);
  // Relearning starts over; a frame of another size while learning restarts it.
  s.bg.relearn(2);
  EXPECT_FALSE(s.bg.ready());
  EXPECT_EQ(s.px.run(f.view(), p, s.bg, c), fw::Status::NotReady);
  EXPECT_EQ(s.bg.learnedFrames(), 1u);
  Planes g(4, 4, 2.0f);
  EXPECT_EQ(s.px.run(g.view(), p, s.bg, c), fw::Status::NotReady);
  EXPECT_EQ(s.bg.learnedFrames(), 1u);  // not 2: the 8 x 8 frame's minimum does not carry over
  EXPECT_EQ(s.px.run(g.view(), p, s.bg, c), fw::Status::NotReady);
  EXPECT_TRUE(s.bg.ready());
}

TEST(PixelStage, WeakPixelsNeverPullTheBackgroundNearer) {
  Stage s;
  rt::PipelineParams p;
  p.downsample = rt::DownsampleMode::None;
  p.background_frames = 1;
  s.bg.relearn(1);
  Planes f(4, 4, 2.0f);
  f.at(1, 1) = 0.5f;
  f.amp[1 * 4 + 1] = 10;  // weak: counts as very far while learning
  rt::StageCounts c;
  EXPECT_EQ(s.px.run(f.view(), p, s.bg, c), fw::Status::NotReady);
  EXPECT_TRUE(std::isinf(s.bg.depth(1 * 4 + 1)));
  EXPECT_FLOAT_EQ(s.bg.depth(0), 2.0f);
}

TEST(PixelStage, TwoByTwoKeepsTheFirstForegroundPixelOfEachBlockInRasterOrder) {
  Stage s;
  Planes f(6, 4, 1.0f);  // 3 x 2 blocks
  // Block (0,0): its first pixel invalid, so the next one in raster order within the block (1,0) is taken.
  f.at(0, 0) = NAN;
  // Block (1,0): only its bottom-right pixel valid.
  f.at(2, 0) = NAN, f.at(3, 0) = NAN, f.at(2, 1) = NAN;
  // Block (2,1): nothing valid: no point.
  f.at(4, 2) = NAN, f.at(5, 2) = NAN, f.at(4, 3) = NAN, f.at(5, 3) = NAN;
  rt::StageCounts c;
  ASSERT_EQ(s.px.run(f.view(), noBackground(rt::DownsampleMode::TwoByTwo), s.bg, c), fw::Status::Ok);
  EXPECT_EQ(c.downsample_stride, 2u);
  const auto cloud = s.px.cloud();
  ASSERT_EQ(cloud.size(), 5u);
  const uint32_t want[5] = {1, 3 + 1 * 6, 4, 2 * 6, 2 * 6 + 2};
  for (uint32_t i = 0; i < 5; ++i) {
    EXPECT_EQ(s.px.pixelOf(i), want[i]) << i;
    EXPECT_EQ(cloud[i].x, float(want[i] % 6)) << i;  // the point is that pixel's
    EXPECT_EQ(cloud[i].y, float(want[i] / 6)) << i;
  }
}

TEST(PixelStage, FixedModesRefuseACloudAboveTheReservedPointsInsteadOfDecimatingFurther) {
  Stage s(64, 10);
  Planes f(8, 8, 1.0f);
  rt::StageCounts c;
  EXPECT_EQ(s.px.run(f.view(), noBackground(), s.bg, c), fw::Status::NoSpace);  // 64 points > 10
  EXPECT_TRUE(s.px.cloud().empty());
  EXPECT_EQ(s.px.run(f.view(), noBackground(rt::DownsampleMode::TwoByTwo), s.bg, c), fw::Status::NoSpace);  // 16
  f.z.assign(f.z.size(), NAN);
  for (uint32_t i = 0; i < 10; ++i) f.z[i * 6] = 1.0f;  // 10 pixels: exactly the reservation
  EXPECT_EQ(s.px.run(f.view(), noBackground(), s.bg, c), fw::Status::Ok);
  EXPECT_EQ(c.cloud, 10u);
}

TEST(PixelStage, AdaptiveTakesTheSmallestStrideWithinThePointBudget) {
  Stage s;
  Planes f(60, 60, 1.0f);  // 3600 foreground pixels
  auto p = noBackground(rt::DownsampleMode::Adaptive);
  rt::StageCounts c;
  struct Case {
    uint32_t budget, stride, points;
  } cases[] = {
      {3600, 1, 3600},
      {3599, 2, 900 },
      {900,  2, 900 },
      {899,  3, 400 },
      {400,  3, 400 },
      {100,  6, 100 },
      {99,   7, 81  }
  };
  for (const Case& k : cases) {
    p.point_budget = k.budget;
    ASSERT_EQ(s.px.run(f.view(), p, s.bg, c), fw::Status::Ok) << k.budget;
    EXPECT_EQ(c.downsample_stride, k.stride) << k.budget;
    EXPECT_EQ(c.cloud, k.points) << k.budget;
    EXPECT_LE(c.cloud, k.budget);
    EXPECT_EQ(c.background, 3600u);
  }
}

TEST(PixelStage, AdaptiveStaysWithinTheReservedPointsWhateverTheBudget) {
  Stage s(64 * 64, 500);
  Planes f(64, 64, 1.0f);
  auto p = noBackground(rt::DownsampleMode::Adaptive);
  p.point_budget = 10'000;  // above the reservation: the reservation rules
  rt::StageCounts c;
  ASSERT_EQ(s.px.run(f.view(), p, s.bg, c), fw::Status::Ok);
  EXPECT_LE(c.cloud, 500u);
  EXPECT_EQ(c.downsample_stride, 3u);  // 4096 / 4 = 1024 > 500; 22 x 22 = 484 blocks
  EXPECT_EQ(c.cloud, 484u);
}

TEST(PixelStage, AFrameLargerThanReservedOrWithoutPlanesIsRefused) {
  Stage s(16, 16);
  Planes f(8, 4, 1.0f);
  rt::StageCounts c;
  EXPECT_EQ(s.px.run(f.view(), noBackground(), s.bg, c), fw::Status::InvalidArg);
  Planes g(4, 4, 1.0f);
  hal::TofFrameView v = g.view();
  v.z = nullptr;
  EXPECT_EQ(s.px.run(v, noBackground(), s.bg, c), fw::Status::InvalidArg);
  EXPECT_EQ(s.px.run(g.view(), noBackground(), s.bg, c), fw::Status::Ok);
}

}  // namespace
