// The reference decoder (libfreenect2's CPU depth processor, compiled from the shared reference sources
// when they are present) behind a plain interface, so the tests never include its headers.
#pragma once

#include <cstddef>
#include <cstdint>

namespace kinect2_oracle {

//! True when the reference sources were found at configure time and compiled in.
bool available();
//! Decodes `raw` with the reference's per-pixel pipeline, its spatial filters off. `xtable`, `ztable`
//! (512 x 424 floats) and `lut` (2048 entries) are the reference's own table formats. `depth_mm` receives
//! 512 x 424 depths (millimetres, row 0 at the top, 0 = invalid, no range clipping), `ir` the amplitude.
bool decode(const uint8_t* p0_answer, std::size_t p0_len, const float* xtable, const float* ztable, const int16_t* lut,
            const uint8_t* raw, std::size_t raw_len, float* depth_mm, float* ir);

}  // namespace kinect2_oracle
