// The Kinect v2 depth sensor's data formats, as the device sends them: the raw depth frame (ten images of
// 11-bit companded samples), the depth camera parameters and the P0 phase-offset tables. Plain values and
// parsers only; no USB library and no allocation.
#pragma once

#include <cstddef>
#include <cstdint>

#include "firmware/base/status.hpp"

namespace kinect2 {

inline constexpr uint16_t kWidth = 512;
inline constexpr uint16_t kHeight = 424;
inline constexpr uint32_t kPixels = uint32_t{kWidth} * kHeight;
//! Bytes of one raw image: 512 x 424 samples of 11 bits.
inline constexpr uint32_t kImageBytes = kPixels * 11 / 8;  // 298496
//! Images in one raw frame: three phase steps for each of three modulation frequencies, and a tenth.
inline constexpr uint32_t kImagesPerFrame = 10;
inline constexpr uint32_t kFrameBytes = kImageBytes * kImagesPerFrame;
//! Bytes of one raw image row: 512 samples of 11 bits, stored as 352 little-endian 16-bit words.
inline constexpr uint32_t kRowBytes = uint32_t{kWidth} * 11 / 8;  // 704

//! Companded code of a saturated sample.
inline constexpr uint16_t kSaturatedCode = 1024;

//! The depth camera's factory parameters (the depth-parameters command's answer): intrinsics of the
//! depth image as the decoder hands it out (row 0 at the top), and the Brown distortion coefficients.
struct DepthParams {
  float fx = 0, fy = 0, cx = 0, cy = 0;
  float k1 = 0, k2 = 0, k3 = 0, p1 = 0, p2 = 0;
};
//! Bytes of the depth-parameters answer the parser needs (fx, fy, a zero, cx, cy, k1, k2, p1, p2, k3,
//! then reserved words).
inline constexpr std::size_t kDepthParamsMinBytes = 10 * 4;
//! Parses the depth-parameters answer (little-endian floats). InvalidArg when it is too short or its
//! focal lengths are not positive and finite.
[[nodiscard]] fw::Status parseDepthParams(const uint8_t* data, std::size_t len, DepthParams& out);
//! Writes `p` in the device's answer layout into `out` (kDepthParamsBytes); the emulator uses it.
inline constexpr std::size_t kDepthParamsBytes = 23 * 4;
void encodeDepthParams(const DepthParams& p, uint8_t* out);

//! The P0 tables answer: a 32-byte header, then three tables (80, 16 and 120 MHz), each 512 x 424
//! unsigned 16-bit phase offsets framed by one 16-bit word before and one after. The tables are stored
//! with row 0 at the top of the output image (the raw images run the other way, see DepthDecoder).
inline constexpr std::size_t kP0HeaderBytes = 32;
inline constexpr std::size_t kP0TableStride = (kPixels + 2) * 2;
inline constexpr std::size_t kP0TablesBytes = kP0HeaderBytes + 3 * kP0TableStride;
//! The P0 entry of table `f` (0..2) at output pixel `i` (row-major), read from an answer of at least
//! kP0TablesBytes.
inline uint16_t p0Entry(const uint8_t* answer, int f, uint32_t i) {
  const uint8_t* p = answer + kP0HeaderBytes + static_cast<std::size_t>(f) * kP0TableStride + 2 + 2 * std::size_t{i};
  return static_cast<uint16_t>(p[0] | (p[1] << 8));
}

//! Signed sample value of an 11-bit companded code: codes 0..1023 are non-negative, 1024 + c is the
//! negative of code c, 1024 itself marks saturation (decoded as 32767). Linear up to 255, then each
//! segment of 128 codes doubles the step (up to 16320).
inline int32_t expandCode(uint32_t code) {
  code &= 0x7ffu;
  if (code == kSaturatedCode) return 32767;
  const bool negative = code > 1024u;
  const uint32_t c = negative ? code - 1024u : code;
  int32_t v;
  if (c < 256u) {
    v = static_cast<int32_t>(c);
  } else {
    const uint32_t seg = c >> 7;  // 2..7
    const int32_t step = 1 << (seg - 1);
    v = 256 + 128 * (step - 2) + static_cast<int32_t>(c - 128u * seg) * step;
  }
  return negative ? -v : v;
}

//! Where the sample of raw image pixel (x, y) sits in its image: the byte of its first bit and the bit
//! offset within it. The sensor stores the two halves of the image outwards from the middle row and
//! interleaves the columns in groups of four.
inline uint32_t rawSampleBit(uint32_t x, uint32_t y) {
  const uint32_t row = y < kHeight / 2 ? y + kHeight / 2 : (kHeight - 1) - y;
  const uint32_t slot = (x >> 2) + ((x & 3u) << 7);
  return row * kRowBytes * 8 + slot * 11;
}
inline uint32_t readCode(const uint8_t* image, uint32_t bit) {
  const uint8_t* p = image + (bit >> 3);
  const uint32_t w = p[0] | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16);
  return (w >> (bit & 7u)) & 0x7ffu;
}
//! Stores an 11-bit code at `bit` of `image` (the emulator's forward model).
inline void writeCode(uint8_t* image, uint32_t bit, uint32_t code) {
  uint8_t* p = image + (bit >> 3);
  uint32_t w = p[0] | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16);
  const uint32_t s = bit & 7u;
  w = (w & ~(0x7ffu << s)) | ((code & 0x7ffu) << s);
  p[0] = static_cast<uint8_t>(w);
  p[1] = static_cast<uint8_t>(w >> 8);
  p[2] = static_cast<uint8_t>(w >> 16);
}
//! The code whose expansion is nearest to `v` (saturating at the largest magnitude).
uint32_t compressValue(int32_t v);

}  // namespace kinect2
