// Test helper: a hal::TofFrame reserved for a camera mode (the simulated camera's 200x200 unless told),
// as firmware start-up code reserves it.
#pragma once

#include <cstdlib>
#include <cstdio>
#include <memory>

#include "firmware/config/capacities.hpp"
#include "hal/tof_frame.hpp"

namespace testutil {

inline std::unique_ptr<hal::TofFrame> reservedFrame(uint16_t w = cfg::kTofWidth, uint16_t h = cfg::kTofHeight) {
  auto f = std::make_unique<hal::TofFrame>();
  if (f->reserve(w, h) != fw::Status::Ok) {
    std::fprintf(stderr, "cannot reserve a %ux%u frame\n", w, h);
    std::abort();
  }
  return f;
}

//! A depth camera's frame with no amplitude plane: a surface tilted away from the camera filling the
//! whole view, with a hand-sized bump; every pixel valid (with the background test off, the whole frame
//! is foreground). `phase` shifts the bump, for a sequence of different frames.
inline void fillTiltedScene(hal::TofFrame& f, uint16_t w, uint16_t h, uint32_t phase = 0) {
  f.width = w;
  f.height = h;
  f.has_amplitude = false;
  const float fx = 476.0f * float(w) / 640.0f, cx = float(w) / 2, cy = float(h) / 2;
  f.intrinsics = {fx, fx, cx, cy};
  for (uint32_t v = 0; v < h; ++v)
    for (uint32_t u = 0; u < w; ++u) {
      const uint32_t i = v * w + u;
      const float du = (float(u) - 0.45f * float(w) - float(phase % 50)) / (0.14f * float(w));
      const float dv = (float(v) - 0.45f * float(h)) / (0.25f * float(h));
      const float r2 = du * du + dv * dv;
      const float z = 0.55f + 0.35f * float(v) / float(h) - (r2 < 1 ? 0.15f * (1 - r2) : 0.0f);
      f.z[i] = z;
      f.x[i] = (float(u) - cx) * z / fx;
      f.y[i] = (float(v) - cy) * z / fx;
      f.distance_m[i] = z;
    }
}

}  // namespace testutil
