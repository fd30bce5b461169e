// fw::detSinCos (firmware/base/det_math.hpp), the sine and cosine of Box2D's rotations: accuracy against the
// C library and bit-identity across architectures.
#include <gtest/gtest.h>

#include <box2d/b2_math.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "firmware/base/det_math.hpp"

namespace {

uint32_t bitsOf(float v) {
  uint32_t u;
  std::memcpy(&u, &v, 4);
  return u;
}

// Distance in units in the last place between two finite floats (ordered as integers).
int64_t ulpDistance(float a, float b) {
  auto key = [](float v) {
    const int64_t u = bitsOf(v);
    return (u & 0x80000000) ? -(u & 0x7fffffff) : u;
  };
  const int64_t d = key(a) - key(b);
  return d < 0 ? -d : d;
}

// Sweeps [-limit, limit] in `steps` steps plus the neighbours of multiples of pi/4 (the reduction's edges).
template <typename F>
void sweep(double limit, int steps, F&& f) {
  for (int i = 0; i <= steps; ++i) f(float(-limit + 2.0 * limit * i / steps));
  for (int k = -400; k <= 400; ++k) {
    float x = float(k * 0.7853981633974483);
    for (int n = 0; n < 3; ++n) {
      f(x);
      f(-x);
      x = std::nextafter(x, 1e9f);
    }
  }
}

TEST(DetMath, WithinOneUlpOfTheCLibraryInDouble) {
  // Reference: glibc's double-precision sin/cos (accurate to under 1 ulp of a double) rounded to float.
  int64_t worst_s = 0, worst_c = 0;
  float at_s = 0, at_c = 0;
  auto check = [&](float x) {
    float s, c;
    fw::detSinCos(x, &s, &c);
    const int64_t ds = ulpDistance(s, float(std::sin(double(x))));
    const int64_t dc = ulpDistance(c, float(std::cos(double(x))));
    if (ds > worst_s) worst_s = ds, at_s = x;
    if (dc > worst_c) worst_c = dc, at_c = x;
  };
  sweep(7.0, 200000, check);                                         // the angles a die takes
  sweep(1.0e5, 200000, check);                                       // far beyond them
  for (float x = 1e-30f; x < 1e-3f; x *= 1.7f) check(x), check(-x);  // tiny: sin x = x
  std::printf("max distance from libm: sin %lld ulp (at %.9g), cos %lld ulp (at %.9g)\n",
              static_cast<long long>(worst_s), double(at_s), static_cast<long long>(worst_c), double(at_c));
  EXPECT_LE(worst_s, 1);
  EXPECT_LE(worst_c, 1);
}

TEST(DetMath, SpecialValues) {
  float s, c;
  fw::detSinCos(0.0f, &s, &c);
  EXPECT_EQ(bitsOf(s), bitsOf(0.0f));
  EXPECT_EQ(c, 1.0f);
  fw::detSinCos(-0.0f, &s, &c);
  EXPECT_EQ(bitsOf(s), bitsOf(-0.0f));
  fw::detSinCos(INFINITY, &s, &c);
  EXPECT_TRUE(std::isnan(s) && std::isnan(c));
  fw::detSinCos(NAN, &s, &c);
  EXPECT_TRUE(std::isnan(s) && std::isnan(c));
  // Huge arguments: still finite and on the unit circle (accuracy is not claimed there).
  fw::detSinCos(3.0e38f, &s, &c);
  EXPECT_NEAR(double(s) * s + double(c) * c, 1.0, 1e-6);
}

TEST(DetMath, Box2dRotationsUseIt) {
  // The build edits Box2D's b2Rot to take its sine and cosine from detSinCos.
  for (float a : {0.3f, -2.9f, 1234.5f}) {
    const b2Rot q(a);
    b2Rot p;
    p.Set(a);
    EXPECT_EQ(bitsOf(q.s), bitsOf(fw::detSin(a)));
    EXPECT_EQ(bitsOf(q.c), bitsOf(fw::detCos(a)));
    EXPECT_EQ(bitsOf(p.s), bitsOf(q.s));
    EXPECT_EQ(bitsOf(p.c), bitsOf(q.c));
  }
}

TEST(DetMath, SameBitsOnEveryArchitecture) {
  // FNV-1a over the bits of sin and cos of 400,000 arguments in [-100, 100] and the reduction's edges.
  // The expected value is the contract between architectures: this test runs on x86-64 and, in the arm64
  // build, under qemu-aarch64 (whose floating-point emulation is bit-exact); both must produce it. A change
  // of the routine changes it on both alike and is recorded here (and changes BACKREACH_FP_RULES).
  uint64_t h = 0xcbf29ce484222325ull;
  auto add = [&](uint32_t u) {
    for (int i = 0; i < 4; ++i) h = (h ^ ((u >> (8 * i)) & 0xffu)) * 0x100000001b3ull;
  };
  sweep(100.0, 400000, [&](float x) {
    float s, c;
    fw::detSinCos(x, &s, &c);
    add(bitsOf(s));
    add(bitsOf(c));
  });
  std::printf("detSinCos table hash: 0x%016llx\n", static_cast<unsigned long long>(h));
  EXPECT_EQ(h, 0xc934aaf7899fc4b8ull);
}

}  // namespace
