// Kinect v2 depth decoding: the sample format, the decoder against the forward model's ground truth (full
// and decimated grids, invalid pixels, no allocation while decoding) and against the reference's CPU
// decoder on the same raw frames.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "drivers/kinect2/depth_decoder.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"
#include "tests/drivers/kinect2/kinect2_scene.hpp"
#include "tests/drivers/kinect2/reference_oracle.hpp"

using namespace kinect2;
using kinect2_test::Scene;
using kinect2_test::SensorModel;

namespace {

// The companding curve restated from its definition (linear to 255, then the step doubles every 128 codes).
int32_t curveByDefinition(uint32_t c) {
  int32_t v = 0;
  for (uint32_t k = 0; k < c; ++k) v += (k < 256) ? 1 : (1 << ((k >> 7) - 1));
  return v;
}

double median(std::vector<double> v) {
  if (v.empty()) return 1e9;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The camera, its P0 tables, the scene and its raw frame: built once for the whole binary (the forward
// model is the slow part under emulation).
struct World {
  DepthParams cam = kinect2_test::typicalParams();
  kinect2_test::Rays rays = kinect2_test::makeRays(cam);
  std::vector<uint8_t> p0 = kinect2_test::makeP0Answer(7);
  Scene scene = kinect2_test::makeTestScene(rays);
  std::vector<uint8_t> raw = kinect2_test::renderRaw(scene, rays, p0, SensorModel{});
};
const World& world() {
  static const World w;
  return w;
}

}  // namespace

TEST(Kinect2Format, CompandingCurveAndItsInverse) {
  for (uint32_t c = 0; c < 1024; ++c) {
    ASSERT_EQ(expandCode(c), curveByDefinition(c)) << "code " << c;
    if (c > 0) {
      ASSERT_EQ(expandCode(1024 + c), -curveByDefinition(c)) << "code " << 1024 + c;
      ASSERT_EQ(compressValue(-curveByDefinition(c)), 1024 + c);
    }
    ASSERT_EQ(compressValue(curveByDefinition(c)), c);
  }
  EXPECT_EQ(expandCode(kSaturatedCode), 32767);
  EXPECT_EQ(expandCode(1023), 16320);
  EXPECT_EQ(compressValue(100000), 1023u);  // saturates at the largest magnitude, never at the mark
  EXPECT_EQ(compressValue(-100000), 2047u);
  // Nearest code: 16320 - 31 rounds to 1023's neighbour or itself, never further than half a step.
  for (int32_t v = -16320; v <= 16320; v += 7) ASSERT_LE(std::abs(expandCode(compressValue(v)) - v), 32) << v;
}

TEST(Kinect2Format, SampleLayoutCoversEveryPixelOnce) {
  std::vector<uint8_t> seen(kImageBytes * 8, 0);
  for (uint32_t y = 0; y < kHeight; ++y)
    for (uint32_t x = 0; x < kWidth; ++x) {
      const uint32_t b = rawSampleBit(x, y);
      ASSERT_LE(b + 11, kImageBytes * 8u);
      for (uint32_t k = 0; k < 11; ++k) ASSERT_EQ(seen[b + k]++, 0) << x << "," << y;
    }
  // Codes written at every decoded column read back exactly.
  std::vector<uint8_t> img(kImageBytes + 4, 0);
  for (uint32_t y = 0; y < kHeight; y += 37)
    for (uint32_t x = 1; x < kWidth - 1u; ++x) writeCode(img.data(), rawSampleBit(x, y), (x * 13 + y) & 0x7ff);
  for (uint32_t y = 0; y < kHeight; y += 37)
    for (uint32_t x = 1; x < kWidth - 1u; ++x)
      ASSERT_EQ(readCode(img.data(), rawSampleBit(x, y)), (x * 13 + y) & 0x7ffu);
}

TEST(Kinect2Format, DepthParamsRoundTripAndRejects) {
  const DepthParams p = kinect2_test::typicalParams();
  uint8_t buf[kDepthParamsBytes];
  encodeDepthParams(p, buf);
  DepthParams q;
  ASSERT_EQ(parseDepthParams(buf, sizeof buf, q), fw::Status::Ok);
  EXPECT_EQ(q.fx, p.fx);
  EXPECT_EQ(q.cy, p.cy);
  EXPECT_EQ(q.k1, p.k1);
  EXPECT_EQ(q.k3, p.k3);
  EXPECT_EQ(parseDepthParams(buf, kDepthParamsMinBytes - 1, q), fw::Status::InvalidArg);
  DepthParams bad = p;
  bad.fx = 0;
  encodeDepthParams(bad, buf);
  EXPECT_EQ(parseDepthParams(buf, sizeof buf, q), fw::Status::InvalidArg);
}

TEST(Kinect2Decoder, UndistortInvertsTheModel) {
  const DepthParams cam = kinect2_test::typicalParams();
  for (int row = 0; row < kHeight; row += 53)
    for (int col = 0; col < kWidth; col += 51) {
      double xu, yu, xr, yr;
      ASSERT_TRUE(DepthDecoder::undistort(cam, (col + 0.5 - cam.cx) / cam.fx, (row + 0.5 - cam.cy) / cam.fy, xu, yu));
      kinect2_test::undistortPixel(cam, col, row, xr, yr);
      ASSERT_NEAR(xu, xr, 1e-9);
      ASSERT_NEAR(yu, yr, 1e-9);
    }
}

// The decoder's arctangent (a polynomial, in turns) against the exact one, in every octant, on its
// boundaries and at the samples' magnitudes (from near zero to the largest sums of three samples).
TEST(Kinect2Decoder, Atan2TurnsIsWithinItsBound) {
  const double two_pi = 2.0 * 3.14159265358979323846;
  double worst = 0;
  auto check = [&](float y, float x) {
    double d = atan2Turns(y, x) - std::atan2(double{y}, double{x}) / two_pi;
    if (d > 0.5) d -= 1.0;  // -0.5 and 0.5 turns are the same direction
    if (d < -0.5) d += 1.0;
    worst = std::max(worst, std::fabs(d));
  };
  constexpr int kAngles = 100000;
  for (int k = 0; k < kAngles; ++k) {
    const double a = -0.5 * two_pi + two_pi * (k + 0.37) / kAngles;
    for (double r : {1e-3, 1.0, 300.0, 49000.0})
      check(static_cast<float>(r * std::sin(a)), static_cast<float>(r * std::cos(a)));
  }
  for (float v : {1e-6f, 1.0f, 5000.0f}) {
    for (float sx : {-1.0f, 0.0f, 1.0f})
      for (float sy : {-1.0f, 0.0f, 1.0f})
        if (sx != 0.0f || sy != 0.0f) check(sy * v, sx * v);
  }
  std::printf("atan2Turns: max |error| %.3g turns (%.3g rad)\n", worst, worst * two_pi);
  EXPECT_LE(worst, 5e-8);
  EXPECT_EQ(atan2Turns(0.0f, 0.0f), 0.0f);
  EXPECT_EQ(atan2Turns(1.0f, 0.0f), 0.25f);
  EXPECT_EQ(atan2Turns(-1.0f, 0.0f), -0.25f);
  EXPECT_EQ(atan2Turns(0.0f, -1.0f), 0.5f);
}

TEST(Kinect2Decoder, RejectsBadStartAndShortFrames) {
  const World& fx = world();
  DepthDecoder dec;
  hal::TofFrame frame;
  std::vector<uint8_t> raw(kFrameBytes, 0);
  EXPECT_EQ(dec.decode(raw.data(), raw.size(), frame), fw::Status::NotReady);
  EXPECT_EQ(dec.start(fx.cam, fx.p0.data(), fx.p0.size() - 1, {}, frame), fw::Status::InvalidArg);
  DepthParams bad = fx.cam;
  bad.fy = -1;
  EXPECT_EQ(dec.start(bad, fx.p0.data(), fx.p0.size(), {}, frame), fw::Status::InvalidArg);
  DecoderOptions half;
  half.decimate = true;
  ASSERT_EQ(dec.start(fx.cam, fx.p0.data(), fx.p0.size(), half, frame), fw::Status::Ok);
  EXPECT_EQ(dec.decode(raw.data(), kImageBytes * 9 - 1, frame), fw::Status::InvalidArg);
  // An all-zero frame has no signal: every pixel invalid.
  ASSERT_EQ(dec.decode(raw.data(), raw.size(), frame), fw::Status::Ok);
  EXPECT_EQ(dec.lastStats().valid, 0u);
  EXPECT_EQ(dec.lastStats().weak, kPixels / 4);
}

// Ground truth: median depth error inside 0.5-2 m, the invalid patches, x/y from the intrinsics, and no
// allocation while decoding.
static void checkAgainstScene(bool decimate) {
  const World& fx = world();
  const std::vector<uint8_t>& raw = fx.raw;
  DepthDecoder dec;
  hal::TofFrame frame;
  DecoderOptions opt;
  opt.decimate = decimate;
  ASSERT_EQ(dec.start(fx.cam, fx.p0.data(), fx.p0.size(), opt, frame), fw::Status::Ok);
  const int step = decimate ? 2 : 1;
  ASSERT_EQ(frame.width, kWidth / step);
  ASSERT_EQ(frame.height, kHeight / step);

  alloc_counter::arm();
  const fw::Status s = dec.decode(raw.data(), raw.size(), frame);
  alloc_counter::disarm();
  ASSERT_EQ(s, fw::Status::Ok);
  EXPECT_EQ(alloc_counter::count(), 0u);

  std::vector<double> err;
  uint32_t in_band = 0, band_valid = 0, black_valid = 0, black_seen = 0, sat_valid = 0, sat_seen = 0, xy_bad = 0;
  for (int r = 0; r < frame.height; ++r)
    for (int c = 0; c < frame.width; ++c) {
      const int row = r * step, col = c * step;
      const uint32_t gi = static_cast<uint32_t>(row) * kWidth + col;
      const uint32_t o = static_cast<uint32_t>(r) * frame.width + c;
      const float z = frame.z[o];
      if (fx.scene.saturate[gi]) {
        ++sat_seen;
        sat_valid += z > 0;
        continue;
      }
      if (fx.scene.reflectivity[gi] == 0.0f) {
        ++black_seen;
        black_valid += z > 0;
        continue;
      }
      if (col < 1 || col > kWidth - 2) {
        EXPECT_EQ(z, 0.0f);
        continue;
      }
      const double truth = fx.scene.depth_mm[gi];
      if (truth < 500 || truth > 2000) continue;
      ++in_band;
      if (!(z > 0)) continue;
      ++band_valid;
      err.push_back(std::fabs(z * 1000.0 - truth));
      // x and y from the frame's intrinsics agree with the planes up to the lens distortion.
      const double xu = fx.rays.xu[gi], yu = fx.rays.yu[gi];
      if (std::fabs(frame.x[o] - xu * z) > 1e-4 || std::fabs(frame.y[o] - yu * z) > 1e-4) ++xy_bad;
    }
  const double med = median(err);
  std::printf("kinect2 decode (%s): %u of %u in-band pixels valid, median |error| %.2f mm; %u reserved table bytes\n",
              decimate ? "decimated" : "full", band_valid, in_band, med, static_cast<unsigned>(dec.reservedBytes()));
  EXPECT_LE(med, 5.0);
  EXPECT_GT(band_valid, in_band * 95 / 100);
  EXPECT_EQ(xy_bad, 0u);
  // The black patch returns no light: only noise, which the amplitude and confidence tests reject but
  // for a rare sample (at most 2% of the patch).
  EXPECT_GT(black_seen, 0u);
  EXPECT_LE(black_valid * 50, black_seen);
  EXPECT_GT(sat_seen, 0u);
  EXPECT_EQ(sat_valid, 0u);
  EXPECT_GT(dec.lastStats().saturated, 0u);
  EXPECT_GT(dec.lastStats().out_of_range + dec.lastStats().valid, 0u);
  // The far wall (3 m) is inside the default 0.5-4.5 m range: decoded, not folded back by the unwrapping.
  const uint32_t o = static_cast<uint32_t>(200 / step) * frame.width + 40 / step;
  EXPECT_NEAR(frame.z[o], 3.0f, 0.02f);
}

TEST(Kinect2Decoder, FullGridMatchesGroundTruth) { checkAgainstScene(false); }
TEST(Kinect2Decoder, DecimatedGridMatchesGroundTruth) { checkAgainstScene(true); }

TEST(Kinect2Decoder, DecimatedGridIsTheFullGridsEverySecondPixel) {
  const World& fx = world();
  const std::vector<uint8_t>& raw = fx.raw;
  DepthDecoder full, half;
  hal::TofFrame ff, hf;
  DecoderOptions o;
  ASSERT_EQ(full.start(fx.cam, fx.p0.data(), fx.p0.size(), o, ff), fw::Status::Ok);
  o.decimate = true;
  ASSERT_EQ(half.start(fx.cam, fx.p0.data(), fx.p0.size(), o, hf), fw::Status::Ok);
  ASSERT_EQ(full.decode(raw.data(), raw.size(), ff), fw::Status::Ok);
  ASSERT_EQ(half.decode(raw.data(), raw.size(), hf), fw::Status::Ok);
  for (int r = 0; r < hf.height; ++r)
    for (int c = 0; c < hf.width; ++c) {
      ASSERT_EQ(hf.z[r * hf.width + c], ff.z[(2 * r) * kWidth + 2 * c]) << r << "," << c;
      ASSERT_EQ(hf.amplitude[r * hf.width + c], ff.amplitude[(2 * r) * kWidth + 2 * c]);
    }
  EXPECT_FLOAT_EQ(hf.intrinsics.fx, ff.intrinsics.fx / 2);
  EXPECT_FLOAT_EQ(hf.intrinsics.cx, (fx.cam.cx - 0.5f) / 2);
}

// The reference's CPU decoder on the same raw frame, its spatial filters off (the decoder here has none),
// the 0.5-4.5 m range applied to both. The reference indexes its depth-correction tables by raw image row
// while its intrinsics describe the output image; the two readings coincide when cy = 212, which this
// comparison uses (everything else, distortion included, as a real camera reports it).
TEST(Kinect2Decoder, AgreesWithTheReferenceDecoder) {
  if (!kinect2_oracle::available())
    GTEST_SKIP() << "skipped: the reference sources (shared/reference/libfreenect2) were not found at configure "
                    "time, so the reference decoder is not compiled in";
  const World& w = world();
  DepthParams cam = w.cam;
  cam.cy = 212.0f;
  const kinect2_test::Rays rays = kinect2_test::makeRays(cam);
  std::vector<float> xt(kPixels), zt(kPixels);
  for (uint32_t i = 0; i < kPixels; ++i) {
    const double xu = rays.xu[i], yu = rays.yu[i];
    xt[i] = static_cast<float>(8192.0 * xu);
    zt[i] = static_cast<float>((6250.0 / 3.0) / std::sqrt(xu * xu + yu * yu + 1.0));
  }
  std::vector<int16_t> lut(2048);
  for (uint32_t c = 0; c < 1024; ++c) {
    lut[c] = static_cast<int16_t>(curveByDefinition(c));
    lut[1024 + c] = static_cast<int16_t>(-curveByDefinition(c));
  }
  lut[1024] = 32767;

  DepthDecoder dec;
  hal::TofFrame frame;
  ASSERT_EQ(dec.start(cam, w.p0.data(), w.p0.size(), {}, frame), fw::Status::Ok);
  std::vector<float> ref_depth(kPixels), ref_ir(kPixels);
  double max_diff = 0;
  uint64_t both = 0, only_one = 0, over_1mm = 0, total = 0;
  for (uint32_t seed = 1; seed <= 2; ++seed) {
    SensorModel model;
    model.seed = seed;
    model.noise_counts = seed == 1 ? 2.0f : 12.0f;  // the second frame noisy enough to fail some pixels
    const std::vector<uint8_t> raw = kinect2_test::renderRaw(w.scene, rays, w.p0, model);
    ASSERT_TRUE(kinect2_oracle::decode(w.p0.data(), w.p0.size(), xt.data(), zt.data(), lut.data(), raw.data(),
                                       raw.size(), ref_depth.data(), ref_ir.data()));
    ASSERT_EQ(dec.decode(raw.data(), raw.size(), frame), fw::Status::Ok);
    for (uint32_t i = 0; i < kPixels; ++i) {
      float r = ref_depth[i];
      if (!(r >= 500.0f && r <= 4500.0f)) r = 0.0f;
      const float m = frame.z[i] * 1000.0f;
      ++total;
      if ((r > 0) != (m > 0)) {
        ++only_one;
        continue;
      }
      if (r > 0) {
        ++both;
        const double d = std::fabs(double{r} - m);
        max_diff = std::max(max_diff, d);
        over_1mm += d > 1.0;
      }
    }
  }
  std::printf(
      "kinect2 vs reference: %llu pixels valid in both, %llu valid in one only (%.4f%%), max |depth "
      "difference| %.4f mm, %llu over 1 mm\n",
      static_cast<unsigned long long>(both), static_cast<unsigned long long>(only_one), 100.0 * only_one / total,
      max_diff, static_cast<unsigned long long>(over_1mm));
  EXPECT_GT(both, total / 2);
  EXPECT_LE(only_one * 1000, total);  // same valid pixels within 0.1%
  EXPECT_LE(max_diff, 1.0);
}
