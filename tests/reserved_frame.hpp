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

}  // namespace testutil
