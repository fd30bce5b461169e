#include "drivers/kinect2/depth_decoder.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#elif defined(__aarch64__) && defined(__ARM_NEON)
#include <arm_neon.h>
#endif

namespace kinect2 {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr float kTwoPi = static_cast<float>(2.0 * kPi);
//! P0 table units: radians per count.
constexpr double kP0RadPerCount = 0.000031 * kPi;
//! Unit vector along the modulation frequencies (80, 16, 120 MHz): the unwrapped phases of a true
//! distance lie on this line.
constexpr double kFreqNorm = 145.1206396;  // sqrt(80^2 + 16^2 + 120^2)
constexpr float kDir[3] = {static_cast<float>(80.0 / kFreqNorm), static_cast<float>(16.0 / kFreqNorm),
                           static_cast<float>(120.0 / kFreqNorm)};
constexpr float kLog2Of10 = 3.321928f;

bool finitePositive(float v) { return std::isfinite(v) && v > 0.0f; }

//! floor() for |v| < 2^31 by an integer conversion (exact; vectorises without SSE4.1's rounding).
inline float floorExact(float v) {
  const float t = static_cast<float>(static_cast<int32_t>(v));
  return t > v ? t - 1.0f : t;
}

//! A pixel's outcome in the row's state buffer.
enum Outcome : int32_t { kValid = 0, kWeak = 1, kSaturated = 2, kUnconfident = 3, kOutOfRange = 4 };
//! Added to kValid or kOutOfRange while the confidence test waits for the power of the amplitude.
constexpr int32_t kPending = 8;
//! The value of the saturation code (expandCode(kSaturatedCode)); no other code expands to it.
constexpr float kSaturatedValue = 32767.0f;

void distort(const DepthParams& c, double x, double y, double& xd, double& yd) {
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (c.k1 + r2 * (c.k2 + r2 * c.k3));
  xd = x * radial + 2.0 * c.p1 * x * y + c.p2 * (r2 + 2.0 * x * x);
  yd = y * radial + c.p1 * (r2 + 2.0 * y * y) + 2.0 * c.p2 * x * y;
}

}  // namespace

bool DepthDecoder::undistort(const DepthParams& c, double xd, double yd, double& xu, double& yu) {
  double x = xd, y = yd;
  for (int it = 0; it < 50; ++it) {
    double fx, fy;
    distort(c, x, y, fx, fy);
    fx -= xd;
    fy -= yd;
    // Jacobian of distort() at (x, y).
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (c.k1 + r2 * (c.k2 + r2 * c.k3));
    const double dradial = c.k1 + r2 * (2.0 * c.k2 + 3.0 * c.k3 * r2);  // d radial / d r2
    const double j11 = radial + 2.0 * x * x * dradial + 2.0 * c.p1 * y + 6.0 * c.p2 * x;
    const double j12 = 2.0 * x * y * dradial + 2.0 * c.p1 * x + 2.0 * c.p2 * y;
    const double j21 = 2.0 * x * y * dradial + 2.0 * c.p1 * x + 2.0 * c.p2 * y;
    const double j22 = radial + 2.0 * y * y * dradial + 6.0 * c.p1 * y + 2.0 * c.p2 * x;
    const double det = j11 * j22 - j12 * j21;
    if (!(std::fabs(det) > 1e-12)) return false;
    const double dx = (j22 * fx - j12 * fy) / det;
    const double dy = (j11 * fy - j21 * fx) / det;
    x -= dx;
    y -= dy;
    if (std::fabs(dx) < 1e-14 && std::fabs(dy) < 1e-14) {
      xu = x;
      yu = y;
      return std::isfinite(x) && std::isfinite(y);
    }
  }
  xu = x;
  yu = y;
  double cx, cy;
  distort(c, x, y, cx, cy);
  return std::fabs(cx - xd) < 1e-9 && std::fabs(cy - yd) < 1e-9;
}

fw::Status DepthDecoder::start(const DepthParams& cam, const uint8_t* p0_answer, std::size_t p0_len,
                               const DecoderOptions& opt, hal::TofFrame& frame) {
  started_ = false;
  if (p0_answer == nullptr || p0_len < kP0TablesBytes) return fw::Status::InvalidArg;
  if (!finitePositive(cam.fx) || !finitePositive(cam.fy) || !std::isfinite(cam.cx) || !std::isfinite(cam.cy))
    return fw::Status::InvalidArg;
  const DecoderParams& p = opt.params;
  if (!(p.min_depth_mm >= 0.0f && p.max_depth_mm > p.min_depth_mm) || !finitePositive(p.ab_multiplier))
    return fw::Status::InvalidArg;
  p_ = p;
  const uint32_t step = opt.decimate ? 2u : 1u;
  out_w_ = static_cast<uint16_t>(kWidth / step);
  out_h_ = static_cast<uint16_t>(kHeight / step);
  const uint32_t n = uint32_t{out_w_} * out_h_;
  for (auto* a : {&p0_turns_[0], &p0_turns_[1], &p0_turns_[2], &zscale_, &xu_, &yu_, &radial_})
    if (a->reserve(n) != fw::Status::Ok) return fw::Status::NoSpace;
  if (samples_.reserve(std::size_t{9} * out_w_) != fw::Status::Ok || state_.reserve(out_w_) != fw::Status::Ok ||
      off_line2_.reserve(out_w_) != fw::Status::Ok || amp_conf_.reserve(out_w_) != fw::Status::Ok)
    return fw::Status::NoSpace;
  fw::Status s = frame.reserve(out_w_, out_h_);
  if (s != fw::Status::Ok) return s;
  step_ = step;

  uint32_t diverged = 0;
  for (uint32_t r = 0; r < out_h_; ++r) {
    for (uint32_t c = 0; c < out_w_; ++c) {
      const uint32_t row = r * step, col = c * step;  // pixel of the full output image
      const uint32_t i = r * out_w_ + c;
      for (int f = 0; f < 3; ++f)
        p0_turns_[f][i] = static_cast<float>(kP0RadPerCount * p0Entry(p0_answer, f, row * kWidth + col) / (2.0 * kPi));
      double xu = 0, yu = 0;
      const double xd = (col + 0.5 - cam.cx) / cam.fx;
      const double yd = (row + 0.5 - cam.cy) / cam.fy;
      if (!undistort(cam, xd, yd, xu, yu)) {
        ++diverged;
        xu = xd;
        yu = yd;
      }
      const double radial = std::sqrt(xu * xu + yu * yu + 1.0);
      radial_[i] = static_cast<float>(radial);
      zscale_[i] = static_cast<float>(double{kPhaseUnitMm} / radial);
      xu_[i] = static_cast<float>(xu);
      yu_[i] = static_cast<float>(yu);
    }
  }
  if (diverged > n / 100) return fw::Status::InvalidArg;  // distortion the model cannot invert

  const double steps[3] = {0.0, 2.0 * kPi / 3.0, 4.0 * kPi / 3.0};
  for (int k = 0; k < 3; ++k) {
    cos_step_[k] = static_cast<float>(std::cos(steps[k]));
    sin_step_[k] = static_cast<float>(std::sin(steps[k]));
  }
  conf_scale_ = std::exp(p_.ab_confidence_offset * kLog2Of10);
  // A raw row holds its samples in slot order: slot s is column 4 (s mod 128) + s / 128, 11 bits each,
  // so a group of 8 slots is 11 whole bytes. The full grid needs every slot; the decimated grid the even
  // columns, slots 0..127 and 256..383.
  for (uint32_t slot = 0; slot < kWidth; ++slot) {
    const uint32_t col = 4 * (slot & 127u) + (slot >> 7);
    slot_col_[slot] = static_cast<uint16_t>(col / step);
  }
  if (step == 1) {
    group_first_[0] = 0;
    group_count_[0] = kWidth / 8;
    group_count_[1] = 0;
  } else {
    group_first_[0] = 0;
    group_count_[0] = 128 / 8;
    group_first_[1] = 256 / 8;
    group_count_[1] = 128 / 8;
  }
  for (uint32_t code = 0; code < 2048; ++code) code_value_[code] = static_cast<float>(expandCode(code));
  intr_.fx = cam.fx / static_cast<float>(step);
  intr_.fy = cam.fy / static_cast<float>(step);
  intr_.cx = (cam.cx - 0.5f) / static_cast<float>(step);
  intr_.cy = (cam.cy - 0.5f) / static_cast<float>(step);
  frame.intrinsics = intr_;
  started_ = true;
  return fw::Status::Ok;
}

std::size_t DepthDecoder::reservedBytes() const {
  const std::size_t floats = p0_turns_[0].size() * 7 + samples_.size() + off_line2_.size() + amp_conf_.size();
  return floats * sizeof(float) + state_.size() * sizeof(int32_t);
}

void DepthDecoder::unpackRow(const uint8_t* raw, uint32_t raw_row) {
  // The sensor stores the two halves of the image outwards from the middle row.
  const uint32_t stored = raw_row < kHeight / 2 ? raw_row + kHeight / 2 : (kHeight - 1) - raw_row;
  for (uint32_t img = 0; img < 9; ++img) {
    const uint8_t* row = raw + std::size_t{kImageBytes} * img + std::size_t{kRowBytes} * stored;
    float* dst = samples_.data() + std::size_t{out_w_} * img;
    for (int run = 0; run < 2; ++run) {
      const uint32_t g0 = group_first_[run], g1 = g0 + group_count_[run];
      for (uint32_t g = g0; g < g1; ++g) {
        const uint8_t* b = row + 11 * g;
        uint64_t lo = 0;
        for (int k = 7; k >= 0; --k) lo = (lo << 8) | b[k];
        const uint32_t hi = b[8] | (uint32_t{b[9]} << 8) | (uint32_t{b[10]} << 16);
        const uint32_t codes[8] = {static_cast<uint32_t>(lo) & 0x7ffu,
                                   static_cast<uint32_t>(lo >> 11) & 0x7ffu,
                                   static_cast<uint32_t>(lo >> 22) & 0x7ffu,
                                   static_cast<uint32_t>(lo >> 33) & 0x7ffu,
                                   static_cast<uint32_t>(lo >> 44) & 0x7ffu,
                                   (static_cast<uint32_t>(lo >> 55) | (hi << 9)) & 0x7ffu,
                                   (hi >> 2) & 0x7ffu,
                                   (hi >> 13) & 0x7ffu};
        const uint16_t* cols = slot_col_ + 8 * g;
        for (int k = 0; k < 8; ++k) dst[cols[k]] = code_value_[codes[k]];
      }
    }
  }
}

namespace {

//! The row loop's inputs and outputs; every pointer is its own array (no aliasing).
struct RowArgs {
  const float* __restrict m;  // 9 x w samples
  const float* __restrict p0a;
  const float* __restrict p0b;
  const float* __restrict p0c;
  const float* __restrict zscale;
  const float* __restrict xu;
  const float* __restrict yu;
  const float* __restrict radial;
  float* __restrict x;
  float* __restrict y;
  float* __restrict z;
  float* __restrict dist;
  uint16_t* __restrict amp;
  uint16_t* __restrict grey;
  int32_t* __restrict state;
  float* __restrict off_line2;
  float* __restrict amp_conf;
};

struct RowConsts {
  float cs[3], sn[3];
  float amp_scale[3];
  float individual_ab_threshold, ab_threshold, amplitude_output_scale;
  float min_conf2, max_conf2;
  float phase_offset, min_depth_mm, max_depth_mm;
  bool conf_on_min;
};

// Four lanes of float and int32 (the compilers' generic vectors: SSE2 on x86-64, NEON on aarch64). Every
// operation is the IEEE operation of its lane, as in scalar code.
typedef float F4 __attribute__((vector_size(16)));
typedef int32_t I4 __attribute__((vector_size(16)));
constexpr uint32_t kLanes = 4;

inline F4 load4(const float* p) {
  F4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void store4(float* p, F4 v) { std::memcpy(p, &v, sizeof v); }
inline F4 splat(float v) { return F4{v, v, v, v}; }
inline I4 splatI(int32_t v) { return I4{v, v, v, v}; }
//! Lane by lane m ? a : b, for a mask of comparisons (every bit set or none).
inline F4 sel(I4 m, F4 a, F4 b) {
  return reinterpret_cast<F4>((m & reinterpret_cast<I4>(a)) | (~m & reinterpret_cast<I4>(b)));
}
inline I4 selI(I4 m, I4 a, I4 b) { return (m & a) | (~m & b); }
inline F4 sqrt4(F4 v) {
#if defined(__SSE2__)
  return reinterpret_cast<F4>(_mm_sqrt_ps(reinterpret_cast<__m128>(v)));
#elif defined(__aarch64__) && defined(__ARM_NEON)
  return reinterpret_cast<F4>(vsqrtq_f32(reinterpret_cast<float32x4_t>(v)));
#else
  return F4{std::sqrt(v[0]), std::sqrt(v[1]), std::sqrt(v[2]), std::sqrt(v[3])};
#endif
}
inline F4 abs4(F4 v) { return sel(v < splat(0.0f), -v, v); }
inline F4 min4(F4 a, F4 b) { return sel(b < a, b, a); }  // std::min(a, b)
inline F4 max4(F4 a, F4 b) { return sel(a < b, b, a); }  // std::max(a, b)
//! floorExact() in each lane.
inline F4 floor4(F4 v) {
  const F4 t = __builtin_convertvector(__builtin_convertvector(v, I4), F4);
  return sel(t > v, t - splat(1.0f), t);
}
//! atan2Turns() in each lane: the same operations in the same order.
inline F4 atan2Turns4(F4 y, F4 x) {
  const F4 ax = abs4(x), ay = abs4(y);
  const I4 steep = ax < ay;
  const F4 hi = sel(steep, ay, ax);
  const F4 lo = sel(steep, ax, ay);
  const F4 t = lo / sel(hi > splat(0.0f), hi, splat(1.0f));
  const F4 u = t * t;
  F4 p = splat(kAtanC[7]);
  for (int c = 6; c >= 0; --c) p = p * u + splat(kAtanC[c]);
  F4 r = p * t;
  r = sel(steep, splat(0.25f) - r, r);
  r = sel(x < splat(0.0f), splat(0.5f) - r, r);
  return sel(y < splat(0.0f), -r, r);
}

// The per-pixel decode of one row, four pixels at a time and without branches (`w` a multiple of 4).
void decodeRowLoop(const RowArgs& a, const RowConsts& k, uint32_t w) {
  // Scale of each frequency's phase (in cycles) to the common unwrapping scale, on which one cycle of the
  // 16 MHz frequency spans 15, of 80 MHz 3 and of 120 MHz 2 (30 is the whole unambiguous range).
  constexpr float kCycleScale[3] = {3.0f, 15.0f, 2.0f};
  const F4 zero = splat(0.0f);
  for (uint32_t i = 0; i < w; i += kLanes) {
    I4 saturated = splatI(0);
    F4 amp[3], cyc[3];
    const float* p0[3] = {a.p0a, a.p0b, a.p0c};
    for (int f = 0; f < 3; ++f) {
      F4 re = zero, im = zero;
      for (int s = 0; s < 3; ++s) {
        const F4 v = load4(a.m + std::size_t{w} * (3 * f + s) + i);
        saturated |= v == splat(kSaturatedValue);
        re += v * splat(k.cs[s]);
        im -= v * splat(k.sn[s]);
      }
      amp[f] = sqrt4(re * re + im * im) * splat(k.amp_scale[f]);
      const F4 turns = atan2Turns4(im, re) + load4(p0[f] + i);
      cyc[f] = turns - floor4(turns);
    }
    const F4 amp_min = min4(min4(amp[0], amp[1]), amp[2]);
    const F4 amp_max = max4(max4(amp[0], amp[1]), amp[2]);
    const F4 amp_sum = amp[0] + amp[1] + amp[2];
    const F4 amp_out = min4(amp_sum * splat(1.0f / 3.0f) * splat(k.amplitude_output_scale), splat(65535.0f));
    const I4 weak = (amp_min < splat(k.individual_ab_threshold)) | (amp_sum < splat(k.ab_threshold));

    // Unwrapping on the common scale: the 80 MHz phase against the 16 MHz one (5 of its cycles to one),
    // then the 15-unit ambiguity left by that pair against the 120 MHz phase's parity, then the 120 MHz
    // phase against the result.
    const F4 s80 = cyc[0] * splat(kCycleScale[0]);
    const F4 s16w = cyc[1] * splat(kCycleScale[1]);
    const F4 s120 = cyc[2] * splat(kCycleScale[2]);
    const F4 u80w = s80 + splat(3.0f) * floor4((s16w - s80) * splat(1.0f / 3.0f) + splat(0.5f));
    const F4 gap = abs4(u80w - s120);
    const F4 parity = gap - splat(2.0f) * floor4(gap * splat(0.5f));  // in [0, 2)
    const I4 odd = (parity > splat(0.5f)) & (parity < splat(1.5f));
    const F4 u80 = sel(odd, u80w + splat(15.0f), u80w);
    const F4 s16 = sel(odd, s16w + splat(15.0f), s16w);
    const F4 u120 = s120 + splat(2.0f) * floor4((u80 - s120) * splat(0.5f) + splat(0.5f));
    // Unwrapped phases in cycles of each frequency; a true distance puts them on the frequency line.
    const F4 c80 = u80 / splat(kCycleScale[0]), c16 = s16 / splat(kCycleScale[1]), c120 = u120 / splat(kCycleScale[2]);
    F4 phase = (c80 + c16 + c120) * splat(1.0f / 3.0f);
    const F4 v0 = c80 * splat(kTwoPi), v1 = c16 * splat(kTwoPi), v2 = c120 * splat(kTwoPi);
    const F4 e0 = v1 * splat(kDir[2]) - v2 * splat(kDir[1]);
    const F4 e1 = v2 * splat(kDir[0]) - v0 * splat(kDir[2]);
    const F4 e2 = v0 * splat(kDir[1]) - v1 * splat(kDir[0]);
    const F4 off_line2 = e0 * e0 + e1 * e1 + e2 * e2;
    // The clamped confidence curve passes every pixel within its lower clamp and fails every one beyond
    // its upper clamp; between the two the pixel is pending (decided after the loop).
    const I4 conf_fail = ~(phase > zero) | ~(off_line2 <= splat(k.max_conf2));
    const I4 conf_sure = off_line2 <= splat(k.min_conf2);
    phase += splat(k.phase_offset);

    // Phase to depth along the optical axis, with the illuminator's offset from the lens (both divisions
    // made on every pixel, by 1 where the divisor is 0: such pixels are out of range or unconfident).
    const F4 xu = load4(a.xu + i);
    const F4 linear = load4(a.zscale + i) * phase;
    const F4 path = splat(2.0f * DepthDecoder::kPhaseUnitMm) * phase;
    const F4 path2 = path * path;
    const F4 den =
        splat(1.0f) - linear * xu * splat(DepthDecoder::kIlluminatorTermMm) / sel(path2 > zero, path2, splat(1.0f));
    const I4 den_ok = den != zero;
    const F4 quot = linear / sel(den_ok, den, splat(1.0f));
    const F4 depth = sel(den_ok & (quot > zero), quot, zero);
    const I4 in_range = (depth >= splat(k.min_depth_mm)) & (depth <= splat(k.max_depth_mm));

    I4 st = selI(in_range, splatI(kValid), splatI(kOutOfRange));
    st = selI(conf_sure, st, st + splatI(kPending));
    st = selI(conf_fail, splatI(kUnconfident), st);
    st = selI(weak, splatI(kWeak), st);
    st = selI(saturated, splatI(kSaturated), st);
    const I4 good = (st == splatI(kValid)) | (st == splatI(kValid + kPending));
    const F4 zm = sel(good, depth * splat(0.001f), zero);
    store4(a.z + i, zm);
    store4(a.x + i, xu * zm);
    store4(a.y + i, load4(a.yu + i) * zm);
    store4(a.dist + i, load4(a.radial + i) * zm);
    const I4 amp_i = selI(saturated, splatI(65535), __builtin_convertvector(amp_out, I4));
    for (uint32_t l = 0; l < kLanes; ++l) {
      a.amp[i + l] = static_cast<uint16_t>(amp_i[l]);
      a.grey[i + l] = static_cast<uint16_t>(amp_i[l]);
    }
    std::memcpy(a.state + i, &st, sizeof st);
    store4(a.off_line2 + i, off_line2);
    store4(a.amp_conf + i, k.conf_on_min ? amp_min : amp_max);
  }
}

}  // namespace

void DepthDecoder::decodeRow(uint32_t base, hal::TofFrame& out) {
  const uint32_t w = out_w_;
  RowArgs a{samples_.data(),
            p0_turns_[0].data() + base,
            p0_turns_[1].data() + base,
            p0_turns_[2].data() + base,
            zscale_.data() + base,
            xu_.data() + base,
            yu_.data() + base,
            radial_.data() + base,
            out.x.data() + base,
            out.y.data() + base,
            out.z.data() + base,
            out.distance_m.data() + base,
            out.amplitude.data() + base,
            out.grey.data() + base,
            state_.data(),
            off_line2_.data(),
            amp_conf_.data()};
  RowConsts k{};
  for (int s = 0; s < 3; ++s) {
    k.cs[s] = cos_step_[s];
    k.sn[s] = sin_step_[s];
    k.amp_scale[s] = p_.ab_multiplier_per_freq[s] * p_.ab_multiplier;
  }
  k.individual_ab_threshold = p_.individual_ab_threshold;
  k.ab_threshold = p_.ab_threshold;
  k.amplitude_output_scale = p_.amplitude_output_scale;
  k.min_conf2 = p_.min_dealias_confidence * p_.min_dealias_confidence;
  k.max_conf2 = p_.max_dealias_confidence * p_.max_dealias_confidence;
  k.phase_offset = p_.phase_offset;
  k.min_depth_mm = p_.min_depth_mm;
  k.max_depth_mm = p_.max_depth_mm;
  k.conf_on_min = p_.ab_confidence_slope > 0.0f;
  decodeRowLoop(a, k, w);

  // The sensor's border columns (raw columns 0 and 511) carry no samples.
  for (uint32_t c : {0u, (kWidth - 1u) / step_}) {
    if (c * step_ != 0 && c * step_ != kWidth - 1u) continue;
    a.x[c] = a.y[c] = a.z[c] = a.dist[c] = 0.0f;
    a.amp[c] = a.grey[c] = 0;
    a.state[c] = kWeak;
  }
  // The pending pixels: the confidence curve between its clamps.
  for (uint32_t c = 0; c < w; ++c) {
    if (a.state[c] < kPending) continue;
    float allowed = std::pow(a.amp_conf[c], p_.ab_confidence_slope) * conf_scale_;
    allowed = std::min(p_.max_dealias_confidence, std::max(p_.min_dealias_confidence, allowed));
    if (a.off_line2[c] <= allowed * allowed) {
      a.state[c] -= kPending;
    } else {
      a.state[c] = kUnconfident;
      a.x[c] = a.y[c] = a.z[c] = a.dist[c] = 0.0f;
    }
  }
  uint32_t counts[5] = {};
  for (uint32_t c = 0; c < w; ++c) {
    const int32_t st = a.state[c];
    for (int32_t o = 0; o < 5; ++o) counts[o] += st == o ? 1u : 0u;
  }
  stats_.valid += counts[kValid];
  stats_.weak += counts[kWeak];
  stats_.saturated += counts[kSaturated];
  stats_.unconfident += counts[kUnconfident];
  stats_.out_of_range += counts[kOutOfRange];
}

fw::Status DepthDecoder::decode(const uint8_t* raw, std::size_t len, hal::TofFrame& out) {
  if (!started_) return fw::Status::NotReady;
  if (raw == nullptr || len < std::size_t{kImageBytes} * 9) return fw::Status::InvalidArg;
  const uint32_t n = uint32_t{out_w_} * out_h_;
  if (out.capacity() < n) return fw::Status::InvalidArg;
  out.width = out_w_;
  out.height = out_h_;
  out.has_amplitude = true;
  out.intrinsics = intr_;
  stats_ = {};
  for (uint32_t r = 0; r < out_h_; ++r) {
    const uint32_t row = r * step_;       // row of the full output image
    unpackRow(raw, (kHeight - 1) - row);  // the raw images run bottom to top
    decodeRow(r * out_w_, out);
  }
  return fw::Status::Ok;
}

}  // namespace kinect2
