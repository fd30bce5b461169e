// Steps 1-4 of the method on a depth frame: weak pixels, the static background, down-sampling, the cloud.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "firmware/base/reserved_array.hpp"
#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "hal/tof_frame.hpp"
#include "rt_pipeline/types.hpp"

namespace rt {

//! The static background (step 2): the minimum depth per pixel over N consecutive frames, weak pixels
//! counting as very far. Re-learnable on request; frames of another size restart the learning.
class BackgroundModel {
 public:
  //! Start-up only: the background of frames of up to `max_pixels` pixels (cfg::kMaxFramePixels at most).
  fw::Status reserve(uint32_t max_pixels);
  uint32_t maxPixels() const { return static_cast<uint32_t>(z_.size()); }
  void relearn(uint32_t frames);
  bool ready() const { return learned_ >= target_ && target_ > 0; }
  uint32_t learnedFrames() const { return learned_; }
  //! Folds one frame in (while learning). `strong` marks the pixels that passed step 1. The frame fits
  //! maxPixels() (the pixel stage checks).
  void learn(const hal::TofFrameView& f, const uint8_t* strong);
  float depth(uint32_t i) const { return z_[i]; }

 private:
  fw::ReservedArray<float> z_;
  uint32_t learned_ = 0;
  uint32_t target_ = cfg::kDefaultBackgroundFrames;
  uint32_t pixels_ = 0;
};

//! Runs steps 1-4 into a cloud of reserved capacity (point and source pixel per entry).
//!
//! Step 3 by mode: `none` keeps every foreground pixel and `2x2` the first of each 2x2 block; a frame
//! whose cloud would exceed the reserved points is refused (NoSpace), never silently decimated further.
//! `adaptive` takes the smallest stride whose cloud fits the point budget (and the reserved points), so
//! that any frame, a whole frame in the foreground included, reaches the neighbour search within it.
class PixelStage {
 public:
  //! Start-up only: frames of up to `max_pixels` pixels, clouds of up to `max_points` points (both
  //! cfg::kMaxFramePixels at most). InvalidArg out of range, NoSpace when memory ran out.
  fw::Status reserve(uint32_t max_pixels, uint32_t max_points);
  uint32_t maxPixels() const { return static_cast<uint32_t>(mask_.size()); }
  uint32_t maxPoints() const { return static_cast<uint32_t>(points_.size()); }
  //! InvalidArg for a frame larger than maxPixels() or without x/y/z planes; NoSpace for a `none` or `2x2`
  //! cloud above maxPoints(); NotReady while the background is learned.
  fw::Status run(const hal::TofFrameView& f, const PipelineParams& p, BackgroundModel& bg, StageCounts& counts);
  std::span<const Point> cloud() const { return {points_.data(), n_}; }
  uint32_t pixelOf(uint32_t i) const { return pixel_[i]; }
  //! Whether pixel `i` of the last frame is foreground (steps 1-2, before the down-sampling kept some).
  bool foreground(uint32_t i) const;

 private:
  uint32_t sample(const hal::TofFrameView& f, uint32_t stride, uint32_t cap);
  fw::ReservedArray<uint8_t> mask_;  //!< 0 invalid, 1 weak, 2 strong background, 3 foreground
  fw::ReservedArray<Point> points_;
  fw::ReservedArray<uint32_t> pixel_;
  uint32_t n_ = 0;
};

}  // namespace rt
