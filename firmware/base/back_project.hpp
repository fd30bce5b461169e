// Pinhole back-projection of one row of a 16-bit depth image into camera coordinates, shared by the depth
// image reader of the maintainer tools (fw::io::backProjectDepth) and the UVC depth camera driver, so that
// a frame streamed by a camera and the same frame read from a file give bit-identical points.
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

}  // namespace fw
