// The candidate pass of one query over its block (included by voxel_knn.cpp once per instruction set,
// inside a namespace of its own: on x86-64 once as plain SSE2 and once with AVX enabled, picked at
// start-up by what the processor offers). Distances eight at a time, compared with the threshold in
// the same pass; every lane computes (dx * dx + dy * dy) + dz * dz with exactly rounded lane-wise
// operations (no contraction), so each distance, and the candidates appended (in slot order), are the
// same bit for bit whatever the instruction set, and the same as the scalar expression's.

// Bits u (0..7) set when the squared distance of slot j + u is <= t; the distances in d[0..8).
#if defined(BACKREACH_GATHER_AVX)
inline V8f splat8(float x) { return V8f{x, x, x, x, x, x, x, x}; }
inline uint32_t dist8(const float* xs, const float* ys, const float* zs, uint32_t j, const V8f& px, const V8f& py,
                      const V8f& pz, const V8f& t, float* d) {
  V8f x, y, z;
  std::memcpy(&x, xs + j, sizeof x);
  std::memcpy(&y, ys + j, sizeof y);
  std::memcpy(&z, zs + j, sizeof z);
  const V8f dx = x - px, dy = y - py, dz = z - pz;
  const V8f dd = dx * dx + dy * dy + dz * dz;
  const uint32_t bits = uint32_t(_mm256_movemask_ps(reinterpret_cast<__m256>(dd <= t)));
  if (bits != 0) std::memcpy(d, &dd, sizeof dd);
  return bits;
}
#else
inline uint32_t dist8(const float* xs, const float* ys, const float* zs, uint32_t j, const V4f& px, const V4f& py,
                      const V4f& pz, const V4f& t, float* d) {
  const V4f dx0 = load4(xs + j) - px, dy0 = load4(ys + j) - py, dz0 = load4(zs + j) - pz;
  const V4f dx1 = load4(xs + j + 4) - px, dy1 = load4(ys + j + 4) - py, dz1 = load4(zs + j + 4) - pz;
  const V4f d0 = dx0 * dx0 + dy0 * dy0 + dz0 * dz0;
  const V4f d1 = dx1 * dx1 + dy1 * dy1 + dz1 * dz1;
  const uint32_t bits = laneBits(d0 <= t) | (laneBits(d1 <= t) << 4);
  if (bits != 0) {
    std::memcpy(d, &d0, sizeof d0);
    std::memcpy(d + 4, &d1, sizeof d1);
  }
  return bits;
}
#endif

// Appends, for each cell c of the block whose box lies within t (box2[c] <= t), the slots of its run
// [begin[c], end[c]) whose squared distance to (px, py, pz) is <= t, except the query's own slot s, to
// sv / si (distance, slot), in slot order. Returns the count; *candidates grows by the distances computed.
uint32_t gather(const GatherBlock& g, float px, float py, float pz, uint32_t s, float t, float* __restrict sv,
                uint32_t* __restrict si, uint64_t* candidates) {
#if defined(BACKREACH_GATHER_AVX)
  const V8f px8 = splat8(px), py8 = splat8(py), pz8 = splat8(pz), t8 = splat8(t);
#else
  const V4f px8 = splat4(px), py8 = splat4(py), pz8 = splat4(pz), t8 = splat4(t);
#endif
  const V4f pxv = splat4(px), pyv = splat4(py), pzv = splat4(pz), tv = splat4(t);
  uint32_t cnt = 0;
  uint64_t cand = 0;
  alignas(32) float d[8];
  for (uint32_t c = 0; c < g.n; ++c) {
    if (g.box2[c] > t) continue;  // the whole cell lies beyond the threshold
    const uint32_t b = g.begin[c], len = g.end[c] - b;
    const float* __restrict xs = g.x + b;
    const float* __restrict ys = g.y + b;
    const float* __restrict zs = g.z + b;
    // The query's own slot, if in this run, is never its own neighbour.
    const uint32_t self_at = s - b;  // >= len (wrapped) when s lies outside the run
    uint32_t j = 0;
    for (; j + 8 <= len; j += 8) {
      uint32_t bits = dist8(xs, ys, zs, j, px8, py8, pz8, t8, d);
      if (bits == 0) continue;  // most groups hold no candidate under the threshold
      if (self_at - j < 8) bits &= ~(1u << (self_at - j));
      for (uint32_t u = 0; u < 8; ++u) {  // branch-free append
        sv[cnt] = d[u];
        si[cnt] = b + j + u;
        cnt += (bits >> u) & 1u;
      }
    }
    if (j + 4 <= len) {
      const V4f dx = load4(xs + j) - pxv, dy = load4(ys + j) - pyv, dz = load4(zs + j) - pzv;
      const V4f dd = dx * dx + dy * dy + dz * dz;
      uint32_t bits = laneBits(dd <= tv);
      if (bits != 0) {
        if (self_at - j < 4) bits &= ~(1u << (self_at - j));
        for (uint32_t u = 0; u < 4; ++u) {
          sv[cnt] = dd[u];
          si[cnt] = b + j + u;
          cnt += (bits >> u) & 1u;
        }
      }
      j += 4;
    }
    for (; j < len; ++j) {
      const float dx = xs[j] - px, dy = ys[j] - py, dz = zs[j] - pz;
      const float dd = dx * dx + dy * dy + dz * dz;
      sv[cnt] = dd;
      si[cnt] = b + j;
      cnt += (dd <= t && j != self_at) ? 1u : 0u;
    }
    cand += len;
  }
  *candidates += cand;
  return cnt;
}
