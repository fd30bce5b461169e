// Helpers shared by the renderer's GL tests: readback into vectors, PNG decoding of golden images
// (libspng, 8-bit RGB), image comparison with a tolerance, and detection of user-mode emulation.
#pragma once

#include <spng.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace rtest {

//! True when this aarch64 binary runs under user-mode emulation on a foreign host (qemu-user passes the
//! host's /proc/cpuinfo through, and an arm64 kernel always writes "CPU implementer" lines). Always false
//! on other architectures.
inline bool underUserEmulation() {
#if defined(__aarch64__)
  std::FILE* f = std::fopen("/proc/cpuinfo", "r");
  if (f == nullptr) return false;
  char line[256];
  bool arm = false, foreign = false;
  while (std::fgets(line, sizeof line, f) != nullptr) {
    if (std::strncmp(line, "CPU implementer", 15) == 0) arm = true;
    if (std::strncmp(line, "vendor_id", 9) == 0) foreign = true;  // x86 hosts
  }
  std::fclose(f);
  return foreign || !arm;
#else
  return false;
#endif
}

//! Decodes an 8-bit RGB(A) PNG file into RGB; false (and `why`) on failure.
inline bool readPngRgb(const std::string& path, uint32_t* w, uint32_t* h, std::vector<uint8_t>* rgb, std::string* why) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) {
    *why = path + ": cannot open";
    return false;
  }
  spng_ctx* ctx = spng_ctx_new(0);
  spng_set_png_file(ctx, f);
  spng_ihdr ihdr{};
  bool ok = spng_get_ihdr(ctx, &ihdr) == 0;
  std::size_t size = 0;
  ok = ok && spng_decoded_image_size(ctx, SPNG_FMT_RGB8, &size) == 0;
  if (ok) {
    rgb->assign(size, 0);
    ok = spng_decode_image(ctx, rgb->data(), size, SPNG_FMT_RGB8, 0) == 0;
  }
  spng_ctx_free(ctx);
  std::fclose(f);
  if (!ok) {
    *why = path + ": not a decodable PNG";
    return false;
  }
  *w = ihdr.width;
  *h = ihdr.height;
  return true;
}

struct Diff {
  uint64_t differing = 0;  //!< pixels where some channel differs by more than the per-channel tolerance
  double mean_abs = 0;     //!< mean absolute difference over all channels
  int max_abs = 0;
};

inline Diff compare(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b, int channel_tol) {
  Diff d;
  const std::size_t n = a.size() < b.size() ? a.size() : b.size();
  uint64_t sum = 0;
  for (std::size_t i = 0; i + 2 < n; i += 3) {
    bool differ = false;
    for (int c = 0; c < 3; ++c) {
      const int e = std::abs(int(a[i + c]) - int(b[i + c]));
      sum += static_cast<uint64_t>(e);
      if (e > d.max_abs) d.max_abs = e;
      differ = differ || e > channel_tol;
    }
    d.differing += differ;
  }
  d.mean_abs = n ? static_cast<double>(sum) / static_cast<double>(n) : 0;
  return d;
}

}  // namespace rtest
