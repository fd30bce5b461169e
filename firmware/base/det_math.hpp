// Deterministic sine and cosine: the same bits on every IEEE-754 machine, whatever its C library.
//
// The C library's sinf/cosf are not a contract across architectures: glibc's x86-64 build picks an
// implementation at run time by CPU features (FMA or not), and the aarch64 build is compiled with fused
// multiply-adds. Both are accurate, neither gives the same last bit as the other for every input. Box2D's
// rotations (b2Rot) are built from them once per body per step, and a physics world amplifies a last-bit
// difference into a different scene. These routines use only IEEE-754 double additions and
// multiplications, each rounded on its own: the file must be compiled with -ffp-contract=off (the project's
// floating-point rules, see README "Floating-point rules"), which every target that includes it gets.
//
// Method: the float argument is widened to double and reduced by the nearest multiple k of pi/2 with a
// three-part pi/2 (33 + 33 + 53 bits: k * part is exact for |k| < 2^20, i.e. |x| below about 1.6e6 rad),
// then sin and cos of the remainder r (|r| <= pi/4 + tiny) come from their Taylor polynomials to degree 13
// and 14 (truncation below 2e-14, far under a float's half ulp) in double, and the quadrant picks and signs
// them. The double result is rounded once to float. Measured against glibc's double sin/cos rounded to
// float (tests/physics/test_det_math.cpp): at most 1 ulp apart over |x| <= 1e5 rad.
// Larger finite arguments are first reduced exactly modulo the double nearest 2*pi (fmod is exact, hence
// the same everywhere): still deterministic, no longer accurate, and far outside what a physics angle is.
#pragma once

#include <cmath>
#include <cstdint>

namespace fw {
namespace det_detail {

inline constexpr double kTwoOverPi = 0x1.45f306dc9c883p-1;
inline constexpr double kPio2Part1 = 0x1.921fb544p+0;        // first 33 bits of pi/2
inline constexpr double kPio2Part2 = 0x1.0b4611a6p-34;       // next 33 bits
inline constexpr double kPio2Part3 = 0x1.3198a2e037073p-69;  // the rest, rounded
inline constexpr double kExactReductionLimit = 1.6e6;        // |k| < 2^20 below this
inline constexpr double kRoundShift = 0x1.8p52;              // t + 1.5*2^52 - 1.5*2^52: t rounded to an integer

// sin(r) and cos(r) for |r| <= pi/4 (+ a little), Taylor coefficients 1/n! rounded to double.
inline double sinPoly(double r) {
  const double z = r * r;
  double p = 1.0 / 6227020800.0;  // 1/13!
  p = p * z - 1.0 / 39916800.0;   // 1/11!
  p = p * z + 1.0 / 362880.0;     // 1/9!
  p = p * z - 1.0 / 5040.0;       // 1/7!
  p = p * z + 1.0 / 120.0;        // 1/5!
  p = p * z - 1.0 / 6.0;          // 1/3!
  return r + (r * z) * p;
}
inline double cosPoly(double r) {
  const double z = r * r;
  double p = 1.0 / 87178291200.0;  // 1/14!
  p = p * z - 1.0 / 479001600.0;   // 1/12!
  p = p * z + 1.0 / 3628800.0;     // 1/10!
  p = p * z - 1.0 / 40320.0;       // 1/8!
  p = p * z + 1.0 / 720.0;         // 1/6!
  p = p * z - 1.0 / 24.0;          // 1/4!
  p = p * z + 0.5;                 // 1/2!
  return 1.0 - z * p;
}

// x = k * pi/2 + r; returns r and the quadrant k mod 4.
inline double reduce(double x, uint32_t& quadrant) {
  if (!(std::fabs(x) < kExactReductionLimit)) x = std::fmod(x, 2.0 * 3.141592653589793);  // exact remainder
  const double k = (x * kTwoOverPi + kRoundShift) - kRoundShift;
  quadrant = uint32_t(int64_t(k)) & 3u;
  return ((x - k * kPio2Part1) - k * kPio2Part2) - k * kPio2Part3;
}

}  // namespace det_detail

//! sin(a) and cos(a), bit-identical across architectures (NaN for a non-finite argument).
inline void detSinCos(float a, float* s, float* c) {
  if (!std::isfinite(a)) {
    *s = *c = a - a;  // NaN
    return;
  }
  if (a == 0.0f) {  // keeps the sign of zero (the polynomial would give +0 for -0)
    *s = a;
    *c = 1.0f;
    return;
  }
  uint32_t q = 0;
  const double r = det_detail::reduce(double(a), q);
  const double sr = det_detail::sinPoly(r), cr = det_detail::cosPoly(r);
  double sv = 0, cv = 0;
  switch (q) {
    case 0: sv = sr, cv = cr; break;
    case 1: sv = cr, cv = -sr; break;
    case 2: sv = -sr, cv = -cr; break;
    default: sv = -cr, cv = sr; break;
  }
  *s = float(sv);
  *c = float(cv);
}

inline float detSin(float a) {
  float s, c;
  detSinCos(a, &s, &c);
  return s;
}
inline float detCos(float a) {
  float s, c;
  detSinCos(a, &s, &c);
  return c;
}

}  // namespace fw
