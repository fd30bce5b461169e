// Small hand-written PRNG for the simulated sensors: the same (seed, frame index) gives the same stream on every
// run and toolchain, which std::random's distributions do not promise (their algorithms are unspecified).
#pragma once

#include <cstdint>

namespace drv::sim {

//! splitmix64's finaliser: a strong 64-bit mix, used to derive per-frame seeds.
constexpr uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

//! The seed of frame `frame_index`'s noise stream: frames are independent of each other and of render order.
constexpr uint64_t frameSeed(uint64_t seed, uint64_t frame_index) {
  return mix64(mix64(seed ^ 0x6a09e667f3bcc909ull) + frame_index * 0x9e3779b97f4a7c15ull);
}

//! splitmix64 as a sequential generator: one add and one mix per 64 bits, plenty for sensor noise.
class SplitMix64 {
 public:
  explicit constexpr SplitMix64(uint64_t seed) : state_(seed) {}

  //! The next 64 random bits.
  constexpr uint64_t next() {
    state_ += 0x9e3779b97f4a7c15ull;
    return mix64(state_);
  }

  //! Uniform in [0, 1) with 24 bits of resolution (exact in float).
  float uniform() { return static_cast<float>(next() >> 40) * (1.0f / 16777216.0f); }

  //! Approximately standard normal: the sum of four 16-bit uniforms (Irwin-Hall, variance 1/3) rescaled to
  //! unit variance. Tails end at +-3.46 sigma, which is fine for sensor noise and needs no log/cos per pixel.
  float gauss() {
    const uint64_t r = next();
    const uint32_t s = static_cast<uint32_t>(r & 0xffffu) + static_cast<uint32_t>((r >> 16) & 0xffffu) +
                       static_cast<uint32_t>((r >> 32) & 0xffffu) + static_cast<uint32_t>(r >> 48);
    // s / 65536 is in [0, 4) with mean ~2; sqrt(3) restores unit variance.
    return (static_cast<float>(s) * (1.0f / 65536.0f) - 2.0f) * 1.7320508f;
  }

 private:
  uint64_t state_;
};

}  // namespace drv::sim
