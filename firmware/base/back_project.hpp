// Pinhole back-projection of one row of a 16-bit depth image into camera coordinates, shared by the depth
// image reader of the maintainer tools (fw::io::backProjectDepth), the UVC depth camera driver and the
// recording's frame decoder (a recording stores the camera's Z16 counts), so that a frame streamed by a
// camera, the same frame read from a file and its recording replayed give bit-identical points.
//
//   z = value * unit_mm / 1000,  x = (u - cx) z / fx,  y = (v - cy) z / fy
//
// u, v are zero-based pixel indices; a value of 0 stays z = 0 (invalid). No allocation, no state.
#pragma once

#include <cmath>
#include <cstdint>

namespace fw {

//! Metres per depth count for a depth unit in millimetres (the same rounding everywhere).
inline float depthScaleM(float unit_mm) { return unit_mm * 1e-3f; }

//! Back-projects row `v` (`width` values) into x, y, z (and the radial distance when `distance` is not null).
inline void backProjectRow(const uint16_t* depth, uint32_t width, uint32_t v, float fx, float fy, float cx, float cy,
                           float scale_m, float* x, float* y, float* z, float* distance) {
  for (uint32_t u = 0; u < width; ++u) {
    const float zz = float(depth[u]) * scale_m;
    const float xx = (float(u) - cx) * zz / fx;
    const float yy = (float(v) - cy) * zz / fy;
    z[u] = zz;
    x[u] = xx;
    y[u] = yy;
    if (distance) distance[u] = std::sqrt(xx * xx + yy * yy + zz * zz);
  }
}

//! Back-projects a whole `width` x `height` depth image (rows contiguous) into x, y, z and the radial
//! distance (`distance` may be null): the conversion a Z16 camera's frame and its recording share.
inline void backProjectImage(const uint16_t* depth, uint32_t width, uint32_t height, float fx, float fy, float cx,
                             float cy, float unit_mm, float* x, float* y, float* z, float* distance) {
  const float scale = depthScaleM(unit_mm);
  for (uint32_t v = 0; v < height; ++v) {
    const uint32_t o = v * width;
    backProjectRow(depth + o, width, v, fx, fy, cx, cy, scale, x + o, y + o, z + o, distance ? distance + o : nullptr);
  }
}

}  // namespace fw
