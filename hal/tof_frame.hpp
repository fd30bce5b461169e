// The ToF depth frame as the HAL hands it to the pipeline: plain values, capacity reserved at start-up.
#pragma once

#include <cstdint>
#include <cstring>

#include "firmware/base/reserved_array.hpp"
#include "firmware/base/status.hpp"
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
  const float* distance_m = nullptr;    //!< radial distance
  const uint16_t* amplitude = nullptr;  //!< modulated-light amplitude (signal strength)
  const uint16_t* grey = nullptr;       //!< grey-value intensity (ambient + active)
  //! The camera's native depth counts (Z16), when the driver made x, y, z and distance from them through
  //! fw::backProjectImage with `depth_unit_mm` and `intrinsics`; null for a camera whose native planes are
  //! the float ones. A recording stores these counts instead of the float planes.
  const uint16_t* depth = nullptr;
  float depth_unit_mm = 0;
  uint8_t amplitude_bits = 16;  //!< 8: every amplitude value came as one byte (GREY, Y8I infrared)
  uint16_t width = 0;
  uint16_t height = 0;
  uint32_t seq = 0;          //!< sensor sequence number
  int64_t t_capture_ns = 0;  //!< CLOCK_MONOTONIC time of the exposure's middle
  TofIntrinsics intrinsics{};
};

//! Storage for one depth frame, as the drivers fill it. Its planes are reserved once at start-up from
//! the camera's mode (reserve(), up to cfg::kMaxFramePixels) and never reallocated: a frame of a
//! smaller mode fits (width * height <= capacity()), a larger one is the driver's error to report.
//! Copy-assignment copies width * height entries of each plane into the existing storage (no
//! allocation; the destination must be reserved at least as large); copy construction is deleted.
struct TofFrame {
  uint16_t width = 0;
  uint16_t height = 0;
  bool has_amplitude = true;    //!< false for a camera without an amplitude (infrared) stream
  bool has_grey = true;         //!< false for a camera without a grey-value plane
  bool has_depth = false;       //!< `depth` holds the native Z16 counts x, y, z and distance were made from
  float depth_unit_mm = 0;      //!< of `depth`
  uint8_t amplitude_bits = 16;  //!< 8 when the amplitude came as one byte per pixel
  uint32_t seq = 0;
  int64_t t_capture_ns = 0;
  TofIntrinsics intrinsics{};
  fw::ReservedArray<uint16_t> amplitude;
  fw::ReservedArray<float> distance_m;
  fw::ReservedArray<float> x;
  fw::ReservedArray<float> y;
  fw::ReservedArray<float> z;
  fw::ReservedArray<uint16_t> grey;
  fw::ReservedArray<uint16_t> depth;  //!< native depth counts (Z16), valid when has_depth

  TofFrame() = default;
  TofFrame(const TofFrame&) = delete;
  TofFrame(TofFrame&&) = delete;
  TofFrame& operator=(TofFrame&&) = delete;
  TofFrame& operator=(const TofFrame& o) {
    if (this == &o) return *this;
    const uint32_t n = o.pixels();
    FW_ASSERT(n <= o.capacity() && n <= capacity());
    width = o.width;
    height = o.height;
    has_amplitude = o.has_amplitude;
    has_grey = o.has_grey;
    has_depth = o.has_depth;
    depth_unit_mm = o.depth_unit_mm;
    amplitude_bits = o.amplitude_bits;
    seq = o.seq;
    t_capture_ns = o.t_capture_ns;
    intrinsics = o.intrinsics;
    if (n) {
      std::memcpy(amplitude.data(), o.amplitude.data(), n * sizeof(uint16_t));
      std::memcpy(distance_m.data(), o.distance_m.data(), n * sizeof(float));
      std::memcpy(x.data(), o.x.data(), n * sizeof(float));
      std::memcpy(y.data(), o.y.data(), n * sizeof(float));
      std::memcpy(z.data(), o.z.data(), n * sizeof(float));
      std::memcpy(grey.data(), o.grey.data(), n * sizeof(uint16_t));
      if (o.has_depth) std::memcpy(depth.data(), o.depth.data(), n * sizeof(uint16_t));
    }
    return *this;
  }

  //! Start-up only: reserves every plane for `w` x `h` pixels (zeroed) and sets width and height.
  //! InvalidArg for an empty mode or one above cfg::kMaxFramePixels; NoSpace when memory ran out.
  [[nodiscard]] fw::Status reserve(uint16_t w, uint16_t h) {
    const uint32_t n = uint32_t{w} * h;
    if (n == 0 || n > cfg::kMaxFramePixels) return fw::Status::InvalidArg;
    fw::ReservedArray<uint16_t>* u16[] = {&amplitude, &grey, &depth};
    fw::ReservedArray<float>* f32[] = {&distance_m, &x, &y, &z};
    for (auto* p : u16)
      if (p->reserve(n) != fw::Status::Ok) return release(), fw::Status::NoSpace;
    for (auto* p : f32)
      if (p->reserve(n) != fw::Status::Ok) return release(), fw::Status::NoSpace;
    width = w;
    height = h;
    return fw::Status::Ok;
  }
  //! Zeroes every plane and the frame's metadata but its mode (no allocation).
  void clearPlanes() {
    amplitude.clear();
    distance_m.clear();
    x.clear();
    y.clear();
    z.clear();
    grey.clear();
    depth.clear();
    seq = 0;
    t_capture_ns = 0;
    intrinsics = {};
  }
  //! Pixels each plane holds (0 before reserve()).
  uint32_t capacity() const { return static_cast<uint32_t>(z.size()); }
  //! Pixels of the frame now held.
  uint32_t pixels() const { return uint32_t{width} * height; }
  //! Bytes reserved for the planes.
  uint64_t reservedBytes() const { return uint64_t{capacity()} * (2 + 4 + 4 + 4 + 4 + 2 + 2); }

  TofFrameView view() const {
    TofFrameView v;
    v.x = x.data();
    v.y = y.data();
    v.z = z.data();
    v.distance_m = distance_m.data();
    v.amplitude = has_amplitude ? amplitude.data() : nullptr;
    v.grey = has_grey ? grey.data() : nullptr;
    v.depth = has_depth ? depth.data() : nullptr;
    v.depth_unit_mm = depth_unit_mm;
    v.amplitude_bits = amplitude_bits;
    v.width = width;
    v.height = height;
    v.seq = seq;
    v.t_capture_ns = t_capture_ns;
    v.intrinsics = intrinsics;
    return v;
  }

 private:
  void release() {
    (void)amplitude.reserve(0);
    (void)grey.reserve(0);
    (void)depth.reserve(0);
    (void)distance_m.reserve(0);
    (void)x.reserve(0);
    (void)y.reserve(0);
    (void)z.reserve(0);
    width = height = 0;
  }
};

}  // namespace hal
