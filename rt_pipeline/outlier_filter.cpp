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
uint32_t buildNetwork(uint32_t n, std::array<std::array<uint8_t, 2>, OutlierFilter::kMaxNetwork>& out) {
  uint32_t m = 0;
  for (uint32_t p = 1; p < n; p <<= 1)
    for (uint32_t k = p; k >= 1; k >>= 1)
      for (uint32_t j = k % p; j + k < n; j += 2 * k)
        for (uint32_t i = 0; i < std::min(k, n - j - k); ++i)
          if ((i + j) / (2 * p) == (i + j + k) / (2 * p)) {
            FW_ASSERT(m < out.size());
            out[m++] = {uint8_t(i + j), uint8_t(i + j + k)};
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
  // The lists are unordered: sort each one (a sorting network over the next power of two, padded
  // with +inf, kLanes lists at a time) and average the distances of ranks k0 .. k-1.
  const uint32_t width = net_width_;
  alignas(32) float buf[cfg::kMaxK][kLanes];
  for (uint32_t i0 = begin; i0 < end; i0 += kLanes) {
    const uint32_t lanes = std::min(kLanes, end - i0);
    for (uint32_t l = 0; l < kLanes; ++l) {
      const float* d2 = knn.d2 + size_t{std::min(i0 + std::min(l, lanes - 1), n - 1)} * k;
      for (uint32_t j = 0; j < k; ++j) buf[j][l] = d2[j];
      for (uint32_t j = k; j < width; ++j) buf[j][l] = INFINITY;
    }
    kNetwork(buf, net_.data(), net_size_);
    double acc[kLanes] = {};
    for (uint32_t j = k0; j < k; ++j)
      for (uint32_t l = 0; l < kLanes; ++l) acc[l] += std::sqrt(double(buf[j][l]));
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
  if (k0 > 0) {
    uint32_t width = 1;
    while (width < k) width <<= 1;
    if (width != net_width_) {
      net_size_ = buildNetwork(width, net_);
      net_width_ = width;
    }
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
