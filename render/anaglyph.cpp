#include "render/anaglyph.hpp"

#include <cmath>

namespace render {

const char* anaglyphName(AnaglyphMode m) {
  switch (m) {
    case AnaglyphMode::ColourMask: return "colour-mask";
    case AnaglyphMode::Dubois: return "dubois";
    case AnaglyphMode::LeftOnly: return "left";
    case AnaglyphMode::RightOnly: return "right";
  }
  return "?";
}

void duboisPixel(const uint8_t left[3], const uint8_t right[3], uint8_t out[3]) {
  for (int c = 0; c < 3; ++c) {
    float v = 0;
    for (int k = 0; k < 3; ++k) v += kDuboisLeft[c][k] * (left[k] / 255.0f) + kDuboisRight[c][k] * (right[k] / 255.0f);
    v = v < 0 ? 0 : (v > 1 ? 1 : v);
    out[c] = static_cast<uint8_t>(std::lround(v * 255.0f));
  }
}

}  // namespace render
