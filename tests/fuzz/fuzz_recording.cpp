// Recordings (firmware/record/reader): any file opens or is refused, then yields chunks until the end chunk
// or a BadData; reading the same file twice gives the same chunks and frames (the reader keeps no state
// across files), no more chunks than the file has room for, and frames within the HAL's capacity and of the
// recording's resolution; a native frame (depth counts, format 1.2) has exactly the x, y, z and distance
// that fw::backProjectImage makes from its counts, intrinsics and depth unit (the driver's conversion).
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <vector>

#include "firmware/base/back_project.hpp"
#include "firmware/record/format.hpp"
#include "firmware/record/reader.hpp"
#include "firmware/config/capacities.hpp"
#include "tests/fuzz/fuzz_target.hpp"

namespace {

struct Trace {
  fw::Status open = fw::Status::Ok;
  fw::Status last = fw::Status::Ok;
  std::vector<uint64_t> items;  // type << 40 | offset, and a frame's seq and size
};

Trace readAll(const char* path, size_t size) {
  Trace t;
  auto reader = std::make_unique<fw::rec::RecordingReader>();
  fw::ErrorText err;
  t.open = reader->open(path, &err);
  if (t.open != fw::Status::Ok) return t;
  const hal::TofDeviceInfo& info = reader->info();
  fw::rec::ReadItem item;
  for (size_t n = 0;; ++n) {
    t.last = reader->next(item, &err);
    if (t.last != fw::Status::Ok) break;
    FUZZ_CHECK(n * fw::rec::kChunkHeaderBytes < size);
    t.items.push_back(uint64_t{item.type} << 40 | item.offset);
    if (item.type == fw::rec::kChunkFrame) {
      const hal::TofFrame& f = reader->frame();
      FUZZ_CHECK(uint32_t{f.width} * f.height <= cfg::kMaxFramePixels);
      FUZZ_CHECK(f.width == info.width && f.height == info.height);
      t.items.push_back(uint64_t{f.seq} << 32 | uint64_t{f.width} << 16 | f.height);
      if (f.has_depth) {
        FUZZ_CHECK(f.depth_unit_mm > 0.0f && f.depth_unit_mm <= 100.0f);
        static float x[cfg::kMaxFramePixels], y[cfg::kMaxFramePixels], z[cfg::kMaxFramePixels], d[cfg::kMaxFramePixels];
        const hal::TofIntrinsics& k = f.intrinsics;
        fw::backProjectImage(f.depth.data(), f.width, f.height, k.fx, k.fy, k.cx, k.cy, f.depth_unit_mm, x, y, z, d);
        const size_t px = size_t{f.width} * f.height;
        FUZZ_CHECK(std::memcmp(x, f.x.data(), px * 4) == 0 && std::memcmp(y, f.y.data(), px * 4) == 0 &&
                   std::memcmp(z, f.z.data(), px * 4) == 0 && std::memcmp(d, f.distance_m.data(), px * 4) == 0);
        t.items.push_back(uint64_t{0x4e} << 56 | (f.has_amplitude ? 1u : 0u) | uint32_t{f.amplitude_bits} << 8);
      }
    }
  }
  return t;
}

}  // namespace

FUZZ_ENTRY(fuzzRecording) {
  if (size > (4u << 20)) return 0;
  static char path[64] = "";
  if (!path[0]) {
    std::snprintf(path, sizeof path, "/tmp/backreach-fuzz-rec-%d.brec", static_cast<int>(getpid()));
  }
  FILE* f = std::fopen(path, "wb");
  if (!f) return 0;
  const bool wrote = std::fwrite(data, 1, size, f) == size;
  std::fclose(f);
  if (!wrote) return 0;
  const Trace a = readAll(path, size);
  const Trace b = readAll(path, size);
  FUZZ_CHECK(a.open == b.open && a.last == b.last && a.items == b.items);
  std::remove(path);
  return 0;
}
