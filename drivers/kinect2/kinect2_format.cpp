#include "drivers/kinect2/kinect2_format.hpp"

#include <cmath>
#include <cstring>

namespace kinect2 {

namespace {
float readF32(const uint8_t* p) {
  const uint32_t u = p[0] | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}
void writeF32(uint8_t* p, float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(u >> (8 * i));
}
}  // namespace

fw::Status parseDepthParams(const uint8_t* data, std::size_t len, DepthParams& out) {
  if (data == nullptr || len < kDepthParamsMinBytes) return fw::Status::InvalidArg;
  DepthParams p;
  p.fx = readF32(data + 0);
  p.fy = readF32(data + 4);
  p.cx = readF32(data + 12);
  p.cy = readF32(data + 16);
  p.k1 = readF32(data + 20);
  p.k2 = readF32(data + 24);
  p.p1 = readF32(data + 28);
  p.p2 = readF32(data + 32);
  p.k3 = readF32(data + 36);
  const float all[] = {p.fx, p.fy, p.cx, p.cy, p.k1, p.k2, p.p1, p.p2, p.k3};
  for (float v : all)
    if (!std::isfinite(v)) return fw::Status::InvalidArg;
  if (!(p.fx > 0.0f) || !(p.fy > 0.0f)) return fw::Status::InvalidArg;
  out = p;
  return fw::Status::Ok;
}

void encodeDepthParams(const DepthParams& p, uint8_t* out) {
  std::memset(out, 0, kDepthParamsBytes);
  writeF32(out + 0, p.fx);
  writeF32(out + 4, p.fy);
  writeF32(out + 12, p.cx);
  writeF32(out + 16, p.cy);
  writeF32(out + 20, p.k1);
  writeF32(out + 24, p.k2);
  writeF32(out + 28, p.p1);
  writeF32(out + 32, p.p2);
  writeF32(out + 36, p.k3);
}

uint32_t compressValue(int32_t v) {
  const bool negative = v < 0;
  const int32_t a = negative ? -v : v;
  uint32_t code;
  if (a < 256) {
    code = static_cast<uint32_t>(a);
  } else {
    // Find the segment whose range holds `a`, then the nearest step within it.
    code = 1023;
    for (uint32_t seg = 2; seg <= 7; ++seg) {
      const int32_t step = 1 << (seg - 1);
      const int32_t base = 256 + 128 * (step - 2);
      const int32_t top = base + 127 * step;
      if (a <= top + step / 2) {
        int32_t k = (a - base + step / 2) / step;
        if (k > 127) {
          code = 128u * (seg + 1);  // first code of the next segment
        } else {
          code = 128u * seg + static_cast<uint32_t>(k);
        }
        break;
      }
    }
    if (code > 1023u) code = 1023u;
  }
  if (negative && code != 0) code += 1024u;  // 1024 itself is the saturation mark, never a value
  return code;
}

}  // namespace kinect2
