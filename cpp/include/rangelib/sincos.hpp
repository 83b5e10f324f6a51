// Sine and cosine of many angles at once, in a loop the compiler vectorizes: the likelihood
// field's per-pose cost was mostly the C library's scalar sin and cos (19 ns a pose, a third of
// a 60-beam pose's time). Only + - * and bit tests, so any build that does not contract them
// into FMAs (likelihood_field.cpp is built with -ffp-contract=off) gives the same bits, vector
// or scalar.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

namespace rangelib {

/// c[i] = cos(t[i]), s[i] = sin(t[i]) for i < n, within about 2 ulp of the exact values.
/// Reduction by Cody and Waite: t = q * pi/2 + r, |r| <= pi/4, with pi/2 in three parts (the
/// first two of 33 bits, so q * part is exact while |q| < 2^20); then the Taylor series of sin
/// and cos of r to the terms r^15 and r^16 (the next terms are below 5e-17). Angles of 1e5 rad
/// or more, and non-finite ones, take std::cos and std::sin.
inline void sincos_many(const double* __restrict t, std::size_t n, double* __restrict c,
                        double* __restrict s) {
  constexpr double kTwoOverPi = 0.63661977236758134308;
  constexpr double kP1 = 0x1.921fb544p+0, kP2 = 0x1.0b4611a6p-34, kP3 = 0x1.3198a2e037073p-69;
  constexpr double kRound = 0x1.8p52;  // adding it rounds to the nearest integer
  constexpr double s3 = -1.0 / 6.0, s5 = 1.0 / 120.0, s7 = -1.0 / 5040.0, s9 = 1.0 / 362880.0,
                   s11 = -1.0 / 39916800.0, s13 = 1.0 / 6227020800.0,
                   s15 = -1.0 / 1307674368000.0;
  constexpr double c4 = 1.0 / 24.0, c6 = -1.0 / 720.0, c8 = 1.0 / 40320.0,
                   c10 = -1.0 / 3628800.0, c12 = 1.0 / 479001600.0,
                   c14 = -1.0 / 87178291200.0, c16 = 1.0 / 20922789888000.0;
  int large = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const bool small = std::fabs(t[i]) < 1e5;  // false for NaN too
    const double x = small ? t[i] : 0.0;       // keeps the conversion below defined
    const double k = x * kTwoOverPi + kRound;
    const double q = k - kRound;
    const std::int64_t quadrant = std::int64_t(q);  // exact: |q| < 2^17
    const double r = ((x - q * kP1) - q * kP2) - q * kP3;
    const double r2 = r * r;
    const double sr =
        r + r * r2 * (s3 + r2 * (s5 + r2 * (s7 + r2 * (s9 + r2 * (s11 + r2 * (s13 + r2 * s15))))));
    const double cr =
        1.0 - 0.5 * r2 +
        r2 * r2 * (c4 + r2 * (c6 + r2 * (c8 + r2 * (c10 + r2 * (c12 + r2 * (c14 + r2 * c16))))));
    // Quadrant q mod 4: (sin, cos) = (sr, cr), (cr, -sr), (-sr, -cr), (-cr, sr).
    const bool swap = quadrant & 1, neg_s = quadrant & 2, neg_c = (quadrant + 1) & 2;
    const double sv = swap ? cr : sr, cv = swap ? sr : cr;
    s[i] = neg_s ? -sv : sv;
    c[i] = neg_c ? -cv : cv;
    large += !small;
  }
  if (!large) return;
  for (std::size_t i = 0; i < n; ++i) {
    if (std::fabs(t[i]) < 1e5) continue;  // NaN goes on: cos and sin give NaN
    c[i] = std::cos(t[i]);
    s[i] = std::sin(t[i]);
  }
}

}  // namespace rangelib
