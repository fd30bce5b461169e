// The candidate pass of one query over its block (included by voxel_knn.cpp once per instruction set,
// inside a namespace of its own: on x86-64 as plain SSE2, with AVX and with AVX2, picked at start-up by
// what the processor offers). Distances eight at a time, compared with the threshold in
// the same pass; every lane computes (dx * dx + dy * dy) + dz * dz with exactly rounded lane-wise
// operations (no contraction), so each distance, and the candidates appended (in slot order), are the
// same bit for bit whatever the instruction set, and the same as the scalar expression's.

// Bits u (0..7) set when the squared distance of slot j + u is <= t; the distances in d[0..8).
#if defined(BACKREACH_GATHER_AVX) || defined(BACKREACH_GATHER_AVX2)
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
#if defined(BACKREACH_GATHER_AVX) || defined(BACKREACH_GATHER_AVX2)
  const V8f px8 = splat8(px), py8 = splat8(py), pz8 = splat8(pz), t8 = splat8(t);
#else
  const V4f px8 = splat4(px), py8 = splat4(py), pz8 = splat4(pz), t8 = splat4(t);
#endif
#if !defined(BACKREACH_GATHER_AVX2)
  const V4f pxv = splat4(px), pyv = splat4(py), pzv = splat4(pz), tv = splat4(t);
  alignas(32) float d[8];
#endif
  uint32_t cnt = 0;
  uint64_t cand = 0;
  for (uint32_t c = 0; c < g.n; ++c) {
    if (g.box2[c] > t) continue;  // the whole cell lies beyond the threshold
    const uint32_t b = g.begin[c], len = g.end[c] - b;
    const float* __restrict xs = g.x + b;
    const float* __restrict ys = g.y + b;
    const float* __restrict zs = g.z + b;
    // The query's own slot, if in this run, is never its own neighbour.
    const uint32_t self_at = s - b;  // >= len (wrapped) when s lies outside the run
    uint32_t j = 0;
#if defined(BACKREACH_GATHER_AVX2)
    // The lanes under the threshold moved to the front (a permutation from a table indexed by the lane
    // mask) and stored eight at a time: the same candidates in the same order as the lane-by-lane append.
    // The run's last group, when shorter, is read whole with the lanes past the run masked off (the
    // coordinate arrays have eight slots of slack at the end).
    const __m256i base = _mm256_add_epi32(_mm256_set1_epi32(int32_t(b)), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
    for (; j < len; j += 8) {
      V8f x, y, z;
      std::memcpy(&x, xs + j, sizeof x);
      std::memcpy(&y, ys + j, sizeof y);
      std::memcpy(&z, zs + j, sizeof z);
      const V8f dx = x - px8, dy = y - py8, dz = z - pz8;
      const V8f dd = dx * dx + dy * dy + dz * dz;
      uint32_t bits = uint32_t(_mm256_movemask_ps(reinterpret_cast<__m256>(dd <= t8)));
      if (bits == 0) continue;  // most groups hold no candidate under the threshold
      if (len - j < 8) bits &= (1u << (len - j)) - 1u;
      if (self_at - j < 8) bits &= ~(1u << (self_at - j));
      const __m256i perm = _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&kCompress8[bits])));
      _mm256_storeu_ps(sv + cnt, _mm256_permutevar8x32_ps(reinterpret_cast<__m256>(dd), perm));
      const __m256i ids = _mm256_add_epi32(base, _mm256_set1_epi32(int32_t(j)));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(si + cnt), _mm256_permutevar8x32_epi32(ids, perm));
      cnt += uint32_t(__builtin_popcount(bits));
    }
#else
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
#endif
    cand += len;
  }
  *candidates += cand;
  return cnt;
}

#if defined(BACKREACH_GATHER_AVX2)
// Eight lanes of sv[q..q+8) <= t as bits; lanes at or past cnt masked off (the arrays have slack).
inline uint32_t under8(const float* sv, uint32_t q, uint32_t cnt, const V8f& t) {
  V8f v;
  std::memcpy(&v, sv + q, sizeof v);
  uint32_t bits = uint32_t(_mm256_movemask_ps(reinterpret_cast<__m256>(v <= t)));
  if (cnt - q < 8) bits &= (1u << (cnt - q)) - 1u;
  return bits;
}
#endif

// The candidates with sv[q] <= t2, in order: their count (keep false) or their count after moving them
// to the front in place (keep true).
inline uint32_t cutUnder(float* __restrict sv, uint32_t* __restrict si, uint32_t cnt, float t2, bool keep) {
  uint32_t c2 = 0;
#if defined(BACKREACH_GATHER_AVX2)
  const V8f t8 = splat8(t2);
  if (!keep) {
    for (uint32_t q = 0; q < cnt; q += 8) c2 += uint32_t(__builtin_popcount(under8(sv, q, cnt, t8)));
    return c2;
  }
  for (uint32_t q = 0; q < cnt; q += 8) {
    // In place: the eight lanes are loaded before the front (c2 <= q) is written.
    const uint32_t bits = under8(sv, q, cnt, t8);
    const __m256i perm = _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&kCompress8[bits])));
    const __m256 v = _mm256_loadu_ps(sv + q);
    const __m256i id = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(si + q));
    _mm256_storeu_ps(sv + c2, _mm256_permutevar8x32_ps(v, perm));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(si + c2), _mm256_permutevar8x32_epi32(id, perm));
    c2 += uint32_t(__builtin_popcount(bits));
  }
#else
  if (!keep) {
    for (uint32_t q = 0; q < cnt; ++q) c2 += sv[q] <= t2 ? 1u : 0u;
    return c2;
  }
  for (uint32_t q = 0; q < cnt; ++q) {
    const float v = sv[q];
    const uint32_t id = si[q];
    sv[c2] = v;
    si[c2] = id;
    c2 += v <= t2 ? 1u : 0u;
  }
#endif
  return c2;
}

// The largest of v[0..n) (n >= 1, no NaN) and the position of its first occurrence.
inline float largest(const float* v, uint32_t n, uint32_t* at) {
#if defined(BACKREACH_GATHER_AVX2)
  // Eight lanes at a time; lanes past n read as -inf (the arrays have slack).
  const __m256 ninf = _mm256_set1_ps(-kInf);
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  auto group = [&](uint32_t q) {
    const __m256 live = _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_set1_epi32(int32_t(n - q)), lane));
    return _mm256_blendv_ps(ninf, _mm256_loadu_ps(v + q), live);
  };
  __m256 m = group(0);
  for (uint32_t q = 8; q < n; q += 8) m = _mm256_max_ps(m, group(q));
  __m128 h = _mm_max_ps(_mm256_castps256_ps128(m), _mm256_extractf128_ps(m, 1));
  h = _mm_max_ps(h, _mm_shuffle_ps(h, h, _MM_SHUFFLE(1, 0, 3, 2)));
  h = _mm_max_ps(h, _mm_shuffle_ps(h, h, _MM_SHUFFLE(2, 3, 0, 1)));
  const float worst = _mm_cvtss_f32(h);
  const __m256 w8 = _mm256_set1_ps(worst);
  for (uint32_t q = 0;; q += 8) {
    const uint32_t bits = uint32_t(_mm256_movemask_ps(_mm256_cmp_ps(group(q), w8, _CMP_EQ_OQ)));
    if (bits != 0) {
      *at = q + uint32_t(__builtin_ctz(bits));
      return worst;
    }
  }
#else
  const float worst = maxOf(v, n);
  uint32_t q = 0;
  while (v[q] != worst) ++q;
  *at = q;
  return worst;
#endif
}

// Keeps the k nearest of the cnt >= k candidates (sv, si) under the threshold t, in sv / si[0..k);
// returns the k-th distance. packed: cnt words of scratch.
float selectK(float* __restrict sv, uint32_t* __restrict si, uint32_t cnt, uint32_t k, float t, uint64_t* packed) {
  // Tighten the threshold on the few that passed: the count under a radius grows at most with its cube
  // (a volume; a surface grows slower), so this cut keeps about k + 2 and never fewer than k on a
  // surface. A cut that keeps fewer than k is not taken. Branch-free, in place.
  for (int pass = 0; pass < 2 && cnt > k + 3; ++pass) {
    const float x = float(k + 2) / float(cnt);
    const float t2 = t * 0.5f * (x + std::sqrt(x));  // about x^(2/3), without a cube root
    if (cutUnder(sv, si, cnt, t2, false) < k) break;
    cnt = cutUnder(sv, si, cnt, t2, true);
    t = t2;
  }
  if (cnt - k <= 8) {
    // A few too many: drop the largest one at a time (the first of the largest).
    for (; cnt > k; --cnt) {
      uint32_t at = 0;
      largest(sv, cnt, &at);
      sv[at] = sv[cnt - 1];
      si[at] = si[cnt - 1];
    }
  } else {
    // Squared distances are non-negative, so their bit patterns order as integers: select on
    // (distance, candidate) packed in one word, ties broken by candidate position.
    for (uint32_t q = 0; q < cnt; ++q) packed[q] = (uint64_t(std::bit_cast<uint32_t>(sv[q])) << 32) | si[q];
    std::nth_element(packed, packed + (k - 1), packed + cnt);
    for (uint32_t q = 0; q < k; ++q) {
      sv[q] = std::bit_cast<float>(uint32_t(packed[q] >> 32));
      si[q] = uint32_t(packed[q]);
    }
  }
  uint32_t at = 0;
  return largest(sv, k, &at);
}
