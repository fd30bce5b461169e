// Plain image value types for the fw::io image readers and writers (PGM, PNG, depth images).
// Row-major, no padding between rows; host tools only (heap-backed).
#pragma once

#include <cstdint>
#include <vector>

namespace fw::io {

//! Largest width or height the image readers accept and the writers produce.
inline constexpr uint32_t kMaxImageSide = 16384;

//! 8-bit grey: pixels.size() == width * height.
struct Image8 {
  uint32_t width = 0, height = 0;
  std::vector<uint8_t> pixels;
};

//! Up to 16-bit grey (depth in mm for depth images, 0 = invalid). `maxval` is the largest value the
//! format allows (PGM maxval, 255 or 65535 for PNG); writers treat 0 as 65535.
struct Image16 {
  uint32_t width = 0, height = 0;
  uint32_t maxval = 0;
  std::vector<uint16_t> pixels;
};

//! 8-bit RGB, interleaved R, G, B: pixels.size() == 3 * width * height.
struct ImageRgb8 {
  uint32_t width = 0, height = 0;
  std::vector<uint8_t> pixels;
};

}  // namespace fw::io
