// The ToF depth frame as the HAL hands it to the pipeline: plain values, fixed capacity.
#pragma once

#include <array>
#include <cstdint>

#include "firmware/config/capacities.hpp"

namespace hal {

//! Pinhole intrinsics of the depth sensor (pixels). x = (u - cx) z / fx, y = (v - cy) z / fy.
struct TofIntrinsics {
  float fx = 0, fy = 0, cx = 0, cy = 0;
};

//! A read-only view of one depth frame's planes, row-major, `width * height` entries each.
//! Any plane pointer may be null when the source lacks it (a depth image has no amplitude);
//! `x`, `y`, `z` (metres, camera coordinates: x right, y down, z along the optical axis) are
//! required, and a pixel with z <= 0 or a non-finite z is invalid.
struct TofFrameView {
  const float* x = nullptr;
  const float* y = nullptr;
  const float* z = nullptr;
  const float* distance_m = nullptr;   //!< radial distance
  const uint16_t* amplitude = nullptr; //!< modulated-light amplitude (signal strength)
  const uint16_t* grey = nullptr;      //!< grey-value intensity (ambient + active)
  uint16_t width = 0;
  uint16_t height = 0;
  uint32_t seq = 0;           //!< sensor sequence number
  int64_t t_capture_ns = 0;   //!< CLOCK_MONOTONIC time of the exposure's middle
  TofIntrinsics intrinsics{};
};

//! Storage for one frame of the kiosk's ToF module (200x200), as the drivers fill it.
struct TofFrame {
  static constexpr uint32_t kMaxPixels = cfg::kTofPixels;
  uint16_t width = cfg::kTofWidth;
  uint16_t height = cfg::kTofHeight;
  uint32_t seq = 0;
  int64_t t_capture_ns = 0;
  TofIntrinsics intrinsics{};
  std::array<uint16_t, kMaxPixels> amplitude{};
  std::array<float, kMaxPixels> distance_m{};
  std::array<float, kMaxPixels> x{};
  std::array<float, kMaxPixels> y{};
  std::array<float, kMaxPixels> z{};
  std::array<uint16_t, kMaxPixels> grey{};

  TofFrameView view() const {
    TofFrameView v;
    v.x = x.data();
    v.y = y.data();
    v.z = z.data();
    v.distance_m = distance_m.data();
    v.amplitude = amplitude.data();
    v.grey = grey.data();
    v.width = width;
    v.height = height;
    v.seq = seq;
    v.t_capture_ns = t_capture_ns;
    v.intrinsics = intrinsics;
    return v;
  }
};

}  // namespace hal
