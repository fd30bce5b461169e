#include "rt_pipeline/voxel_knn.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

#include "firmware/base/fw_assert.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
// GCC: AVX and AVX2 copies of the candidate pass beside the SSE2 one (the target pragmas below are GCC's).
#include <immintrin.h>
#define BACKREACH_KNN_AVX 1
#elif defined(__SSE2__)
#include <emmintrin.h>
#elif defined(__ARM_NEON)
#include <arm_neon.h>
#endif

namespace rt {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// Four lanes of IEEE single precision (GCC/clang vector extensions: SSE2 on x86-64, NEON on arm64, plain
// scalar code elsewhere). Only exactly rounded lane-wise operations are used (subtract, multiply, add,
// compare; the build forbids contraction into fused multiply-adds), each lane in the same order as the
// scalar expression, so the distances are bit-identical on every architecture.
typedef float V4f __attribute__((vector_size(16)));
typedef int32_t V4i __attribute__((vector_size(16)));

inline V4f load4(const float* p) {
  V4f v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline V4f splat4(float x) { return V4f{x, x, x, x}; }

// Bit u set when lane u of the comparison mask is true.
inline uint32_t laneBits(V4i m) {
#if defined(__SSE2__)
  return uint32_t(_mm_movemask_ps(reinterpret_cast<__m128>(m)));
#elif defined(__ARM_NEON)
  const uint32x4_t w = {1u, 2u, 4u, 8u};
  return vaddvq_u32(vandq_u32(reinterpret_cast<uint32x4_t>(m), w));
#else
  return uint32_t(m[0] & 1) | uint32_t(m[1] & 2) | uint32_t(m[2] & 4) | uint32_t(m[3] & 8);
#endif
}

// The largest of v[0..n) (n >= 1, no NaN): exact whatever the order of comparison.
inline float maxOf(const float* v, uint32_t n) {
  uint32_t q = 0;
  float m = v[0];
  if (n >= 4) {
    V4f mv = load4(v);
    for (q = 4; q + 4 <= n; q += 4) {
      const V4f x = load4(v + q);
      const V4i gt = x > mv;
      mv = reinterpret_cast<V4f>((reinterpret_cast<V4i>(x) & gt) | (reinterpret_cast<V4i>(mv) & ~gt));
    }
    m = std::max(std::max(mv[0], mv[1]), std::max(mv[2], mv[3]));
  }
  for (; q < n; ++q) m = std::max(m, v[q]);
  return m;
}

// Spreads the low 10 bits of v to every third bit (Morton interleave).
inline uint32_t spread3(uint32_t v) {
  v &= 0x3FFu;
  v = (v | (v << 16)) & 0x030000FFu;
  v = (v | (v << 8)) & 0x0300F00Fu;
  v = (v | (v << 4)) & 0x030C30C3u;
  v = (v | (v << 2)) & 0x09249249u;
  return v;
}

typedef float V8f __attribute__((vector_size(32)));

// One query's view of its block for the candidate pass.
struct GatherBlock {
  uint32_t n;
  const uint32_t* begin;
  const uint32_t* end;
  const float* box2;  //!< squared distance from the query to each cell's box
  const float* x;
  const float* y;
  const float* z;
};

namespace base {
#include "rt_pipeline/voxel_knn_gather.inc"
}  // namespace base

#if defined(BACKREACH_KNN_AVX)
#pragma GCC push_options
#pragma GCC target("avx")
#define BACKREACH_GATHER_AVX 1  // the C++ front end does not set __AVX__ for a target pragma
namespace avx {
#include "rt_pipeline/voxel_knn_gather.inc"
}  // namespace avx
#undef BACKREACH_GATHER_AVX
#pragma GCC pop_options

// For each 8-lane mask, the lanes set, in order, as byte indices (then zeros): the permutation that
// moves a group's candidates to the front.
constexpr std::array<uint64_t, 256> compressTable() {
  std::array<uint64_t, 256> t{};
  for (uint32_t m = 0; m < 256; ++m) {
    uint32_t at = 0;
    for (uint32_t u = 0; u < 8; ++u)
      if ((m >> u) & 1u) t[m] |= uint64_t{u} << (8 * at++);
  }
  return t;
}
constexpr std::array<uint64_t, 256> kCompress8 = compressTable();

#pragma GCC push_options
#pragma GCC target("avx2,popcnt")
#define BACKREACH_GATHER_AVX2 1
namespace avx2 {
#include "rt_pipeline/voxel_knn_gather.inc"
}  // namespace avx2
#undef BACKREACH_GATHER_AVX2
#pragma GCC pop_options
#endif

using GatherFn = uint32_t (*)(const GatherBlock&, float, float, float, uint32_t, float, float*, uint32_t*, uint64_t*);
using SelectFn = float (*)(float*, uint32_t*, uint32_t, uint32_t, float, uint64_t*);
#if defined(BACKREACH_KNN_AVX)
bool hasAvx2() { return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("popcnt"); }
#endif
GatherFn pickGather() {
#if defined(BACKREACH_KNN_AVX)
  if (hasAvx2()) return &avx2::gather;
  if (__builtin_cpu_supports("avx")) return &avx::gather;
#endif
  return &base::gather;
}
SelectFn pickSelect() {
#if defined(BACKREACH_KNN_AVX)
  if (hasAvx2()) return &avx2::selectK;
  if (__builtin_cpu_supports("avx")) return &avx::selectK;
#endif
  return &base::selectK;
}
// Chosen once at start-up (static initialisation): the same results either way.
const GatherFn kGather = pickGather();
const SelectFn kSelect = pickSelect();

}  // namespace

uint32_t VoxelKnn::newStamp() {
  // Table entries carry the build that wrote them, so no pass over the (mostly empty) cells is needed.
  // On wrap-around every stamp is cleared once.
  if (++gen_ == 0) {
    for (Range& r : table_) r.stamp = 0;
    gen_ = 1;
  }
  return gen_;
}

bool VoxelKnn::setGrid(Point lo, Point hi, float cell) {
  // Level 0 (the finest): at most kMaxAxisCells a side and kMaxCells in all; then halvings until every
  // 3x3x3 block covers the whole grid. Returns false when the cell must grow.
  uint32_t total = 0;
  for (uint32_t l = 0; l < kMaxLevels; ++l) {
    const float c = std::ldexp(cell, int(l));
    const double gx = std::floor((hi.x - lo.x) / c) + 1, gy = std::floor((hi.y - lo.y) / c) + 1,
                 gz = std::floor((hi.z - lo.z) / c) + 1;
    if (l == 0 && (gx > kMaxAxisCells || gy > kMaxAxisCells || gz > kMaxAxisCells || gx * gy * gz > double(kMaxCells)))
      return false;
    Level& L = level_[l];
    L.cell = c;
    L.nx = int32_t(gx);
    L.ny = int32_t(gy);
    L.nz = int32_t(gz);
    if (l > 0) {
      // The same cells as level 0's indices shifted right: make sure the shifted indices fit.
      const Level& f = level_[0];
      L.nx = std::max(L.nx, ((f.nx - 1) >> l) + 1);
      L.ny = std::max(L.ny, ((f.ny - 1) >> l) + 1);
      L.nz = std::max(L.nz, ((f.nz - 1) >> l) + 1);
    }
    L.offset = total;
    const uint64_t cells = uint64_t(L.nx) * uint64_t(L.ny) * uint64_t(L.nz);
    if (total + cells > kTableCells) return false;
    total += uint32_t(cells);
    top_level_ = l;
    if (L.nx <= 2 && L.ny <= 2 && L.nz <= 2) return true;
  }
  return false;
}

float VoxelKnn::occupancy(std::span<const Point> points) {
  // Points per cell as a query sees it: the mean over points of their cell's count. (The mean over
  // cells would let a few sparse edge cells hide the dense ones that dominate the work.) Counts live in
  // the level-0 table under a fresh stamp; key_ holds each point's level-0 cell for the second pass.
  const Level& L = level_[0];
  const uint32_t stamp = newStamp();
  for (uint32_t i = 0; i < n_; ++i) {
    const Point& p = points[i];
    const int32_t ix = std::min(static_cast<int32_t>((p.x - origin_.x) * inv_cell_), L.nx - 1);
    const int32_t iy = std::min(static_cast<int32_t>((p.y - origin_.y) * inv_cell_), L.ny - 1);
    const int32_t iz = std::min(static_cast<int32_t>((p.z - origin_.z) * inv_cell_), L.nz - 1);
    const uint32_t id = static_cast<uint32_t>(ix + L.nx * (iy + L.ny * iz));
    key_[i] = id;
    Range& r = table_[id];
    if (r.stamp != stamp) r = {stamp, 0, 0};
    ++r.begin;
  }
  uint64_t weighted = 0;
  uint32_t occupied = 0;
  for (uint32_t i = 0; i < n_; ++i) {
    Range& r = table_[key_[i]];
    weighted += r.begin;
    occupied += r.end == 0;  // first visit of this cell
    r.end = 1;
  }
  stats_.occupied = occupied;
  return float(double(weighted) / double(n_));
}

void VoxelKnn::sortPoints(std::span<const Point> points) {
  // Morton keys of the level-0 cells, then a stable three-pass radix sort (10 bits a pass).
  const Level& L = level_[0];
  for (uint32_t i = 0; i < n_; ++i) {
    const Point& p = points[i];
    const uint32_t ix = uint32_t(std::min(static_cast<int32_t>((p.x - origin_.x) * inv_cell_), L.nx - 1));
    const uint32_t iy = uint32_t(std::min(static_cast<int32_t>((p.y - origin_.y) * inv_cell_), L.ny - 1));
    const uint32_t iz = uint32_t(std::min(static_cast<int32_t>((p.z - origin_.z) * inv_cell_), L.nz - 1));
    key_[i] = spread3(ix) | (spread3(iy) << 1) | (spread3(iz) << 2);
  }
  uint32_t hist[3][1024] = {};
  for (uint32_t i = 0; i < n_; ++i) {
    const uint32_t key = key_[i];
    ++hist[0][key & 1023u];
    ++hist[1][(key >> 10) & 1023u];
    ++hist[2][(key >> 20) & 1023u];
  }
  for (auto& h : hist) {
    uint32_t run = 0;
    for (uint32_t& c : h) {
      const uint32_t cnt = c;
      c = run;
      run += cnt;
    }
  }
  // Pass 0: input -> (key_tmp_, idx_tmp_); pass 1: -> (key_, order_); pass 2: -> (skey_, idx_tmp_).
  for (uint32_t i = 0; i < n_; ++i) {
    const uint32_t key = key_[i];
    const uint32_t at = hist[0][key & 1023u]++;
    key_tmp_[at] = key;
    idx_tmp_[at] = i;
  }
  for (uint32_t i = 0; i < n_; ++i) {
    const uint32_t key = key_tmp_[i];
    const uint32_t at = hist[1][(key >> 10) & 1023u]++;
    key_[at] = key;
    order_[at] = idx_tmp_[i];
  }
  for (uint32_t i = 0; i < n_; ++i) {
    const uint32_t key = key_[i];
    const uint32_t at = hist[2][(key >> 20) & 1023u]++;
    skey_[at] = key;
    idx_tmp_[at] = order_[i];
  }
  for (uint32_t s = 0; s < n_; ++s) {
    const uint32_t i = idx_tmp_[s];
    order_[s] = i;
    const Point& p = points[i];
    sx_[s] = p.x;
    sy_[s] = p.y;
    sz_[s] = p.z;
    cix_[s] = uint16_t(std::min(static_cast<int32_t>((p.x - origin_.x) * inv_cell_), L.nx - 1));
    ciy_[s] = uint16_t(std::min(static_cast<int32_t>((p.y - origin_.y) * inv_cell_), L.ny - 1));
    ciz_[s] = uint16_t(std::min(static_cast<int32_t>((p.z - origin_.z) * inv_cell_), L.nz - 1));
  }
}

void VoxelKnn::buildLevel(uint32_t l) {
  // In Z-order a level-l cell is one run of slots with equal key >> 3l.
  const Level& L = level_[l];
  const uint32_t shift = 3 * l;
  for (uint32_t s = 0; s < n_;) {
    const uint32_t key = skey_[s] >> shift;
    uint32_t e = s + 1;
    while (e < n_ && (skey_[e] >> shift) == key) ++e;
    const int32_t ix = cix_[s] >> l, iy = ciy_[s] >> l, iz = ciz_[s] >> l;
    table_[L.offset + uint32_t(ix + L.nx * (iy + L.ny * iz))] = {gen_, s, e};
    s = e;
  }
  levels_ = l + 1;
}

fw::Status VoxelKnn::reserve(uint32_t max_points, uint32_t max_k, uint32_t workers) {
  n_ = k_ = 0;
  max_points_ = 0;
  max_entries_ = 0;
  if (max_points == 0 || max_points > cfg::kMaxFramePixels || max_k == 0 || max_k > cfg::kMaxK)
    return fw::Status::InvalidArg;
  if (workers < 1 || workers > WorkerPool::kMaxWorkers) return fw::Status::InvalidArg;
  fw::ReservedArray<uint32_t>* u32[] = {&key_, &key_tmp_, &idx_tmp_, &order_, &skey_, &queue_, &next_};
  fw::ReservedArray<float>* f32[] = {&qbound_, &nbound_};
  fw::ReservedArray<uint16_t>* u16[] = {&cix_, &ciy_, &ciz_};
  for (auto* a : u32) FW_TRY(a->reserve(max_points));
  for (auto* a : f32) FW_TRY(a->reserve(max_points));
  // Eight slots of slack after the sorted coordinates: the candidate pass may read a whole group of eight
  // from the last run (the lanes past it are masked).
  for (auto* a : {&sx_, &sy_, &sz_}) FW_TRY(a->reserve(max_points + 8));
  for (auto* a : u16) FW_TRY(a->reserve(max_points));
  reserved_workers_ = 0;
  for (uint32_t w = 0; w < workers; ++w) {
    Worker& wk = workers_[w];
    // Eight more: the candidate pass may store a whole group of eight past the last candidate.
    FW_TRY(wk.sel.reserve(max_points + 8));
    FW_TRY(wk.sel_idx.reserve(max_points + 8));
    FW_TRY(wk.packed.reserve(max_points));
  }
  reserved_workers_ = workers;
  const uint64_t entries = uint64_t{max_points} * max_k;
  FW_TRY(nbr_.reserve(entries));
  FW_TRY(d2_.reserve(entries));
  max_points_ = max_points;
  max_entries_ = entries;
  return fw::Status::Ok;
}

fw::Status VoxelKnn::build(std::span<const Point> points, uint32_t k) {
  n_ = 0;
  k_ = 0;
  stats_ = {};
  if (k == 0 || k > cfg::kMaxK) return fw::Status::InvalidArg;
  if (points.size() > max_points_) return fw::Status::NoSpace;
  // A worker that stalled in an earlier build may still write its range: touch nothing until it is done.
  if (pool_ != nullptr && pool_->faulted()) return fw::Status::Timeout;
  const uint32_t n = static_cast<uint32_t>(points.size());
  const uint32_t keff = n > 0 ? std::min(k, n - 1) : 0;
  if (uint64_t{n} * keff > max_entries_) return fw::Status::NoSpace;
  if (n == 0) return fw::Status::Ok;

  Point lo = points[0], hi = points[0];
  for (const Point& p : points) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) return fw::Status::InvalidArg;
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  // Squared distances must stay finite and precise enough: no camera cloud spans that far.
  if (!(hi.x - lo.x <= kMaxSpan && hi.y - lo.y <= kMaxSpan && hi.z - lo.z <= kMaxSpan)) return fw::Status::InvalidArg;
  n_ = n;
  k_ = keff;
  origin_ = lo;
  if (keff == 0) return fw::Status::Ok;

  // First guess of the cell size: treat the cloud as a surface spanning the two largest box sides.
  std::array<float, 3> ext{hi.x - lo.x, hi.y - lo.y, hi.z - lo.z};
  std::sort(ext.begin(), ext.end());
  const float span = std::max(ext[2], 1e-6f);
  const float area = std::max(ext[2] * std::max(ext[1], span * 1e-3f), 1e-12f);
  float cell = std::sqrt(points_per_cell_ * area / float(n));
  auto fit = [&](float c) {
    // The grid may never exceed its tables: grow the cell until it fits (exactness does not depend on it).
    while (!setGrid(lo, hi, c)) c *= 1.25f;
    inv_cell_ = 1.0f / c;
    return c;
  };
  cell = fit(cell);
  // Correct from the measured occupancy (points per cell scale with the cell's area on a surface). A few
  // passes: specks far from the hand inflate the box, so the first guess can be far off.
  for (int pass = 0; pass < 3; ++pass) {
    const float measured = occupancy(points);
    if (measured > 0.7f * points_per_cell_ && measured < 1.4f * points_per_cell_) break;
    cell = fit(cell * std::sqrt(points_per_cell_ / measured));
  }
  const Level& L0 = level_[0];
  stats_.cell_m = cell;
  stats_.cells = uint32_t(L0.nx * L0.ny * L0.nz);
  // A point's cell index is computed in float: near a face it may land one cell off the exact side.
  // The faces a block guarantees are pulled in by this much (far above the rounding error).
  const float mag =
      std::max({std::abs(lo.x), std::abs(lo.y), std::abs(lo.z), std::abs(hi.x), std::abs(hi.y), std::abs(hi.z)});
  face_eps_ = 1e-4f * cell + 4e-6f * mag;

  sortPoints(points);
  newStamp();
  levels_ = 0;
  for (uint32_t w = 0; w < reserved_workers_; ++w) {
    Worker& wk = workers_[w];
    wk.candidates = 0;
    wk.retries = 0;
    wk.answered = {};
  }
  // Level 0 takes every point, in Z-order; each level hands its open queries to the next.
  for (uint32_t s = 0; s < n_; ++s) {
    queue_[s] = s;
    qbound_[s] = kInf;
  }
  uint32_t open = n_;
  for (uint32_t l = 0; open > 0; ++l) {
    FW_ASSERT(l <= top_level_);  // the top level's blocks cover the whole grid: nothing stays open
    buildLevel(l);
    const fw::Status st = solveLevel(l, open, &open);
    if (st != fw::Status::Ok) {
      n_ = k_ = 0;  // no valid lists
      return st;
    }
    std::copy_n(next_.data(), open, queue_.data());
    std::copy_n(nbound_.data(), open, qbound_.data());
  }
  stats_.levels = levels_;
  // Integer sums over the workers: the same whatever the split.
  for (uint32_t w = 0; w < reserved_workers_; ++w) {
    const Worker& wk = workers_[w];
    stats_.candidates += wk.candidates;
    stats_.retries += wk.retries;
    for (uint32_t l = 0; l < kMaxLevels; ++l) stats_.answered[l] += wk.answered[l];
  }
  return fw::Status::Ok;
}

void VoxelKnn::levelJob(void* ctx, uint32_t begin, uint32_t end) {
  const LevelJob& job = *static_cast<const LevelJob*>(ctx);
  // Which worker's range this is: non-empty ranges have distinct beginnings.
  uint32_t w = 0;
  for (uint32_t v = 0; v < job.workers; ++v) {
    uint32_t b = 0, e = 0;
    WorkerPool::rangeOf(v, job.workers, job.count, kChunk, &b, &e);
    if (b == begin && b < e) {
      w = v;
      break;
    }
  }
  job.self->solveRange(job.level, begin, end, job.self->workers_[w]);
}

fw::Status VoxelKnn::solveLevel(uint32_t l, uint32_t count, uint32_t* open_out) {
  const uint32_t workers = pool_ != nullptr ? pool_->workers() : 1;
  FW_ASSERT(workers <= reserved_workers_);
  for (uint32_t w = 0; w < workers; ++w) workers_[w].open = 0;
  if (workers <= 1) {
    solveRange(l, 0, count, workers_[0]);
    *open_out = workers_[0].open;
    return fw::Status::Ok;
  }
  const LevelJob job{this, l, count, workers};
  FW_TRY(pool_->run(&VoxelKnn::levelJob, job, count, kChunk, pool_timeout_ns_));
  // Each range left its open queries at the front of its own part of next_: close the gaps, in range
  // order (Z-order is kept; the destination never passes the source).
  uint32_t open = 0;
  for (uint32_t w = 0; w < workers; ++w) {
    uint32_t b = 0, e = 0;
    WorkerPool::rangeOf(w, workers, count, kChunk, &b, &e);
    const uint32_t m = workers_[w].open;
    if (m > 0 && b != open) {
      std::copy_n(next_.data() + b, m, next_.data() + open);
      std::copy_n(nbound_.data() + b, m, nbound_.data() + open);
    }
    open += m;
  }
  *open_out = open;
  return fw::Status::Ok;
}

void VoxelKnn::solveRange(uint32_t l, uint32_t begin, uint32_t end, Worker& w) {
  const Level& L = level_[l];
  const uint32_t shift = 3 * l;
  uint32_t open = begin;
  uint32_t chunk = UINT32_MAX;  // the chunk of the last query solved here
  Block blk;
  for (uint32_t i = begin; i < end;) {
    // The open queries are in Z-order: those of one level-l cell are consecutive (a range may begin or
    // end inside a cell's queries: the other part looks the same block up).
    const uint32_t key = skey_[queue_[i]] >> shift;
    uint32_t e = i + 1;
    while (e < end && (skey_[queue_[e]] >> shift) == key) ++e;
    const uint32_t s0 = queue_[i];
    const int32_t cx = cix_[s0] >> l, cy = ciy_[s0] >> l, cz = ciz_[s0] >> l;
    const int32_t x0 = std::max(cx - 1, 0), x1 = std::min(cx + 1, L.nx - 1);
    const int32_t y0 = std::max(cy - 1, 0), y1 = std::min(cy + 1, L.ny - 1);
    const int32_t z0 = std::max(cz - 1, 0), z1 = std::min(cz + 1, L.nz - 1);
    uint32_t m = 0;
    blk.n = 0;
    for (int32_t iz = z0; iz <= z1; ++iz)
      for (int32_t iy = y0; iy <= y1; ++iy)
        for (int32_t ix = x0; ix <= x1; ++ix) {
          const Range& r = table_[L.offset + uint32_t(ix + L.nx * (iy + L.ny * iz))];
          if (r.stamp != gen_) continue;
          const uint32_t b = blk.n++;
          blk.begin[b] = r.begin;
          blk.end[b] = r.end;
          // The box a cell's points may lie in, widened for the float rounding of their cell index.
          blk.lox[b] = origin_.x + float(ix) * L.cell - face_eps_;
          blk.loy[b] = origin_.y + float(iy) * L.cell - face_eps_;
          blk.loz[b] = origin_.z + float(iz) * L.cell - face_eps_;
          blk.hix[b] = ix == L.nx - 1 ? kInf : blk.lox[b] + L.cell + 2 * face_eps_;
          blk.hiy[b] = iy == L.ny - 1 ? kInf : blk.loy[b] + L.cell + 2 * face_eps_;
          blk.hiz[b] = iz == L.nz - 1 ? kInf : blk.loz[b] + L.cell + 2 * face_eps_;
          m += r.end - r.begin;
        }
    for (uint32_t b = blk.n; b % 4 != 0; ++b) {  // padding: boxes that no query reads
      blk.lox[b] = blk.loy[b] = blk.loz[b] = 0;
      blk.hix[b] = blk.hiy[b] = blk.hiz[b] = 0;
    }
    const bool whole = x0 == 0 && y0 == 0 && z0 == 0 && x1 == L.nx - 1 && y1 == L.ny - 1 && z1 == L.nz - 1;
    if (m < k_ + 1 && !whole) {
      for (uint32_t q = i; q < e; ++q) {  // too sparse here: the next level
        next_[open] = queue_[q];
        nbound_[open++] = qbound_[q];
      }
      i = e;
      continue;
    }
    // What the block guarantees along each side: the distance to its face, or unbounded where the block
    // reaches the edge of the grid (nothing lies beyond).
    const float face[6] = {
        x0 > 0 ? origin_.x + float(x0) * L.cell + face_eps_ : -kInf,
        x1 < L.nx - 1 ? origin_.x + float(x1 + 1) * L.cell - face_eps_ : kInf,
        y0 > 0 ? origin_.y + float(y0) * L.cell + face_eps_ : -kInf,
        y1 < L.ny - 1 ? origin_.y + float(y1 + 1) * L.cell - face_eps_ : kInf,
        z0 > 0 ? origin_.z + float(z0) * L.cell + face_eps_ : -kInf,
        z1 < L.nz - 1 ? origin_.z + float(z1 + 1) * L.cell - face_eps_ : kInf,
    };
    for (uint32_t q = i; q < e; ++q) {
      // Each chunk starts afresh, whoever solves it, at its first query solved here (the queries of a
      // cell sent on to the next level as too sparse use no threshold).
      if (q / kChunk != chunk) {
        chunk = q / kChunk;
        w.thresh = L.cell * L.cell;
      }
      const uint32_t s = queue_[q];
      float kth = kInf;
      if (!solveInBlock(s, blk, face, qbound_[q], l, w, &kth)) {
        next_[open] = s;
        nbound_[open++] = kth;  // the block's k-th: an upper bound of the true one
      }
    }
    i = e;
  }
  w.open = open - begin;
}

bool VoxelKnn::solveInBlock(uint32_t s, const Block& blk, const float (&face)[6], float bound, uint32_t level,
                            Worker& w, float* kth_out) {
  const float px = sx_[s], py = sy_[s], pz = sz_[s];
  // Candidates under a threshold on the squared distance, starting from the previous query's k-th
  // distance with some headroom: neighbouring queries have similar k-th distances, so only a few more
  // than k pass, and a cell whose box lies beyond the threshold is skipped whole. Too few: widen, up to
  // the bound a finer level proved (at least k candidates lie within it), then without limit (the block
  // holds at least k others).
  const uint32_t k = k_;
  float t = std::min(w.thresh, bound);
  uint32_t cnt = 0;
  float* __restrict sv = w.sel.data();
  uint32_t* __restrict si = w.sel_idx.data();
  // Squared distance from the query to each cell's box, four cells at a time (the block's arrays are
  // padded to a multiple of four).
  float box2[Block::kCap];
  {
    const V4f pxv = splat4(px), pyv = splat4(py), pzv = splat4(pz), zero = splat4(0.0f);
    auto vmax = [](V4f a, V4f b) {
#if defined(__SSE2__)
      // maxps(a, b) is a > b ? a : b lane by lane, exactly (as the generic line below).
      return reinterpret_cast<V4f>(_mm_max_ps(reinterpret_cast<__m128>(a), reinterpret_cast<__m128>(b)));
#else
      const V4i gt = a > b;
      return reinterpret_cast<V4f>((reinterpret_cast<V4i>(a) & gt) | (reinterpret_cast<V4i>(b) & ~gt));
#endif
    };
    for (uint32_t c = 0; c < blk.n; c += 4) {
      const V4f gx = vmax(vmax(load4(blk.lox + c) - pxv, pxv - load4(blk.hix + c)), zero);
      const V4f gy = vmax(vmax(load4(blk.loy + c) - pyv, pyv - load4(blk.hiy + c)), zero);
      const V4f gz = vmax(vmax(load4(blk.loz + c) - pzv, pzv - load4(blk.hiz + c)), zero);
      const V4f d = gx * gx + gy * gy + gz * gz;
      std::memcpy(box2 + c, &d, sizeof d);
    }
  }
  const GatherBlock gb{blk.n, blk.begin, blk.end, box2, sx_.data(), sy_.data(), sz_.data()};
  for (int attempt = 0;; ++attempt) {
    if (attempt >= 3) t = bound;
    cnt = kGather(gb, px, py, pz, s, t, sv, si, &w.candidates);
    if (cnt >= k) break;
    ++w.retries;
    t = t >= bound ? kInf : std::min(t * 1.6f, bound);
  }
  FW_ASSERT(cnt >= k);  // the block holds at least k others within the bound (or any, unbounded)
  const float kth = kSelect(sv, si, cnt, k, t, w.packed.data());
  w.thresh = kth * 1.4f;
  const float g = std::min({px - face[0], face[1] - px, py - face[2], face[3] - py, pz - face[4], face[5] - pz});
  if (!(g > 0 && kth <= g * g)) {
    *kth_out = kth;  // the k-th nearest may lie outside the block
    return false;
  }
  const uint32_t self = order_[s];
  uint32_t* out = nbr_.data() + size_t{self} * k;
  float* outd = d2_.data() + size_t{self} * k;
  for (uint32_t q = 0; q < k; ++q) {
    out[q] = order_[si[q]];
    outd[q] = sv[q];
  }
  ++w.answered[level];
  return true;
}

}  // namespace rt
