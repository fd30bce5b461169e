#include "rt_pipeline/result_hash.hpp"

#include <cstring>

namespace rt {

void ResultHash::bytes(const void* p, uint32_t n) {
  const uint8_t* b = static_cast<const uint8_t*>(p);
  for (uint32_t i = 0; i < n; ++i) {
    h_ ^= b[i];
    h_ *= 0x100000001b3ull;
  }
}

void ResultHash::f(float v) {
  uint32_t bits;
  std::memcpy(&bits, &v, 4);
  u(bits);
}

void ResultHash::box(const HandBox& b) {
  auto v3 = [&](const hal::Vec3& p) { f(p.x), f(p.y), f(p.z); };
  v3(b.centre);
  for (const auto& a : b.axes) v3(a);
  for (float e : b.extents) f(e);
  for (float e : b.eigenvalues) f(e);
  for (const auto& c : b.sphere_centres) v3(c);
  f(b.sphere_radius);
  u(b.points);
}

void ResultHash::add(const FrameResult& r) {
  u(r.seq);  // not the capture time: a paced run (wall-clock times) and an unpaced one hash alike
  const StageCounts& c = r.counts;
  for (uint32_t v : {c.input_pixels, c.valid, c.amplitude, c.background, c.cloud, c.downsample_stride, c.inliers,
                     c.clusters, c.small_clusters, c.selected})
    u(v);
  u(uint32_t(r.detected) | uint32_t(r.reason) << 8 | uint32_t(r.state) << 16 | uint32_t(r.hand) << 24);
  u(uint32_t(r.cluster_index));
  u(uint32_t(r.gated));
  box(r.raw);
  box(r.box);
  box(r.box_display);
  ++n_;
}

}  // namespace rt
