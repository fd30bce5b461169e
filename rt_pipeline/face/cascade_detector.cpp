// Cascade evaluation, pyramid and grouping (see cascade_detector.hpp for the behaviour followed).
#include "rt_pipeline/face/cascade_detector.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace rt::face {
namespace {

constexpr float kThresholdEps = 1e-5f;  // OpenCV's THRESHOLD_EPS, subtracted from each stage threshold
constexpr uint32_t kMaxLevelTries = 1000;

inline int32_t rectSum(const uint32_t* s, const int32_t* o) {
  // Modular arithmetic: the true sum of one window's rectangle fits in 32 bits.
  return static_cast<int32_t>(s[o[0]] - s[o[1]] - s[o[2]] + s[o[3]]);
}

inline int32_t roundi(float v) { return static_cast<int32_t>(std::lround(v)); }

}  // namespace

float iou(const FaceBox& a, const FaceBox& b) {
  const int64_t x0 = std::max(a.x, b.x), y0 = std::max(a.y, b.y);
  const int64_t x1 = std::min(a.x + a.w, b.x + b.w), y1 = std::min(a.y + a.h, b.y + b.h);
  if (a.w <= 0 || a.h <= 0 || b.w <= 0 || b.h <= 0) return 0.0f;
  const int64_t inter = (x1 > x0 && y1 > y0) ? (x1 - x0) * (y1 - y0) : 0;
  const int64_t uni = int64_t{a.w} * a.h + int64_t{b.w} * b.h - inter;
  return uni > 0 ? static_cast<float>(inter) / static_cast<float>(uni) : 0.0f;
}

fw::Status CascadeDetector::init(const Cascade& c) {
  if (c.width < 4 || c.height < 4 || c.stage_count == 0 || !c.stages) return fw::Status::InvalidArg;
  if (c.type == CascadeType::Haar) {
    if (c.feature_count > kMaxHaarFeatures || !c.haar_weak || !c.haar_features) return fw::Status::InvalidArg;
  } else {
    if (c.feature_count > kMaxLbpFeatures || !c.lbp_weak || !c.lbp_features) return fw::Status::InvalidArg;
  }
  for (uint32_t s = 0; s < c.stage_count; ++s) {
    if (uint32_t{c.stages[s].first} + c.stages[s].count > c.weak_count) return fw::Status::InvalidArg;
  }
  for (uint32_t w = 0; w < c.weak_count; ++w) {
    const uint16_t f = c.type == CascadeType::Haar ? c.haar_weak[w].feature : c.lbp_weak[w].feature;
    if (f >= c.feature_count) return fw::Status::InvalidArg;
  }
  cascade_ = &c;
  stride_ = 0;
  return fw::Status::Ok;
}

void CascadeDetector::prepareOffsets(uint32_t stride) {
  if (stride == stride_) return;
  stride_ = stride;
  const int32_t st = static_cast<int32_t>(stride);
  const Cascade& c = *cascade_;
  auto corner = [st](int32_t x, int32_t y) { return y * st + x; };
  const int32_t nw = c.width - 2, nh = c.height - 2;
  norm_ofs_[0] = corner(1, 1);
  norm_ofs_[1] = corner(1 + nw, 1);
  norm_ofs_[2] = corner(1, 1 + nh);
  norm_ofs_[3] = corner(1 + nw, 1 + nh);
  norm_area_ = static_cast<float>(nw * nh);
  if (c.type == CascadeType::Haar) {
    for (uint32_t i = 0; i < c.feature_count; ++i) {
      const HaarFeature& f = c.haar_features[i];
      HaarOpt& o = haar_[i];
      o.count = f.count;
      for (uint32_t r = 0; r < 3; ++r) {
        const HaarRect& q = f.rects[r];
        o.weight[r] = r < f.count ? q.weight : 0.0f;
        o.ofs[r][0] = corner(q.x, q.y);
        o.ofs[r][1] = corner(q.x + q.w, q.y);
        o.ofs[r][2] = corner(q.x, q.y + q.h);
        o.ofs[r][3] = corner(q.x + q.w, q.y + q.h);
      }
    }
  } else {
    for (uint32_t i = 0; i < c.feature_count; ++i) {
      const LbpFeature& f = c.lbp_features[i];
      for (int32_t gy = 0; gy < 4; ++gy) {
        for (int32_t gx = 0; gx < 4; ++gx) lbp_[i].ofs[gy * 4 + gx] = corner(f.x + gx * f.w, f.y + gy * f.h);
      }
    }
  }
}

void CascadeDetector::resizeAndIntegrate(const GrayView& img, float sx, float sy, int32_t px0, int32_t py0, uint32_t pw,
                                         uint32_t ph) {
  const int32_t wmax = static_cast<int32_t>(img.width) - 1, hmax = static_cast<int32_t>(img.height) - 1;
  for (uint32_t x = 0; x < pw; ++x) {
    const float fx = (static_cast<float>(px0 + static_cast<int32_t>(x)) + 0.5f) * sx - 0.5f;
    int32_t x0 = static_cast<int32_t>(std::floor(fx));
    int32_t wx = static_cast<int32_t>((fx - static_cast<float>(x0)) * 256.0f);
    if (x0 < 0) x0 = 0, wx = 0;
    if (x0 >= wmax) x0 = wmax, wx = 0;
    col_x0_[x] = x0;
    col_wx_[x] = static_cast<uint8_t>(std::clamp(wx, 0, 255));
  }
  const uint32_t st = pw + 1;
  patch_w_ = pw;
  patch_h_ = ph;
  std::fill(sum_, sum_ + st, 0u);
  std::fill(sqsum_, sqsum_ + st, 0u);
  for (uint32_t y = 0; y < ph; ++y) {
    const float fy = (static_cast<float>(py0 + static_cast<int32_t>(y)) + 0.5f) * sy - 0.5f;
    int32_t y0 = static_cast<int32_t>(std::floor(fy));
    int32_t wy = static_cast<int32_t>((fy - static_cast<float>(y0)) * 256.0f);
    if (y0 < 0) y0 = 0, wy = 0;
    if (y0 >= hmax) y0 = hmax, wy = 0;
    wy = std::clamp(wy, 0, 255);
    const int32_t y1 = std::min(y0 + 1, hmax);
    const uint8_t* r0 = img.data + static_cast<size_t>(y0) * img.stride;
    const uint8_t* r1 = img.data + static_cast<size_t>(y1) * img.stride;
    uint32_t* srow = sum_ + (y + 1) * st;
    uint32_t* qrow = sqsum_ + (y + 1) * st;
    const uint32_t* sprev = sum_ + y * st;
    const uint32_t* qprev = sqsum_ + y * st;
    srow[0] = 0;
    qrow[0] = 0;
    uint32_t acc = 0, acc2 = 0;
    for (uint32_t x = 0; x < pw; ++x) {
      const int32_t x0 = col_x0_[x];
      const int32_t x1 = std::min(x0 + 1, wmax);
      const int32_t wx = col_wx_[x];
      const int32_t top = r0[x0] * (256 - wx) + r0[x1] * wx;
      const int32_t bot = r1[x0] * (256 - wx) + r1[x1] * wx;
      const uint32_t v = static_cast<uint32_t>((top * (256 - wy) + bot * wy + 32768) >> 16);
      acc += v;
      acc2 += v * v;
      srow[x + 1] = sprev[x + 1] + acc;
      qrow[x + 1] = qprev[x + 1] + acc2;
    }
  }
}

int32_t CascadeDetector::evalWindow(uint32_t base) const {
  const Cascade& c = *cascade_;
  const uint32_t* s = sum_ + base;
  if (c.type == CascadeType::Haar) {
    const uint32_t* q = sqsum_ + base;
    const float vs = static_cast<float>(rectSum(s, norm_ofs_));
    const double vq = static_cast<double>(
        static_cast<uint32_t>(q[norm_ofs_[0]] - q[norm_ofs_[1]] - q[norm_ofs_[2]] + q[norm_ofs_[3]]));
    double nf = static_cast<double>(norm_area_) * vq - static_cast<double>(vs) * vs;
    nf = nf > 0.0 ? std::sqrt(nf) : 1.0;
    const float inv = static_cast<float>(1.0 / nf);
    for (uint32_t si = 0; si < c.stage_count; ++si) {
      const CascadeStage& st = c.stages[si];
      float acc = 0.0f;
      const HaarStump* w = c.haar_weak + st.first;
      for (uint32_t k = 0; k < st.count; ++k) {
        const HaarOpt& f = haar_[w[k].feature];
        float v = f.weight[0] * static_cast<float>(rectSum(s, f.ofs[0])) +
                  f.weight[1] * static_cast<float>(rectSum(s, f.ofs[1]));
        if (f.count > 2) v += f.weight[2] * static_cast<float>(rectSum(s, f.ofs[2]));
        acc += (v * inv < w[k].threshold) ? w[k].left : w[k].right;
      }
      if (acc < st.threshold - kThresholdEps) return static_cast<int32_t>(si);
    }
  } else {
    for (uint32_t si = 0; si < c.stage_count; ++si) {
      const CascadeStage& st = c.stages[si];
      float acc = 0.0f;
      const LbpStump* w = c.lbp_weak + st.first;
      for (uint32_t k = 0; k < st.count; ++k) {
        const int32_t* o = lbp_[w[k].feature].ofs;
        auto cell = [s, o](int a, int b, int cc, int d) {
          return static_cast<int32_t>(s[o[a]] - s[o[b]] - s[o[cc]] + s[o[d]]);
        };
        const int32_t cv = cell(5, 6, 9, 10);
        const uint32_t code = (cell(0, 1, 4, 5) >= cv ? 128u : 0u) | (cell(1, 2, 5, 6) >= cv ? 64u : 0u) |
                              (cell(2, 3, 6, 7) >= cv ? 32u : 0u) | (cell(6, 7, 10, 11) >= cv ? 16u : 0u) |
                              (cell(10, 11, 14, 15) >= cv ? 8u : 0u) | (cell(9, 10, 13, 14) >= cv ? 4u : 0u) |
                              (cell(8, 9, 12, 13) >= cv ? 2u : 0u) | (cell(4, 5, 8, 9) >= cv ? 1u : 0u);
        acc += (w[k].subset[code >> 5] & (1u << (code & 31u))) ? w[k].left : w[k].right;
      }
      if (acc < st.threshold - kThresholdEps) return static_cast<int32_t>(si);
    }
  }
  return c.stage_count;
}

uint32_t CascadeDetector::stagesPassed(uint32_t x, uint32_t y) const {
  if (!cascade_ || stride_ == 0 || x + cascade_->width > patch_w_ || y + cascade_->height > patch_h_) return 0;
  return static_cast<uint32_t>(evalWindow(y * stride_ + x));
}

fw::Status CascadeDetector::detect(const GrayView& img, const DetectParams& p, const SearchRegion* region,
                                   FaceList* out, DetectStats* stats) {
  DetectStats local{};
  DetectStats& st = stats ? *stats : local;
  st = DetectStats{};
  if (!out) return fw::Status::InvalidArg;
  out->clear();
  if (!cascade_) return fw::Status::NotReady;
  if (!img.data || img.width == 0 || img.height == 0 || img.width > kMaxFrameWidth || img.height > kMaxFrameHeight ||
      img.stride < img.width)
    return fw::Status::InvalidArg;
  if (!(p.scale_step >= 1.01f && p.scale_step <= 2.0f) || !(p.group_eps > 0.0f && p.group_eps < 1.0f) ||
      !(p.fine_step_factor >= 1.0f))
    return fw::Status::InvalidArg;
  const Cascade& c = *cascade_;
  int32_t rx = 0, ry = 0, rx1 = static_cast<int32_t>(img.width), ry1 = static_cast<int32_t>(img.height);
  float fmin = 0.0f, fmax = 1e9f;
  if (region) {
    rx = std::max(rx, region->x);
    ry = std::max(ry, region->y);
    rx1 = std::min<int64_t>(rx1, int64_t{region->x} + region->w);
    ry1 = std::min<int64_t>(ry1, int64_t{region->y} + region->h);
    fmin = region->min_factor;
    fmax = region->max_factor;
    if (!(fmin <= fmax)) return fw::Status::InvalidArg;
  }
  hits_.clear();
  if (rx1 - rx < c.width || ry1 - ry < c.height) return fw::Status::Ok;

  float factor = 1.0f, first_factor = 0.0f;
  for (uint32_t k = 0; k < kMaxLevelTries; ++k, factor *= p.scale_step) {
    const int32_t win_w = roundi(static_cast<float>(c.width) * factor);
    const int32_t win_h = roundi(static_cast<float>(c.height) * factor);
    if (p.max_size && (win_w > static_cast<int32_t>(p.max_size) || win_h > static_cast<int32_t>(p.max_size))) break;
    const int32_t sw = roundi(static_cast<float>(img.width) / factor);
    const int32_t sh = roundi(static_cast<float>(img.height) / factor);
    if (sw < c.width || sh < c.height) break;
    if (factor > fmax) break;
    if (win_w < static_cast<int32_t>(p.min_size) || win_h < static_cast<int32_t>(p.min_size)) continue;
    if (factor < fmin) continue;
    if (st.levels == kMaxLevels || st.window_cap) break;
    const int32_t px0 = static_cast<int32_t>(std::floor(static_cast<float>(rx) / factor));
    const int32_t py0 = static_cast<int32_t>(std::floor(static_cast<float>(ry) / factor));
    const int32_t px1 = std::min(sw, static_cast<int32_t>(std::ceil(static_cast<float>(rx1) / factor)));
    const int32_t py1 = std::min(sh, static_cast<int32_t>(std::ceil(static_cast<float>(ry1) / factor)));
    if (px1 - px0 < c.width || py1 - py0 < c.height) continue;
    const uint32_t pw = static_cast<uint32_t>(px1 - px0), ph = static_cast<uint32_t>(py1 - py0);
    ++st.levels;
    st.pixels += pw * ph;
    resizeAndIntegrate(img, static_cast<float>(img.width) / static_cast<float>(sw),
                       static_cast<float>(img.height) / static_cast<float>(sh), px0, py0, pw, ph);
    prepareOffsets(pw + 1);
    if (first_factor == 0.0f) first_factor = factor;
    const int32_t step = factor > p.fine_step_factor * first_factor ? 1 : 2;
    // Windows sit on the level's global grid (multiples of step), as in a full-frame scan.
    const int32_t x_first = ((px0 + step - 1) / step) * step - px0;
    const int32_t y_first = ((py0 + step - 1) / step) * step - py0;
    const int32_t x_last = static_cast<int32_t>(pw) - c.width, y_last = static_cast<int32_t>(ph) - c.height;
    for (int32_t y = y_first; y <= y_last && !st.window_cap; y += step) {
      for (int32_t x = x_first; x <= x_last; x += step) {
        if (st.windows >= p.max_windows) {
          st.window_cap = 1;
          break;
        }
        ++st.windows;
        if (evalWindow(static_cast<uint32_t>(y) * stride_ + static_cast<uint32_t>(x)) == c.stage_count) {
          ++st.raw_hits;
          const RawHit h{roundi(static_cast<float>(px0 + x) * factor), roundi(static_cast<float>(py0 + y) * factor),
                         win_w, win_h};
          if (!hits_.push(h)) st.hit_cap = 1;
        }
      }
    }
  }
  group(p, out);
  return fw::Status::Ok;
}

void CascadeDetector::group(const DetectParams& p, FaceList* out) {
  const uint32_t n = static_cast<uint32_t>(hits_.size());
  if (p.min_neighbors == 0) {
    for (uint32_t i = 0; i < n && out->size() < kMaxFaces; ++i) {
      const RawHit& h = hits_[i];
      (void)out->push(FaceBox{h.x, h.y, h.w, h.h, 1});
    }
    return;
  }
  // Partition (union-find) by OpenCV's SimilarRects predicate.
  for (uint32_t i = 0; i < n; ++i) labels_[i] = static_cast<uint16_t>(i);
  auto root = [this](uint32_t i) {
    while (labels_[i] != i) {
      labels_[i] = labels_[labels_[i]];
      i = labels_[i];
    }
    return i;
  };
  for (uint32_t i = 0; i < n; ++i) {
    const RawHit& a = hits_[i];
    for (uint32_t j = i + 1; j < n; ++j) {
      const RawHit& b = hits_[j];
      const float delta = p.group_eps * static_cast<float>(std::min(a.w, b.w) + std::min(a.h, b.h)) * 0.5f;
      if (std::abs(a.x - b.x) <= delta && std::abs(a.y - b.y) <= delta && std::abs(a.x + a.w - b.x - b.w) <= delta &&
          std::abs(a.y + a.h - b.y - b.h) <= delta) {
        const uint32_t ra = root(i), rb = root(j);
        if (ra != rb) labels_[std::max(ra, rb)] = static_cast<uint16_t>(std::min(ra, rb));
      }
    }
  }
  // Clusters: average box and member count, kept in place of the cluster root's hit.
  static_assert(kMaxRawHits <= 65535);
  uint32_t nclusters = 0;
  for (uint32_t i = 0; i < n; ++i) slot_of_root_[i] = 0xFFFF;
  for (uint32_t i = 0; i < n; ++i) {
    const uint32_t r = root(i);
    if (slot_of_root_[r] == 0xFFFF) {
      if (nclusters == kMaxClusters) continue;  // more clusters than slots: the extra ones are dropped
      slot_of_root_[r] = static_cast<uint16_t>(nclusters);
      acc_[nclusters++] = ClusterAcc{0, 0, 0, 0, 0};
    }
    ClusterAcc& a = acc_[slot_of_root_[r]];
    a.x += hits_[i].x;
    a.y += hits_[i].y;
    a.w += hits_[i].w;
    a.h += hits_[i].h;
    ++a.count;
  }
  for (uint32_t k = 0; k < nclusters; ++k) {
    const float s = 1.0f / static_cast<float>(acc_[k].count);
    boxes_[k] =
        FaceBox{roundi(static_cast<float>(acc_[k].x) * s), roundi(static_cast<float>(acc_[k].y) * s),
                roundi(static_cast<float>(acc_[k].w) * s), roundi(static_cast<float>(acc_[k].h) * s), acc_[k].count};
  }
  // Keep clusters above the threshold that are not inside a stronger cluster (OpenCV's second pass).
  for (uint32_t i = 0; i < nclusters; ++i) {
    const FaceBox& r1 = boxes_[i];
    const int32_t n1 = static_cast<int32_t>(r1.neighbors);
    if (n1 <= static_cast<int32_t>(p.min_neighbors)) continue;
    bool inside = false;
    for (uint32_t j = 0; j < nclusters && !inside; ++j) {
      if (i == j) continue;
      const FaceBox& r2 = boxes_[j];
      const int32_t n2 = static_cast<int32_t>(r2.neighbors);
      if (n2 <= static_cast<int32_t>(p.min_neighbors)) continue;
      const int32_t dx = roundi(static_cast<float>(r2.w) * p.group_eps);
      const int32_t dy = roundi(static_cast<float>(r2.h) * p.group_eps);
      inside = r1.x >= r2.x - dx && r1.y >= r2.y - dy && r1.x + r1.w <= r2.x + r2.w + dx &&
               r1.y + r1.h <= r2.y + r2.h + dy && (n2 > std::max(3, n1) || n1 < 3);
    }
    if (inside) continue;
    if (out->size() < kMaxFaces) {
      (void)out->push(r1);
    } else {
      // Full: replace the weakest kept box when this one is stronger.
      uint32_t weakest = 0;
      for (uint32_t k = 1; k < out->size(); ++k)
        if ((*out)[k].neighbors < (*out)[weakest].neighbors) weakest = k;
      if ((*out)[weakest].neighbors < r1.neighbors) (*out)[weakest] = r1;
    }
  }
  // Strongest first (then larger), insertion sort on at most kMaxFaces entries.
  auto before = [](const FaceBox& a, const FaceBox& b) {
    return a.neighbors != b.neighbors ? a.neighbors > b.neighbors : a.w * a.h > b.w * b.h;
  };
  for (uint32_t i = 1; i < out->size(); ++i) {
    const FaceBox v = (*out)[i];
    uint32_t j = i;
    while (j > 0 && before(v, (*out)[j - 1])) {
      (*out)[j] = (*out)[j - 1];
      --j;
    }
    (*out)[j] = v;
  }
}

}  // namespace rt::face
