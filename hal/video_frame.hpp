// A webcam frame as the firmware sees it: the luma plane (8-bit grey) with its timestamps. Plain value,
// fixed size, no pointers; drivers convert their pixel format (YUYV, GREY) into it while copying out of
// the device buffer. No V4L2 types above this line.
#pragma once

#include <array>
#include <cstdint>

#include "firmware/config/capacities.hpp"

namespace hal {

inline constexpr uint32_t kMaxVideoWidth = cfg::kMaxVideoWidth;  // firmware/config/capacities.hpp
inline constexpr uint32_t kMaxVideoHeight = cfg::kMaxVideoHeight;

//! The device's pixel format the frame was converted from.
enum class VideoPixelFormat : uint8_t { Grey8 = 0, Yuyv = 1 };

struct VideoFrame {
  uint32_t width = 0, height = 0;  //!< luma is width x height, rows of `width` bytes
  VideoPixelFormat source_format = VideoPixelFormat::Grey8;
  uint8_t timestamp_monotonic = 0;  //!< 1: t_capture_ns is the device's CLOCK_MONOTONIC buffer timestamp
  uint32_t sequence = 0;            //!< the device's frame counter (gaps are dropped frames)
  int64_t t_capture_ns = 0;         //!< when the sensor captured it (CLOCK_MONOTONIC); dequeue time if unknown
  int64_t t_dequeue_ns = 0;         //!< when the driver took it from the device (CLOCK_MONOTONIC)
  std::array<uint8_t, kMaxVideoWidth * kMaxVideoHeight> luma{};
};

}  // namespace hal
