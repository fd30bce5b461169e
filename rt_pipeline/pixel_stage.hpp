// Steps 1-4 of the method on a depth frame: weak pixels, the static background, down-sampling, the cloud.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "hal/tof_frame.hpp"
#include "rt_pipeline/types.hpp"

namespace rt {

//! The static background (step 2): the minimum depth per pixel over N consecutive frames, weak pixels
//! counting as very far. Re-learnable on request; frames of another size restart the learning.
class BackgroundModel {
 public:
  static constexpr uint32_t kMaxPixels = cfg::kMaxInputPixels;
  void relearn(uint32_t frames);
  bool ready() const { return learned_ >= target_ && target_ > 0; }
  uint32_t learnedFrames() const { return learned_; }
  //! Folds one frame in (while learning). `strong` marks the pixels that passed step 1.
  void learn(const hal::TofFrameView& f, const uint8_t* strong);
  float depth(uint32_t i) const { return z_[i]; }

 private:
  std::array<float, kMaxPixels> z_{};
  uint32_t learned_ = 0;
  uint32_t target_ = cfg::kDefaultBackgroundFrames;
  uint32_t pixels_ = 0;
};

//! Runs steps 1-4 into a fixed-capacity cloud (point and source pixel per entry).
class PixelStage {
 public:
  static constexpr uint32_t kMaxPixels = cfg::kMaxInputPixels;
  //! InvalidArg for a frame larger than kMaxPixels or without x/y/z planes.
  fw::Status run(const hal::TofFrameView& f, const PipelineParams& p, BackgroundModel& bg, StageCounts& counts);
  std::span<const Point> cloud() const { return {points_.data(), n_}; }
  uint32_t pixelOf(uint32_t i) const { return pixel_[i]; }

 private:
  uint32_t sample(const hal::TofFrameView& f, uint32_t stride, uint32_t cap);
  std::array<uint8_t, kMaxPixels> mask_{};  //!< 0 invalid, 1 weak, 2 strong background, 3 foreground
  std::array<Point, cfg::kMaxPoints> points_{};
  std::array<uint32_t, cfg::kMaxPoints> pixel_{};
  uint32_t n_ = 0;
};

}  // namespace rt
