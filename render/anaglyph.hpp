// Anaglyph composition modes and Dubois' least-squares red/cyan matrices.
//
// The matrices are those published by Eric Dubois for red/cyan glasses ("A projection method to generate
// anaglyph stereo images", ICASSP 2001; the red-cyan set from his web page), applied to gamma-encoded
// 8-bit RGB as is common practice: out = clamp(ML * left + MR * right, 0, 1). Rows are output R, G, B.
#pragma once

#include <cstdint>

namespace render {

enum class AnaglyphMode : uint8_t { ColourMask, Dubois, LeftOnly, RightOnly };

const char* anaglyphName(AnaglyphMode m);

inline constexpr float kDuboisLeft[3][3] = {
    {0.437f,  0.449f,  0.164f },
    {-0.062f, -0.062f, -0.024f},
    {-0.048f, -0.050f, -0.017f}
};
inline constexpr float kDuboisRight[3][3] = {
    {-0.011f, -0.032f, -0.007f},
    {0.377f,  0.761f,  0.009f },
    {-0.026f, -0.093f, 1.234f }
};

//! The Dubois composition of one pixel on the CPU (8-bit in and out, rounded): the reference the GPU
//! pass is tested against.
void duboisPixel(const uint8_t left[3], const uint8_t right[3], uint8_t out[3]);

}  // namespace render
