#include "drivers/kinect2/depth_decoder.hpp"

#include <algorithm>
#include <cmath>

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
  if (table_.reserve(n) != fw::Status::Ok) return fw::Status::NoSpace;
  fw::Status s = frame.reserve(out_w_, out_h_);
  if (s != fw::Status::Ok) return s;

  uint32_t diverged = 0;
  for (uint32_t r = 0; r < out_h_; ++r) {
    for (uint32_t c = 0; c < out_w_; ++c) {
      const uint32_t row = r * step, col = c * step;  // pixel of the full output image
      PixelTable& t = table_[r * out_w_ + c];
      for (int f = 0; f < 3; ++f)
        t.p0[f] = static_cast<float>(-kP0RadPerCount * p0Entry(p0_answer, f, row * kWidth + col));
      double xu = 0, yu = 0;
      const double xd = (col + 0.5 - cam.cx) / cam.fx;
      const double yd = (row + 0.5 - cam.cy) / cam.fy;
      if (!undistort(cam, xd, yd, xu, yu)) {
        ++diverged;
        xu = xd;
        yu = yd;
      }
      const double radial = std::sqrt(xu * xu + yu * yu + 1.0);
      t.radial = static_cast<float>(radial);
      t.zscale = static_cast<float>(double{kPhaseUnitMm} / radial);
      t.xu = static_cast<float>(xu);
      t.yu = static_cast<float>(yu);
      t.raw_x = col;
      t.raw_y = (kHeight - 1) - row;  // the raw images run bottom to top
    }
  }
  if (diverged > n / 100) return fw::Status::InvalidArg;  // distortion the model cannot invert

  const double steps[3] = {0.0, 2.0 * kPi / 3.0, 4.0 * kPi / 3.0};
  for (int k = 0; k < 3; ++k) {
    cos_step_[k] = static_cast<float>(std::cos(steps[k]));
    sin_step_[k] = static_cast<float>(std::sin(steps[k]));
  }
  conf_scale_ = std::exp(p_.ab_confidence_offset * kLog2Of10);
  intr_.fx = cam.fx / static_cast<float>(step);
  intr_.fy = cam.fy / static_cast<float>(step);
  intr_.cx = (cam.cx - 0.5f) / static_cast<float>(step);
  intr_.cy = (cam.cy - 0.5f) / static_cast<float>(step);
  frame.intrinsics = intr_;
  started_ = true;
  return fw::Status::Ok;
}

std::size_t DepthDecoder::reservedBytes() const { return table_.size() * sizeof(PixelTable); }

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
  const float amp_scale[3] = {p_.ab_multiplier_per_freq[0] * p_.ab_multiplier,
                              p_.ab_multiplier_per_freq[1] * p_.ab_multiplier,
                              p_.ab_multiplier_per_freq[2] * p_.ab_multiplier};
  // Scale of each frequency's phase (in cycles) to the common unwrapping scale, on which one cycle of the
  // 16 MHz frequency spans 15, of 80 MHz 3 and of 120 MHz 2 (30 is the whole unambiguous range).
  constexpr float kCycleScale[3] = {3.0f, 15.0f, 2.0f};

  for (uint32_t i = 0; i < n; ++i) {
    const PixelTable& t = table_[i];
    float* zp = out.z.data() + i;
    float* xp = out.x.data() + i;
    float* yp = out.y.data() + i;
    float* dp = out.distance_m.data() + i;
    uint16_t* ap = out.amplitude.data() + i;
    *zp = *xp = *yp = *dp = 0.0f;
    *ap = 0;
    out.grey[i] = 0;
    if (t.raw_x < 1 || t.raw_x > kWidth - 2u) {  // the sensor's border columns carry no samples
      ++stats_.weak;
      continue;
    }
    const uint32_t bit = rawSampleBit(t.raw_x, t.raw_y);
    float cycles[3], amp[3];
    bool saturated = false;
    for (int f = 0; f < 3; ++f) {
      float re = 0.0f, im = 0.0f;
      for (int k = 0; k < 3; ++k) {
        const uint32_t code = readCode(raw + std::size_t{kImageBytes} * (3 * f + k), bit);
        if (code == kSaturatedCode) saturated = true;
        const float m = static_cast<float>(expandCode(code));
        re += m * cos_step_[k];
        im -= m * sin_step_[k];
      }
      amp[f] = std::sqrt(re * re + im * im) * amp_scale[f];
      float ph = std::atan2(im, re) - t.p0[f];
      ph -= kTwoPi * std::floor(ph / kTwoPi);
      cycles[f] = ph / kTwoPi;
    }
    if (saturated) {
      ++stats_.saturated;
      *ap = 65535;
      out.grey[i] = 65535;
      continue;
    }
    const float amp_min = std::min(std::min(amp[0], amp[1]), amp[2]);
    const float amp_max = std::max(std::max(amp[0], amp[1]), amp[2]);
    const float amp_sum = amp[0] + amp[1] + amp[2];
    const float amp_out = std::min(amp_sum * (1.0f / 3.0f) * p_.amplitude_output_scale, 65535.0f);
    *ap = static_cast<uint16_t>(amp_out);
    out.grey[i] = *ap;
    if (amp_min < p_.individual_ab_threshold || amp_sum < p_.ab_threshold) {
      ++stats_.weak;
      continue;
    }

    // Unwrapping on the common scale: the 80 MHz phase against the 16 MHz one (5 of its cycles to one),
    // then the 15-unit ambiguity left by that pair against the 120 MHz phase's parity, then the 120 MHz
    // phase against the result.
    const float s80 = cycles[0] * kCycleScale[0];
    float s16 = cycles[1] * kCycleScale[1];
    const float s120 = cycles[2] * kCycleScale[2];
    float u80 = s80 + 3.0f * std::floor((s16 - s80) * (1.0f / 3.0f) + 0.5f);
    const float gap = std::fabs(u80 - s120);
    const float parity = gap - 2.0f * std::floor(gap * 0.5f);  // in [0, 2)
    if (parity > 0.5f && parity < 1.5f) {
      u80 += 15.0f;
      s16 += 15.0f;
    }
    const float u120 = s120 + 2.0f * std::floor((u80 - s120) * 0.5f + 0.5f);
    // Unwrapped phases in cycles of each frequency; a true distance puts them on the frequency line.
    const float c80 = u80 / kCycleScale[0], c16 = s16 / kCycleScale[1], c120 = u120 / kCycleScale[2];
    float phase = (c80 + c16 + c120) * (1.0f / 3.0f);
    if (phase < 0.0f) {
      ++stats_.unconfident;
      continue;
    }
    const float v0 = c80 * kTwoPi, v1 = c16 * kTwoPi, v2 = c120 * kTwoPi;
    const float e0 = v1 * kDir[2] - v2 * kDir[1];
    const float e1 = v2 * kDir[0] - v0 * kDir[2];
    const float e2 = v0 * kDir[1] - v1 * kDir[0];
    const float off_line2 = e0 * e0 + e1 * e1 + e2 * e2;
    const float amp_conf = p_.ab_confidence_slope > 0.0f ? amp_min : amp_max;
    float allowed = std::pow(amp_conf, p_.ab_confidence_slope) * conf_scale_;
    allowed = std::min(p_.max_dealias_confidence, std::max(p_.min_dealias_confidence, allowed));
    if (!(off_line2 <= allowed * allowed) || !(phase > 0.0f)) {
      ++stats_.unconfident;
      continue;
    }
    phase += p_.phase_offset;

    // Phase to depth along the optical axis, with the illuminator's offset from the lens.
    const float linear = t.zscale * phase;
    const float path = 2.0f * kPhaseUnitMm * phase;
    float depth = linear / (1.0f - linear * t.xu * kIlluminatorTermMm / (path * path));
    if (!(depth > 0.0f)) depth = 0.0f;
    if (!(depth >= p_.min_depth_mm && depth <= p_.max_depth_mm)) {
      ++stats_.out_of_range;
      continue;
    }
    const float z = depth * 0.001f;
    *zp = z;
    *xp = t.xu * z;
    *yp = t.yu * z;
    *dp = t.radial * z;
    ++stats_.valid;
  }
  return fw::Status::Ok;
}

}  // namespace kinect2
