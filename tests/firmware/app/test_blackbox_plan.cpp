// The black box's memory follows the camera's mode (app::planBlackBox): the history holds the configured
// seconds of frames stored raw (the codec's worst case) plus the frames after the trigger, the prefix its
// background frames, within the memory cap; when the cap binds, both shrink and the seconds say what is kept.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "firmware/app/kiosk_app.hpp"

namespace {

constexpr int64_t kPeriod = cfg::kFramePeriodNs;

// Frames the history must hold for `seconds`: one per period, the post-trigger frames and the wrap's slack.
uint64_t framesFor(const fw::rec::BlackBoxConfig& c, double seconds) {
  return uint64_t(std::ceil(seconds * 1e9 / double(kPeriod))) + c.post_frames + 1;
}

TEST(BlackBoxPlan, TheSimulatedModeKeepsItsSecondsWithinTheDefaultCap) {
  const fw::rec::BlackBoxConfig c{};
  const uint32_t px = 200 * 200;
  const app::BlackBoxPlan p = app::planBlackBox(c, px, kPeriod, app::kDefaultBlackBoxMemoryBytes);
  EXPECT_FALSE(p.capped);
  EXPECT_FLOAT_EQ(p.seconds, c.seconds);
  EXPECT_EQ(p.frame_bytes, fw::rec::payloadBytesFor(px));
  EXPECT_GE(p.history_bytes, framesFor(c, c.seconds) * p.frame_bytes);
  EXPECT_EQ(p.prefix_bytes, uint64_t{c.prefix_frames} * p.frame_bytes);
  EXPECT_LE(p.history_bytes + p.prefix_bytes, app::kDefaultBlackBoxMemoryBytes);
}

TEST(BlackBoxPlan, MemoryGrowsWithTheModeUntilTheCapThenTheSecondsShrink) {
  const fw::rec::BlackBoxConfig c{};
  const uint64_t cap = app::kDefaultBlackBoxMemoryBytes;
  const app::BlackBoxPlan small = app::planBlackBox(c, 320 * 240, kPeriod, 4ull << 30);
  const app::BlackBoxPlan vga = app::planBlackBox(c, 640 * 480, kPeriod, 4ull << 30);
  // Uncapped, the memory is the mode's: four times the pixels, about four times the bytes.
  EXPECT_FALSE(small.capped);
  EXPECT_FALSE(vga.capped);
  EXPECT_NEAR(double(vga.history_bytes) / double(small.history_bytes), 4.0, 0.01);
  EXPECT_FLOAT_EQ(vga.seconds, c.seconds);
  // 640x480 under the default cap: cut to it, fewer seconds, still consistent with the bytes reserved.
  const app::BlackBoxPlan cut = app::planBlackBox(c, 640 * 480, kPeriod, cap);
  EXPECT_TRUE(cut.capped);
  EXPECT_LE(cut.history_bytes + cut.prefix_bytes, cap);
  EXPECT_GT(cut.seconds, 0.0f);
  EXPECT_LT(cut.seconds, c.seconds);
  EXPECT_GE(cut.history_bytes, framesFor(c, cut.seconds) * cut.frame_bytes - cut.frame_bytes);
  // The ceiling mode with a cap large enough keeps the full seconds.
  const app::BlackBoxPlan hd = app::planBlackBox(c, cfg::kMaxFramePixels, kPeriod, 8ull << 30);
  EXPECT_FALSE(hd.capped);
  EXPECT_FLOAT_EQ(hd.seconds, c.seconds);
  // A cap below two frames still leaves a history the black box accepts (at least one raw frame).
  const app::BlackBoxPlan tiny = app::planBlackBox(c, cfg::kMaxFramePixels, kPeriod, 16ull << 20);
  EXPECT_GE(tiny.history_bytes, 2 * tiny.frame_bytes);
  EXPECT_EQ(tiny.seconds, 0.0f);
}

// A camera that records its Z16 counts and infrared (4 bytes a pixel, not 20) keeps its whole seconds at
// 640x480 under the default cap, and more seconds than float planes would at the ceiling.
TEST(BlackBoxPlan, NativePlanesKeepTheSecondsAtVgaUnderTheDefaultCap) {
  const fw::rec::BlackBoxConfig c{};
  const uint64_t cap = app::kDefaultBlackBoxMemoryBytes;
  const app::BlackBoxPlan vga = app::planBlackBox(c, 640 * 480, kPeriod, cap, /*depth_counts=*/true);
  EXPECT_EQ(vga.frame_bytes, fw::rec::nativePayloadBytesFor(640 * 480));
  EXPECT_LT(vga.frame_bytes, fw::rec::payloadBytesFor(640 * 480) / 4);
  EXPECT_FALSE(vga.capped);
  EXPECT_FLOAT_EQ(vga.seconds, c.seconds);
  EXPECT_GE(vga.history_bytes, framesFor(c, c.seconds) * vga.frame_bytes);
  EXPECT_LE(vga.history_bytes + vga.prefix_bytes, cap);
  const app::BlackBoxPlan hd_float = app::planBlackBox(c, cfg::kMaxFramePixels, kPeriod, cap);
  const app::BlackBoxPlan hd = app::planBlackBox(c, cfg::kMaxFramePixels, kPeriod, cap, true);
  EXPECT_TRUE(hd.capped);
  EXPECT_LE(hd.history_bytes + hd.prefix_bytes, cap);
  EXPECT_GT(hd.seconds, 1.0f);
  EXPECT_GT(hd.seconds, hd_float.seconds);
  std::printf("default cap, native planes: 640x480 keeps %.2f s, 1280x720 %.2f s (float planes: %.2f s)\n",
              double(vga.seconds), double(hd.seconds), double(hd_float.seconds));
}

}  // namespace
