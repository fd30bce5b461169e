#include "rt_pipeline/voxel_knn.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace rt {
namespace {

// Ring-1 offsets ordered faces, edges, corners: the nearer cells come first, so the candidate list
// fills with close points and the box test prunes more of the rest. The sign of each axis is flipped
// per query so that the face on the query point's side of its cell is visited first.
struct Offset {
  int8_t dx, dy, dz;
};
constexpr std::array<Offset, 26> makeRing1() {
  std::array<Offset, 26> o{};
  int n = 0;
  for (int order = 1; order <= 3; ++order)
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          if ((dx != 0) + (dy != 0) + (dz != 0) == order) o[n++] = {int8_t(dx), int8_t(dy), int8_t(dz)};
  return o;
}
constexpr std::array<Offset, 26> kRing1 = makeRing1();

// Candidate list of fixed capacity as a max-heap on the squared distance: the worst is at the root,
// a better candidate replaces it in O(log k). Sorted ascending once at the end of the query.
}  // namespace

struct VoxelKnn::Best {
  float d2[cfg::kMaxK];
  uint32_t idx[cfg::kMaxK];
  uint32_t count = 0;
  uint32_t k = 0;
  float worst_ = std::numeric_limits<float>::infinity();  // d2 at the root once full
  float worst() const { return worst_; }
  void siftDown(uint32_t i, uint32_t n) {
    const float d = d2[i];
    const uint32_t id = idx[i];
    for (;;) {
      uint32_t c = 2 * i + 1;
      if (c >= n) break;
      if (c + 1 < n && d2[c + 1] > d2[c]) ++c;
      if (d2[c] <= d) break;
      d2[i] = d2[c];
      idx[i] = idx[c];
      i = c;
    }
    d2[i] = d;
    idx[i] = id;
  }
  void insert(float d, uint32_t i) {
    if (count < k) {
      // Sift up.
      uint32_t pos = count++;
      while (pos > 0) {
        const uint32_t parent = (pos - 1) / 2;
        if (d2[parent] >= d) break;
        d2[pos] = d2[parent];
        idx[pos] = idx[parent];
        pos = parent;
      }
      d2[pos] = d;
      idx[pos] = i;
      if (count == k) worst_ = d2[0];
      return;
    }
    d2[0] = d;
    idx[0] = i;
    siftDown(0, k);
    worst_ = d2[0];
  }
};

namespace {

inline float axisGap(float p, float lo, float hi) {
  // Distance along one axis from p to the interval [lo, hi].
  return p < lo ? lo - p : (p > hi ? p - hi : 0.0f);
}

}  // namespace

uint32_t VoxelKnn::binPoints(std::span<const Point> points, float cell) {
  cell_ = cell;
  inv_cell_ = 1.0f / cell;
  // Clamp the index: float rounding at the far edge of the box must not step outside the grid.
  for (uint32_t i = 0; i < n_; ++i) {
    const Point& p = points[i];
    const int32_t ix = std::min(static_cast<int32_t>((p.x - origin_.x) * inv_cell_), nx_ - 1);
    const int32_t iy = std::min(static_cast<int32_t>((p.y - origin_.y) * inv_cell_), ny_ - 1);
    const int32_t iz = std::min(static_cast<int32_t>((p.z - origin_.z) * inv_cell_), nz_ - 1);
    cell_of_[i] = static_cast<uint32_t>(ix + nx_ * (iy + ny_ * iz));
  }
  const uint32_t cells = static_cast<uint32_t>(nx_ * ny_ * nz_);
  std::fill(start_.begin(), start_.begin() + cells + 1, 0u);
  uint32_t occupied = 0;
  for (uint32_t i = 0; i < n_; ++i) occupied += (start_[cell_of_[i] + 1]++ == 0);
  // Points per cell as a query sees it: the mean over points of their cell's count. (The mean over
  // cells would let a few sparse edge cells hide the dense ones that dominate the work.)
  uint64_t weighted = 0;
  for (uint32_t i = 0; i < n_; ++i) weighted += start_[cell_of_[i] + 1];
  seen_per_cell_ = float(double(weighted) / double(n_));
  return occupied;
}

fw::Status VoxelKnn::build(std::span<const Point> points, uint32_t k) {
  n_ = 0;
  k_ = 0;
  stats_ = {};
  if (k == 0 || k > cfg::kMaxK) return fw::Status::InvalidArg;
  if (points.size() > kMaxPoints) return fw::Status::NoSpace;
  const uint32_t n = static_cast<uint32_t>(points.size());
  const uint32_t keff = n > 0 ? std::min(k, n - 1) : 0;
  if (uint64_t{n} * keff > cfg::kMaxNeighbourEntries) return fw::Status::NoSpace;
  if (n == 0) return fw::Status::Ok;

  Point lo = points[0], hi = points[0];
  for (const Point& p : points) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) return fw::Status::InvalidArg;
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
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

  auto setGrid = [&](float c) {
    // The grid may never exceed kMaxCells: grow the cell until it fits (exactness does not depend on it).
    for (;;) {
      const double gx = std::floor((hi.x - lo.x) / c) + 1, gy = std::floor((hi.y - lo.y) / c) + 1,
                   gz = std::floor((hi.z - lo.z) / c) + 1;
      if (gx * gy * gz <= double(kMaxCells)) {
        nx_ = int32_t(gx);
        ny_ = int32_t(gy);
        nz_ = int32_t(gz);
        return c;
      }
      c *= 1.25f;
    }
  };
  cell = setGrid(cell);
  uint32_t occupied = binPoints(points, cell);
  // Correct from the measured occupancy (points per cell scale with the cell's area on a surface). A few
  // passes: specks far from the hand inflate the box, so the first guess can be far off.
  for (int pass = 0; pass < 3; ++pass) {
    const float measured = seen_per_cell_;
    if (measured > 0.7f * points_per_cell_ && measured < 1.4f * points_per_cell_) break;
    cell = setGrid(cell * std::sqrt(points_per_cell_ / measured));
    occupied = binPoints(points, cell);
  }
  const uint32_t cells = static_cast<uint32_t>(nx_ * ny_ * nz_);
  stats_.cell_m = cell_;
  stats_.cells = cells;
  stats_.occupied = occupied;

  // Counting sort by cell: start_[c] becomes the first slot of cell c.
  uint32_t run = 0;
  for (uint32_t c = 0; c <= cells; ++c) {
    const uint32_t cnt = start_[c];
    start_[c] = run;
    run += cnt;
  }
  // start_[c + 1] is the fill cursor of cell c; it ends as the first slot of cell c + 1.
  for (uint32_t i = 0; i < n_; ++i) {
    const uint32_t slot = start_[cell_of_[i] + 1]++;
    order_[slot] = i;
    sx_[slot] = points[i].x;
    sy_[slot] = points[i].y;
    sz_[slot] = points[i].z;
  }
  occupied_ = 0;
  for (uint32_t c = 0; c < cells; ++c)
    if (start_[c + 1] > start_[c]) occ_[occupied_++] = c;
  thresh_ = std::numeric_limits<float>::infinity();
  // Points are in cell order: run each occupied cell's points as one batch.
  for (uint32_t s = 0; s < n_;) {
    const uint32_t c = cell_of_[order_[s]];
    const uint32_t e = start_[c + 1];
    queryCell(c, s, e);
    s = e;
  }
  return fw::Status::Ok;
}

void VoxelKnn::queryCell(uint32_t c, uint32_t first, uint32_t last) {
  const int32_t cx = static_cast<int32_t>(c % uint32_t(nx_));
  const int32_t cy = static_cast<int32_t>((c / uint32_t(nx_)) % uint32_t(ny_));
  const int32_t cz = static_cast<int32_t>(c / uint32_t(nx_ * ny_));
  // Gather the 3x3x3 block around the cell into one contiguous candidate list (clipped to the grid).
  uint32_t m = 0;
  uint32_t own = 0;  // candidate position of the cell's own first point
  bool fits = true;
  for (int32_t dz = -1; dz <= 1 && fits; ++dz)
    for (int32_t dy = -1; dy <= 1 && fits; ++dy) {
      const int32_t iy = cy + dy, iz = cz + dz;
      if (iy < 0 || iz < 0 || iy >= ny_ || iz >= nz_) continue;
      // The three cells of a row are adjacent in memory: one contiguous slot range.
      const int32_t xa = std::max(cx - 1, 0), xb = std::min(cx + 1, nx_ - 1);
      const uint32_t row = static_cast<uint32_t>(nx_ * (iy + ny_ * iz));
      const uint32_t b = start_[row + uint32_t(xa)], e = start_[row + uint32_t(xb) + 1];
      if (m + (e - b) > kMaxCandidates) {
        fits = false;
        break;
      }
      if (dz == 0 && dy == 0) own = m + (first - b);
      for (uint32_t j = b; j < e; ++j, ++m) {
        cx_[m] = sx_[j];
        cy_[m] = sy_[j];
        cz_[m] = sz_[j];
        cslot_[m] = j;
      }
    }
  if (!fits || m < k_ + 1) {
    for (uint32_t s = first; s < last; ++s) query(s, nullptr);
    return;
  }
  // What the block guarantees along each side: the distance to its face, or unbounded where the block
  // reaches the edge of the grid (nothing lies beyond).
  constexpr float kInf = std::numeric_limits<float>::infinity();
  const float x0 = origin_.x + float(cx) * cell_, y0 = origin_.y + float(cy) * cell_, z0 = origin_.z + float(cz) * cell_;
  const float lox = cx > 0 ? x0 - cell_ : -kInf, hix = cx < nx_ - 1 ? x0 + 2 * cell_ : kInf;
  const float loy = cy > 0 ? y0 - cell_ : -kInf, hiy = cy < ny_ - 1 ? y0 + 2 * cell_ : kInf;
  const float loz = cz > 0 ? z0 - cell_ : -kInf, hiz = cz < nz_ - 1 ? z0 + 2 * cell_ : kInf;
  for (uint32_t s = first; s < last; ++s) {
    const float px = sx_[s], py = sy_[s], pz = sz_[s];
    // Branch-free distances over the whole block (the compiler vectorises this loop).
    for (uint32_t j = 0; j < m; ++j) {
      const float dx = cx_[j] - px, dy = cy_[j] - py, dz = cz_[j] - pz;
      cd_[j] = dx * dx + dy * dy + dz * dz;
    }
    cd_[own + (s - first)] = kInf;  // not its own neighbour
    // Keep only candidates under a threshold (branch-free compaction), starting from the previous
    // query's k-th distance with some headroom: neighbouring queries have similar k-th distances, so the
    // selection below sorts a few more than k candidates instead of the whole block. Too few: widen.
    float t = thresh_;
    uint32_t cnt = 0;
    for (int attempt = 0;; ++attempt) {
      if (attempt >= 3) t = kInf;
      cnt = 0;
      for (uint32_t j = 0; j < m; ++j) {
        sel_idx_[cnt] = j;
        cnt += (cd_[j] <= t) ? 1u : 0u;
      }
      if (cnt >= k_) break;
      t *= 2.25f;  // 1.5x the radius
    }
    for (uint32_t j = 0; j < cnt; ++j) sel_[j] = cd_[sel_idx_[j]];
    std::nth_element(sel_.begin(), sel_.begin() + (k_ - 1), sel_.begin() + cnt);
    const float kth = sel_[k_ - 1];
    thresh_ = kth * 1.3f;
    const float g = std::min({px - lox, hix - px, py - loy, hiy - py, pz - loz, hiz - pz});
    if (!(kth <= g * g)) {
      // The k-th nearest may lie outside the block: seed the per-point search with the block's best k
      // and let it look only beyond the block.
      Best seed;
      seed.k = k_;
      for (uint32_t q = 0; q < cnt; ++q)
        if (cd_[sel_idx_[q]] < kth) seed.insert(cd_[sel_idx_[q]], cslot_[sel_idx_[q]]);
      for (uint32_t q = 0; q < cnt && seed.count < k_; ++q)
        if (cd_[sel_idx_[q]] == kth) seed.insert(cd_[sel_idx_[q]], cslot_[sel_idx_[q]]);
      stats_.candidates += m;
      query(s, &seed);
      continue;
    }
    const uint32_t self = order_[s];
    uint32_t* out = nbr_.data() + size_t{self} * k_;
    float* outd = d2_.data() + size_t{self} * k_;
    uint32_t got = 0;
    for (uint32_t q = 0; q < cnt; ++q) {
      const uint32_t j = sel_idx_[q];
      if (cd_[j] < kth) {
        out[got] = order_[cslot_[j]];
        outd[got++] = cd_[j];
      }
    }
    for (uint32_t q = 0; q < cnt && got < k_; ++q) {
      const uint32_t j = sel_idx_[q];
      if (cd_[j] == kth) {
        out[got] = order_[cslot_[j]];
        outd[got++] = cd_[j];
      }
    }
    stats_.candidates += m;
    ++stats_.batched;
  }
}

void VoxelKnn::query(uint32_t s, Best* seeded) {
  const uint32_t self = order_[s];
  const float px = sx_[s], py = sy_[s], pz = sz_[s];
  const uint32_t c = cell_of_[self];
  const int32_t cx = static_cast<int32_t>(c % uint32_t(nx_));
  const int32_t cy = static_cast<int32_t>((c / uint32_t(nx_)) % uint32_t(ny_));
  const int32_t cz = static_cast<int32_t>(c / uint32_t(nx_ * ny_));
  // Own cell bounds and the query's distance to its nearest face: the radius a scanned block guarantees.
  const float x0 = origin_.x + float(cx) * cell_, y0 = origin_.y + float(cy) * cell_, z0 = origin_.z + float(cz) * cell_;
  const float margin =
      std::max(0.0f, std::min({px - x0, x0 + cell_ - px, py - y0, y0 + cell_ - py, pz - z0, z0 + cell_ - pz}));
  const int8_t fx = (px - x0) < 0.5f * cell_ ? -1 : 1;
  const int8_t fy = (py - y0) < 0.5f * cell_ ? -1 : 1;
  const int8_t fz = (pz - z0) < 0.5f * cell_ ? -1 : 1;

  Best local;
  local.k = k_;
  Best& best = seeded ? *seeded : local;
  uint64_t scanned = 0;

  auto scanCell = [&](int32_t ix, int32_t iy, int32_t iz) {
    if (ix < 0 || iy < 0 || iz < 0 || ix >= nx_ || iy >= ny_ || iz >= nz_) return;
    const float bx = origin_.x + float(ix) * cell_, by = origin_.y + float(iy) * cell_, bz = origin_.z + float(iz) * cell_;
    const float gx = axisGap(px, bx, bx + cell_), gy = axisGap(py, by, by + cell_), gz = axisGap(pz, bz, bz + cell_);
    float worst = best.worst();
    if (gx * gx + gy * gy + gz * gz >= worst) return;
    const uint32_t cell = static_cast<uint32_t>(ix + nx_ * (iy + ny_ * iz));
    const uint32_t b = start_[cell], e = start_[cell + 1];
    scanned += e - b;
    for (uint32_t j = b; j < e; ++j) {
      const float dx = sx_[j] - px, dy = sy_[j] - py, dz = sz_[j] - pz;
      const float d = dx * dx + dy * dy + dz * dz;
      if (d < worst && j != s) {
        best.insert(d, j);
        worst = best.worst();
      }
    }
  };

  if (!seeded) {  // a seeded search has the 3x3x3 block done already
    scanCell(cx, cy, cz);
    for (const Offset& o : kRing1) scanCell(cx + o.dx * fx, cy + o.dy * fy, cz + o.dz * fz);
  }
  int32_t r = 1;
  // A sparse neighbourhood (an edge, a distant surface): grow whole rings, a few at most, until the list
  // is full; only an isolated point goes on to the occupied-cell list below.
  while (best.count < k_ && r < kMaxRings) {
    ++r;
    for (int32_t dz = -r; dz <= r; ++dz)
      for (int32_t dy = -r; dy <= r; ++dy) {
        const bool shell = (dz == -r || dz == r || dy == -r || dy == r);
        for (int32_t dx = -r; dx <= r; dx += shell ? 1 : 2 * r) scanCell(cx + dx, cy + dy, cz + dz);
      }
  }
  int32_t reach = r;
  const float guaranteed = margin + float(r) * cell_;
  auto inBlock = [&](int32_t ix, int32_t iy, int32_t iz) {
    return std::abs(ix - cx) <= r && std::abs(iy - cy) <= r && std::abs(iz - cz) <= r;
  };
  if (best.count == k_ && best.worst() <= guaranteed * guaranteed) {
    // Done: the block scanned holds the whole sphere of the k-th distance.
  } else {
    // Only cells that intersect the sphere of the current k-th distance can still hold a closer point.
    // Enumerate whichever is smaller: the grid box around that sphere, or the list of occupied cells
    // (an isolated speck would otherwise sweep a large empty box). The box test in scanCell prunes
    // further as the k-th distance shrinks.
    uint64_t box_cells = ~uint64_t{0};
    int32_t x0i = 0, x1i = -1, y0i = 0, y1i = -1, z0i = 0, z1i = -1;
    if (best.count == k_) {
      const float R = std::sqrt(best.worst());
      auto lo = [&](float p, float o) { return static_cast<int32_t>(std::floor((p - R - o) * inv_cell_)); };
      auto hi = [&](float p, float o) { return static_cast<int32_t>(std::floor((p + R - o) * inv_cell_)); };
      x0i = std::max(lo(px, origin_.x), 0);
      x1i = std::min(hi(px, origin_.x), nx_ - 1);
      y0i = std::max(lo(py, origin_.y), 0);
      y1i = std::min(hi(py, origin_.y), ny_ - 1);
      z0i = std::max(lo(pz, origin_.z), 0);
      z1i = std::min(hi(pz, origin_.z), nz_ - 1);
      box_cells = uint64_t(x1i - x0i + 1) * uint64_t(y1i - y0i + 1) * uint64_t(z1i - z0i + 1);
    }
    if (box_cells <= occupied_) {
      for (int32_t iz = z0i; iz <= z1i; ++iz)
        for (int32_t iy = y0i; iy <= y1i; ++iy)
          for (int32_t ix = x0i; ix <= x1i; ++ix) {
            if (inBlock(ix, iy, iz)) continue;
            scanCell(ix, iy, iz);
            reach = std::max(reach, std::max({std::abs(ix - cx), std::abs(iy - cy), std::abs(iz - cz)}));
          }
    } else {
      for (uint32_t o = 0; o < occupied_; ++o) {
        const uint32_t id = occ_[o];
        const int32_t ix = static_cast<int32_t>(id % uint32_t(nx_));
        const int32_t iy = static_cast<int32_t>((id / uint32_t(nx_)) % uint32_t(ny_));
        const int32_t iz = static_cast<int32_t>(id / uint32_t(nx_ * ny_));
        if (inBlock(ix, iy, iz)) continue;
        scanCell(ix, iy, iz);
      }
      reach = std::max({nx_, ny_, nz_});
    }
  }
  stats_.candidates += scanned;
  stats_.max_ring = std::max(stats_.max_ring, uint32_t(reach));

  uint32_t* out = nbr_.data() + size_t{self} * k_;
  float* outd = d2_.data() + size_t{self} * k_;
  for (uint32_t j = 0; j < k_; ++j) {
    out[j] = order_[best.idx[j]];
    outd[j] = best.d2[j];
  }
}

}  // namespace rt
