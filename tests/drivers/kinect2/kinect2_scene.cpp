#include "tests/drivers/kinect2/kinect2_scene.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace kinect2_test {

using namespace kinect2;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kUnitMm = 6250.0 / 3.0;
}  // namespace

void undistortPixel(const DepthParams& c, int col, int row, double& xu, double& yu) {
  const double xd = (col + 0.5 - c.cx) / c.fx, yd = (row + 0.5 - c.cy) / c.fy;
  double x = xd, y = yd;
  for (int i = 0; i < 40; ++i) {
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (c.k1 + r2 * (c.k2 + r2 * c.k3));
    const double tx = 2.0 * c.p1 * x * y + c.p2 * (r2 + 2.0 * x * x);
    const double ty = c.p1 * (r2 + 2.0 * y * y) + 2.0 * c.p2 * x * y;
    x = (xd - tx) / radial;
    y = (yd - ty) / radial;
  }
  xu = x;
  yu = y;
}

Rays makeRays(const DepthParams& cam) {
  Rays r;
  r.xu.resize(kPixels);
  r.yu.resize(kPixels);
  for (int row = 0; row < kHeight; ++row)
    for (int col = 0; col < kWidth; ++col)
      undistortPixel(cam, col, row, r.xu[row * kWidth + col], r.yu[row * kWidth + col]);
  return r;
}

DepthParams typicalParams() {
  DepthParams p;
  p.fx = 365.456f;
  p.fy = 365.456f;
  p.cx = 254.878f;
  p.cy = 205.395f;
  p.k1 = 0.0905474f;
  p.k2 = -0.26819f;
  p.k3 = 0.0950862f;
  return p;
}

std::vector<uint8_t> makeP0Answer(uint32_t seed) {
  std::vector<uint8_t> a(kP0TablesBytes, 0);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> jitter(-600, 600);
  const int base[3] = {0x2c9a, 0x08ec, 0x42e8};
  for (int f = 0; f < 3; ++f) {
    for (uint32_t i = 0; i < kPixels; ++i) {
      const int x = static_cast<int>(i % kWidth), y = static_cast<int>(i / kWidth);
      const double smooth = 4000.0 * std::sin(0.011 * x + 1.3 * f) * std::cos(0.017 * y - 0.4 * f);
      const int v = std::clamp(base[f] + static_cast<int>(smooth) + jitter(rng), 0, 65535);
      uint8_t* p = a.data() + kP0HeaderBytes + f * kP0TableStride + 2 + 2 * i;
      p[0] = static_cast<uint8_t>(v);
      p[1] = static_cast<uint8_t>(v >> 8);
    }
  }
  return a;
}

Scene makeTestScene(const Rays& rays) {
  Scene s;
  s.depth_mm.assign(kPixels, 0.0f);
  s.reflectivity.assign(kPixels, 0.0f);
  s.saturate.assign(kPixels, 0);
  for (int row = 0; row < kHeight; ++row) {
    for (int col = 0; col < kWidth; ++col) {
      const uint32_t i = static_cast<uint32_t>(row) * kWidth + col;
      const double xu = rays.xu[i], yu = rays.yu[i];
      // Tilted plane: depth grows from 0.55 m (top) to about 1.9 m (bottom).
      double z = 550.0 + 1350.0 * row / (kHeight - 1.0) + 100.0 * xu;
      float refl = 0.5f + 0.4f * static_cast<float>(std::sin(0.05 * col) * std::cos(0.04 * row));
      // Sphere of radius 150 mm centred at (100, -50, 900) mm: the nearest hit along the pixel's ray.
      {
        const double cx = 100, cy = -50, cz = 900, r = 150;
        // Ray p = t (xu, yu, 1); |p - c|^2 = r^2.
        const double a = xu * xu + yu * yu + 1.0;
        const double b = -2.0 * (xu * cx + yu * cy + cz);
        const double c = cx * cx + cy * cy + cz * cz - r * r;
        const double disc = b * b - 4 * a * c;
        if (disc > 0) {
          const double t = (-b - std::sqrt(disc)) / (2 * a);
          if (t > 0 && t < z) {
            z = t;
            refl = 0.8f;
          }
        }
      }
      if (col < kWidth / 4) z = 3000.0;                                     // far wall, beyond the 0.5-2 m band
      if (col >= 300 && col < 330 && row >= 100 && row < 130) refl = 0.0f;  // black patch
      if (col >= 400 && col < 420 && row >= 300 && row < 320) s.saturate[i] = 1;
      s.depth_mm[i] = static_cast<float>(z);
      s.reflectivity[i] = refl;
    }
  }
  return s;
}

std::vector<uint8_t> renderRaw(const Scene& scene, const Rays& rays, const std::vector<uint8_t>& p0_answer,
                               const SensorModel& model) {
  std::vector<uint8_t> raw(kFrameBytes, 0);
  std::mt19937 rng(model.seed);
  std::normal_distribution<float> noise(0.0f, model.noise_counts);
  const double scale[3] = {3.0, 15.0, 2.0};  // cycles of each frequency per unit of the common scale
  const double steps[3] = {0.0, 2.0 * kPi / 3.0, 4.0 * kPi / 3.0};
  for (int row = 0; row < kHeight; ++row) {
    const uint32_t raw_y = (kHeight - 1) - row;
    for (int col = 1; col < kWidth - 1; ++col) {
      const uint32_t i = static_cast<uint32_t>(row) * kWidth + col;
      const uint32_t bit = rawSampleBit(col, raw_y);
      if (scene.saturate[i]) {
        for (uint32_t k = 0; k < 9; ++k) writeCode(raw.data() + k * kImageBytes, bit, kSaturatedCode);
        continue;
      }
      const double z = scene.depth_mm[i];
      double amp = 0.0, common = 0.0;
      if (z > 0) {
        const double xu = rays.xu[i], yu = rays.yu[i];
        const double radial = std::sqrt(xu * xu + yu * yu + 1.0);
        const double zs = kUnitMm / radial;
        // Invert depth = L / (1 - L xu 90 / (2 U P)^2), L = zs P, for the phase P.
        const double disc = z * z - z * zs * zs * xu * 90.0 / (kUnitMm * kUnitMm);
        const double P = (z + std::sqrt(std::max(0.0, disc))) / (2.0 * zs);
        common = P / 0.3;  // P is the mean of the three frequencies' cycles: (1/3 + 1/15 + 1/2) / 3 = 0.3
        const double zm = z * 0.001 * radial;
        amp = std::min(14000.0, model.gain * scene.reflectivity[i] / (zm * zm));
      }
      for (int f = 0; f < 3; ++f) {
        const double cycles = common / scale[f];
        const double theta = 2.0 * kPi * (cycles - std::floor(cycles));
        const double p0 = -0.000031 * kPi * p0Entry(p0_answer.data(), f, i);
        for (int k = 0; k < 3; ++k) {
          const double m = amp * std::cos(theta + p0 + steps[k]) + model.ambient + noise(rng);
          const int32_t v = static_cast<int32_t>(std::lround(m));
          writeCode(raw.data() + (3 * f + k) * kImageBytes, bit, compressValue(v));
        }
      }
    }
  }
  return raw;
}

}  // namespace kinect2_test
