#include "rt_pipeline/outlier_filter.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
#elif defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "firmware/base/fw_assert.hpp"

namespace rt {
namespace {

constexpr uint32_t kLanes = 8;  // points sorted side by side (vector lanes)
// Four float lanes (GCC vector extension: SSE on x86-64, NEON on arm64).
using F4 = float __attribute__((vector_size(16)));

// Batcher's odd-even merge sort network for n (a power of two) elements: the compare-exchange pairs,
// in order. Branch-free, so lists of several points run through it together in vector lanes.
// The lists hold k <= n entries; ranks k .. n-1 stand for +inf padding. A compare-exchange that
// touches a padded rank is left out (and the padding never stored): the padding lies above every
// distance (finite, never NaN), so such a compare-exchange would leave the lower rank's value and +inf
// where they are, and the padding would stay at the top ranks; the sorted ranks below k are the same.
uint32_t buildNetwork(uint32_t n, uint32_t k, std::array<std::array<uint8_t, 2>, OutlierFilter::kMaxNetwork>& out) {
  uint32_t m = 0;
  for (uint32_t p = 1; p < n; p <<= 1)
    for (uint32_t d = p; d >= 1; d >>= 1)
      for (uint32_t j = d % p; j + d < n; j += 2 * d)
        for (uint32_t i = 0; i < std::min(d, n - j - d); ++i)
          if ((i + j) / (2 * p) == (i + j + d) / (2 * p) && i + j + d < k) {
            FW_ASSERT(m < out.size());
            out[m++] = {uint8_t(i + j), uint8_t(i + j + d)};
          }
  return m;
}

// The network over kLanes lists side by side (buf[rank][lane]). Each compare-exchange is lane by lane
// lo = x < y ? x : y, hi = x < y ? y : x (exactly minps(x, y) / maxps(y, x) on x86-64, NaN included).
using Buf = float[cfg::kMaxK][kLanes];
using Pair = std::array<uint8_t, 2>;
void network(Buf& buf, const Pair* net, uint32_t size) {
  for (uint32_t c = 0; c < size; ++c) {
    float* a = buf[net[c][0]];
    float* b = buf[net[c][1]];
    for (uint32_t h = 0; h < kLanes; h += 4) {
      F4 x, y;
      std::memcpy(&x, a + h, sizeof x);
      std::memcpy(&y, b + h, sizeof y);
#if defined(__SSE2__)
      // minps(x, y) is x < y ? x : y and maxps(y, x) is y > x ? y : x, lane by lane, exactly (NaN
      // included): the same as the generic line below, in two instructions instead of a mask and blends.
      const F4 lo = reinterpret_cast<F4>(_mm_min_ps(reinterpret_cast<__m128>(x), reinterpret_cast<__m128>(y)));
      const F4 hi = reinterpret_cast<F4>(_mm_max_ps(reinterpret_cast<__m128>(y), reinterpret_cast<__m128>(x)));
#else
      const F4 lo = x < y ? x : y, hi = x < y ? y : x;
#endif
      std::memcpy(a + h, &lo, sizeof lo);
      std::memcpy(b + h, &hi, sizeof hi);
    }
  }
}
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
// The same compare-exchanges eight lanes at a time (AVX, chosen at start-up when the processor has it).
__attribute__((target("avx"))) void networkAvx(Buf& buf, const Pair* net, uint32_t size) {
  for (uint32_t c = 0; c < size; ++c) {
    float* a = buf[net[c][0]];
    float* b = buf[net[c][1]];
    const __m256 x = _mm256_loadu_ps(a), y = _mm256_loadu_ps(b);
    _mm256_storeu_ps(a, _mm256_min_ps(x, y));
    _mm256_storeu_ps(b, _mm256_max_ps(y, x));
  }
}
#endif
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
// acc[l] += sqrt(double(buf[j][l])) for j = k0 .. k-1 in that order, four lanes of doubles at a time:
// each lane the same exactly rounded conversion, square root and sums as the loop in distances().
__attribute__((target("avx"))) void accumulateAvx(const Buf& buf, uint32_t k0, uint32_t k, double* acc) {
  __m256d a0 = _mm256_setzero_pd(), a1 = _mm256_setzero_pd();
  for (uint32_t j = k0; j < k; ++j) {
    const __m256 v = _mm256_loadu_ps(buf[j]);
    a0 = _mm256_add_pd(a0, _mm256_sqrt_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(v))));
    a1 = _mm256_add_pd(a1, _mm256_sqrt_pd(_mm256_cvtps_pd(_mm256_extractf128_ps(v, 1))));
  }
  _mm256_storeu_pd(acc, a0);
  _mm256_storeu_pd(acc + 4, a1);
}
#endif
void accumulate(const Buf& buf, uint32_t k0, uint32_t k, double* acc) {
  for (uint32_t l = 0; l < kLanes; ++l) acc[l] = 0;
  for (uint32_t j = k0; j < k; ++j)
    for (uint32_t l = 0; l < kLanes; ++l) acc[l] += std::sqrt(double(buf[j][l]));
}
using AccumulateFn = void (*)(const Buf&, uint32_t, uint32_t, double*);
AccumulateFn pickAccumulate() {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
  if (__builtin_cpu_supports("avx")) return &accumulateAvx;
#endif
  return &accumulate;
}
const AccumulateFn kAccumulate = pickAccumulate();  // the same sums either way

// buf[j][l] = rows[l][j] for j < k (the ranks at or above k are never read: the network leaves the
// padding out, see buildNetwork).
void loadLists(Buf& buf, const float* const* rows, uint32_t k) {
  for (uint32_t l = 0; l < kLanes; ++l)
    for (uint32_t j = 0; j < k; ++j) buf[j][l] = rows[l][j];
}
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
// The same, eight ranks of the eight lists at a time by an 8 x 8 transpose (data movement only).
__attribute__((target("avx"))) void loadListsAvx(Buf& buf, const float* const* rows, uint32_t k) {
  uint32_t j = 0;
  for (; j + 8 <= k; j += 8) {
    __m256 r[8];
    for (uint32_t l = 0; l < kLanes; ++l) r[l] = _mm256_loadu_ps(rows[l] + j);
    const __m256 t0 = _mm256_unpacklo_ps(r[0], r[1]), t1 = _mm256_unpackhi_ps(r[0], r[1]);
    const __m256 t2 = _mm256_unpacklo_ps(r[2], r[3]), t3 = _mm256_unpackhi_ps(r[2], r[3]);
    const __m256 t4 = _mm256_unpacklo_ps(r[4], r[5]), t5 = _mm256_unpackhi_ps(r[4], r[5]);
    const __m256 t6 = _mm256_unpacklo_ps(r[6], r[7]), t7 = _mm256_unpackhi_ps(r[6], r[7]);
    const __m256 s0 = _mm256_shuffle_ps(t0, t2, 0x44), s1 = _mm256_shuffle_ps(t0, t2, 0xEE);
    const __m256 s2 = _mm256_shuffle_ps(t1, t3, 0x44), s3 = _mm256_shuffle_ps(t1, t3, 0xEE);
    const __m256 s4 = _mm256_shuffle_ps(t4, t6, 0x44), s5 = _mm256_shuffle_ps(t4, t6, 0xEE);
    const __m256 s6 = _mm256_shuffle_ps(t5, t7, 0x44), s7 = _mm256_shuffle_ps(t5, t7, 0xEE);
    _mm256_storeu_ps(buf[j + 0], _mm256_permute2f128_ps(s0, s4, 0x20));
    _mm256_storeu_ps(buf[j + 1], _mm256_permute2f128_ps(s1, s5, 0x20));
    _mm256_storeu_ps(buf[j + 2], _mm256_permute2f128_ps(s2, s6, 0x20));
    _mm256_storeu_ps(buf[j + 3], _mm256_permute2f128_ps(s3, s7, 0x20));
    _mm256_storeu_ps(buf[j + 4], _mm256_permute2f128_ps(s0, s4, 0x31));
    _mm256_storeu_ps(buf[j + 5], _mm256_permute2f128_ps(s1, s5, 0x31));
    _mm256_storeu_ps(buf[j + 6], _mm256_permute2f128_ps(s2, s6, 0x31));
    _mm256_storeu_ps(buf[j + 7], _mm256_permute2f128_ps(s3, s7, 0x31));
  }
  for (; j < k; ++j)
    for (uint32_t l = 0; l < kLanes; ++l) buf[j][l] = rows[l][j];
}
#endif
using LoadFn = void (*)(Buf&, const float* const*, uint32_t);
LoadFn pickLoad() {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
  if (__builtin_cpu_supports("avx")) return &loadListsAvx;
#endif
  return &loadLists;
}
const LoadFn kLoadLists = pickLoad();

using NetworkFn = void (*)(Buf&, const Pair*, uint32_t);
NetworkFn pickNetwork() {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
  static_assert(kLanes == 8, "one AVX register of lanes");
  if (__builtin_cpu_supports("avx")) return &networkAvx;
#endif
  return &network;
}
const NetworkFn kNetwork = pickNetwork();  // the same results either way

}  // namespace

void OutlierFilter::keepAll(uint32_t n) {
  FW_ASSERT(n <= keep_.size());  // the owner reserved for its largest cloud
  for (uint32_t i = 0; i < n; ++i) keep_[i] = 1;
  stats_ = {};
  stats_.kept = n;
}

fw::Status OutlierFilter::reserve(uint32_t max_points) {
  if (max_points == 0 || max_points > cfg::kMaxFramePixels) return fw::Status::InvalidArg;
  FW_TRY(dist_.reserve(max_points));
  return keep_.reserve(max_points);
}

void OutlierFilter::distances(const NeighbourView& knn, uint32_t k0, uint32_t begin, uint32_t end) {
  const uint32_t k = knn.k;
  const uint32_t n = knn.size();
  const double inv = 1.0 / double(k - k0);
  if (k0 == 0) {
    // PCL's arithmetic: every neighbour's distance in double, in list order.
    for (uint32_t i = begin; i < end; ++i) {
      const auto d2 = knn.sqDistances(i);
      double s = 0;
      for (uint32_t j = 0; j < k; ++j) s += std::sqrt(double(d2[j]));
      dist_[i] = static_cast<float>(s * inv);
    }
    return;
  }
  // The lists are unordered: sort each one (a sorting network over the next power of two, its
  // padding left out, kLanes lists at a time) and average the distances of ranks k0 .. k-1.
  alignas(32) float buf[cfg::kMaxK][kLanes];
  for (uint32_t i0 = begin; i0 < end; i0 += kLanes) {
    const uint32_t lanes = std::min(kLanes, end - i0);
    const float* rows[kLanes];
    for (uint32_t l = 0; l < kLanes; ++l) rows[l] = knn.d2 + size_t{std::min(i0 + std::min(l, lanes - 1), n - 1)} * k;
    kLoadLists(buf, rows, k);
    kNetwork(buf, net_.data(), net_size_);
    double acc[kLanes];
    kAccumulate(buf, k0, k, acc);
    for (uint32_t l = 0; l < lanes; ++l) dist_[i0 + l] = static_cast<float>(acc[l] * inv);
  }
}

namespace {
struct DistanceJob {
  OutlierFilter* self;
  NeighbourView knn;  // a copy: the pool keeps the context beyond a timed-out call
  uint32_t k0;
};
}  // namespace

void OutlierFilter::distanceJob(void* ctx, uint32_t begin, uint32_t end) {
  const auto* j = static_cast<const DistanceJob*>(ctx);
  j->self->distances(j->knn, j->k0, begin, end);
}

fw::Status OutlierFilter::run(const NeighbourView& knn, uint32_t k0, float alpha) {
  const uint32_t n = knn.size();
  const uint32_t k = knn.k;
  stats_ = {};
  if (n == 0) return fw::Status::Ok;
  if (n > keep_.size()) return fw::Status::NoSpace;
  if (k0 >= k) return fw::Status::InvalidArg;
  if (k0 > 0 && k != net_k_) {
    uint32_t width = 1;
    while (width < k) width <<= 1;
    net_size_ = buildNetwork(width, k, net_);
    net_k_ = k;
  }
  // D_i per point, over the pool's fixed ranges (each a multiple of kLanes points, so that every point
  // is sorted in the same lane group as on one thread); then the sums in index order on this thread.
  if (pool_ != nullptr) {
    const DistanceJob job{this, knn, k0};
    FW_TRY(pool_->run(&OutlierFilter::distanceJob, job, n, kLanes, pool_timeout_ns_));
  } else {
    distances(knn, k0, 0, n);
  }
  double sum = 0, sq_sum = 0;
  for (uint32_t i = 0; i < n; ++i) {
    const float di = dist_[i];
    sum += di;
    sq_sum += di * di;  // float product, as PCL forms it
  }
  const double mean = sum / n;
  const double var = n > 1 ? (sq_sum - sum * sum / n) / (n - 1) : 0.0;
  const double sd = std::sqrt(var > 0 ? var : 0.0);
  const double thr = mean + double(alpha) * sd;
  uint32_t kept = 0;
  for (uint32_t i = 0; i < n; ++i) {
    keep_[i] = dist_[i] <= thr ? 1 : 0;
    kept += keep_[i];
  }
  stats_ = {mean, sd, thr, kept};
  return fw::Status::Ok;
}

}  // namespace rt
