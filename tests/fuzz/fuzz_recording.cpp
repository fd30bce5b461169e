// Recordings (firmware/record/reader): any file opens or is refused, then yields chunks until the end chunk
// or a BadData; reading the same file twice gives the same chunks and frames (the reader keeps no state
// across files), no more chunks than the file has room for, and frames within the HAL's capacity and of the
// recording's resolution.
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <vector>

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
  fw::io::IoError err;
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
