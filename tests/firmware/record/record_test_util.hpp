// Shared pieces of the recording tests: synthetic frames, temporary files, the simulated live run.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/base/back_project.hpp"
#include "firmware/io/file_bytes.hpp"
#include "hal/tof_frame.hpp"

namespace rectest {

//! A small deterministic frame whose every plane depends on (index, pixel): a smooth depth ramp plus a
//! hashed ripple, so that compression works but no two frames are alike.
inline void syntheticFrame(uint32_t index, uint16_t w, uint16_t h, hal::TofFrame& f) {
  f.width = w;
  f.height = h;
  f.seq = index;
  f.t_capture_ns = int64_t{index} * 45'000'000;
  f.intrinsics = {200.5f, 201.25f, w * 0.5f, h * 0.5f};
  for (uint32_t i = 0; i < uint32_t{w} * h; ++i) {
    const uint32_t x = (i * 2654435761u) ^ (index * 40503u);
    f.z[i] = 0.4f + 0.001f * float(i % w) + 1e-6f * float(x % 1000);
    f.x[i] = 0.01f * float(int(i % w) - w / 2) * f.z[i];
    f.y[i] = 0.01f * float(int(i / w) - h / 2) * f.z[i];
    f.distance_m[i] = f.z[i] * 1.01f;
    f.amplitude[i] = uint16_t(300 + (x % 4000));
    f.grey[i] = uint16_t(x >> 7);
  }
}

//! A frame as a Z16 camera's driver makes it: depth counts (a ramp with a hashed ripple and a few zero
//! pixels), an infrared amplitude of `amp_bits` bits (0: none), no grey, x/y/z/distance by fw::backProjectImage.
inline void syntheticNativeFrame(uint32_t index, uint16_t w, uint16_t h, int amp_bits, hal::TofFrame& f) {
  f.width = w;
  f.height = h;
  f.seq = index;
  f.t_capture_ns = int64_t{index} * 33'333'333;
  f.intrinsics = {476.007f, 476.007f, w * 0.49f, h * 0.51f};
  f.has_depth = true;
  f.depth_unit_mm = 0.125f;
  f.has_grey = false;
  f.has_amplitude = amp_bits != 0;
  f.amplitude_bits = uint8_t(amp_bits == 8 ? 8 : 16);
  for (uint32_t i = 0; i < uint32_t{w} * h; ++i) {
    const uint32_t x = (i * 2654435761u) ^ (index * 40503u);
    f.depth[i] = (x % 97 == 0) ? 0 : uint16_t(3200 + 7 * (i % w) + (x % 50));
    f.amplitude[i] = amp_bits == 0 ? 0 : uint16_t(amp_bits == 8 ? (x >> 5) & 0xff : (x >> 3) & 0x3ff);
    f.grey[i] = 0;
  }
  fw::backProjectImage(f.depth.data(), w, h, f.intrinsics.fx, f.intrinsics.fy, f.intrinsics.cx, f.intrinsics.cy,
                       f.depth_unit_mm, f.x.data(), f.y.data(), f.z.data(), f.distance_m.data());
}

inline bool samePlanes(const hal::TofFrameView& a, const hal::TofFrameView& b) {
  if (a.width != b.width || a.height != b.height || a.seq != b.seq || a.t_capture_ns != b.t_capture_ns) return false;
  if (std::memcmp(&a.intrinsics, &b.intrinsics, sizeof a.intrinsics) != 0) return false;
  const size_t n = size_t{a.width} * a.height;
  auto same = [n](const void* p, const void* q, size_t e) {
    if (!p || !q) return p == q;
    return std::memcmp(p, q, n * e) == 0;
  };
  return same(a.x, b.x, 4) && same(a.y, b.y, 4) && same(a.z, b.z, 4) && same(a.distance_m, b.distance_m, 4) &&
         same(a.amplitude, b.amplitude, 2) && same(a.grey, b.grey, 2) && same(a.depth, b.depth, 2) &&
         (a.depth == nullptr || std::memcmp(&a.depth_unit_mm, &b.depth_unit_mm, 4) == 0);
}

//! A path under a fresh temporary directory, removed with everything in it at destruction.
class TempDir {
 public:
  TempDir() {
    char t[] = "/tmp/backreach-rec-XXXXXX";
    const char* d = mkdtemp(t);
    dir_ = d ? d : "/tmp";
  }
  ~TempDir() { std::system(("rm -rf '" + dir_ + "'").c_str()); }
  std::string path(const char* name) const { return dir_ + "/" + name; }
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
};

inline std::vector<uint8_t> readAll(const std::string& p) {
  std::vector<uint8_t> b;
  std::FILE* f = std::fopen(p.c_str(), "rb");
  if (!f) return b;
  uint8_t buf[65536];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) b.insert(b.end(), buf, buf + n);
  std::fclose(f);
  return b;
}

inline void writeAll(const std::string& p, const uint8_t* d, size_t n) {
  std::FILE* f = std::fopen(p.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  if (n) {
    ASSERT_EQ(std::fwrite(d, 1, n, f), n);
  }
  std::fclose(f);
}

//! Waits (bounded, 20 s) until `done()` holds.
template <class F>
bool waitFor(F done) {
  for (int i = 0; i < 20000; ++i) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return done();
}

//! Frame indices of the short simulated run the tests use: the background-free start, then a jump into
//! the hand's approach and sweep (the camera skips the frames in between, as a late reader would).
inline uint32_t simFrameIndex(uint32_t i, uint32_t background) { return i < background ? i : 130 + (i - background); }

}  // namespace rectest
