#include "rt_pipeline/pixel_stage.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace rt {
namespace {
enum : uint8_t { kInvalid = 0, kWeak = 1, kBackground = 2, kForeground = 3 };
}

fw::Status BackgroundModel::reserve(uint32_t max_pixels) {
  if (max_pixels == 0 || max_pixels > cfg::kMaxFramePixels) return fw::Status::InvalidArg;
  pixels_ = learned_ = 0;
  return z_.reserve(max_pixels);
}

fw::Status PixelStage::reserve(uint32_t max_pixels, uint32_t max_points) {
  n_ = 0;
  if (max_pixels == 0 || max_pixels > cfg::kMaxFramePixels || max_points == 0 || max_points > cfg::kMaxFramePixels)
    return fw::Status::InvalidArg;
  FW_TRY(mask_.reserve(max_pixels));
  FW_TRY(points_.reserve(max_points));
  return pixel_.reserve(max_points);
}

void BackgroundModel::relearn(uint32_t frames) {
  target_ = frames;
  learned_ = 0;
  pixels_ = 0;
}

void BackgroundModel::learn(const hal::TofFrameView& f, const uint8_t* mask) {
  const uint32_t n = uint32_t{f.width} * f.height;
  if (n != pixels_) {  // first frame, or the sensor mode changed: start over
    pixels_ = n;
    learned_ = 0;
  }
  if (learned_ == 0) std::fill(z_.begin(), z_.begin() + n, std::numeric_limits<float>::infinity());
  for (uint32_t i = 0; i < n; ++i) {
    // Weak and invalid pixels count as "very far": they never pull the background closer.
    if (mask[i] >= kBackground) z_[i] = std::min(z_[i], f.z[i]);
  }
  ++learned_;
}

fw::Status PixelStage::run(const hal::TofFrameView& f, const PipelineParams& p, BackgroundModel& bg, StageCounts& c) {
  n_ = 0;
  const uint32_t n = uint32_t{f.width} * f.height;
  if (n > mask_.size() || n > bg.maxPixels() || !f.x || !f.y || !f.z) return fw::Status::InvalidArg;
  c.input_pixels = n;
  uint32_t valid = 0, strong = 0;
  for (uint32_t i = 0; i < n; ++i) {
    const float z = f.z[i];
    uint8_t m = kInvalid;
    if (std::isfinite(z) && z > p.min_range_m && z <= p.max_range_m) {
      ++valid;
      m = (f.amplitude && f.amplitude[i] < p.amplitude_min) ? kWeak : kBackground;
      strong += (m == kBackground);
    }
    mask_[i] = m;
  }
  c.valid = valid;
  c.amplitude = strong;

  uint32_t fg = strong;
  if (p.background) {
    if (!bg.ready()) {
      bg.learn(f, mask_.data());
      c.background = 0;
      return fw::Status::NotReady;  // still learning: no foreground yet
    }
    fg = 0;
    for (uint32_t i = 0; i < n; ++i) {
      if (mask_[i] == kBackground && f.z[i] < bg.depth(i) - p.background_margin_m) {
        mask_[i] = kForeground;
        ++fg;
      }
    }
  } else {
    for (uint32_t i = 0; i < n; ++i)
      if (mask_[i] == kBackground) mask_[i] = kForeground;
  }
  c.background = fg;

  // Step 3: each stride x stride block contributes its first foreground pixel. Adaptive: the stride is
  // the smallest that brings the cloud under the budget (and always under the reserved capacity); the
  // fixed modes keep their stride and refuse a cloud the capacity cannot hold.
  const uint32_t cap = static_cast<uint32_t>(points_.size());
  if (p.downsample != DownsampleMode::Adaptive) {
    const uint32_t stride = p.downsample == DownsampleMode::TwoByTwo ? 2 : 1;
    const uint32_t got = sample(f, stride, cap + 1);
    c.downsample_stride = stride;
    if (got > cap) return fw::Status::NoSpace;
    n_ = got;
    c.cloud = n_;
    return fw::Status::Ok;
  }
  uint32_t stride = 1;
  const uint32_t budget = std::min(std::max(p.point_budget, 1u), cap);
  while (stride < 8 && float(fg) > float(budget) * float(stride * stride)) ++stride;
  uint32_t got = sample(f, stride, cap + 1);
  while (got > budget && stride < 16) got = sample(f, ++stride, cap + 1);
  n_ = std::min(got, budget);  // only a pathological frame at stride 16 can still exceed it
  c.cloud = n_;
  c.downsample_stride = stride;
  return fw::Status::Ok;
}

bool PixelStage::foreground(uint32_t i) const { return i < mask_.size() && mask_[i] == kForeground; }

uint32_t PixelStage::sample(const hal::TofFrameView& f, uint32_t stride, uint32_t cap) {
  uint32_t n = 0;
  const uint32_t w = f.width, h = f.height;
  for (uint32_t by = 0; by < h; by += stride) {
    for (uint32_t bx = 0; bx < w; bx += stride) {
      // First foreground pixel of the block, in raster order.
      bool found = false;
      for (uint32_t v = by; v < std::min(by + stride, h) && !found; ++v) {
        for (uint32_t u = bx; u < std::min(bx + stride, w); ++u) {
          const uint32_t i = v * w + u;
          if (mask_[i] != kForeground) continue;
          if (n < points_.size()) {
            points_[n] = {f.x[i], f.y[i], f.z[i]};
            pixel_[n] = i;
          }
          ++n;
          found = true;
          break;
        }
      }
      if (n >= cap) return n;
    }
  }
  return n;
}

}  // namespace rt
