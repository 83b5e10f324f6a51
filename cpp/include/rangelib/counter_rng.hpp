// A counter-based random generator: every number is a pure function of (seed, stream, index),
// so a loop over particles draws the same numbers on any number of threads, in any order.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace rangelib {

/// Philox4x32-10 (Salmon, Moraes, Dror, Shaw 2011, "Parallel random numbers: as easy as 1, 2,
/// 3"): the block of counter (index, stream) under key `seed`, four independent 32-bit words.
inline std::array<std::uint32_t, 4> philox4x32(std::uint64_t seed, std::uint64_t stream,
                                               std::uint64_t index) {
  std::uint32_t c0 = std::uint32_t(index), c1 = std::uint32_t(index >> 32),
                c2 = std::uint32_t(stream), c3 = std::uint32_t(stream >> 32);
  std::uint32_t k0 = std::uint32_t(seed), k1 = std::uint32_t(seed >> 32);
  for (int round = 0; round < 10; ++round) {
    const std::uint64_t p0 = std::uint64_t(0xD2511F53u) * c0;
    const std::uint64_t p1 = std::uint64_t(0xCD9E8D57u) * c2;
    const std::uint32_t n0 = std::uint32_t(p1 >> 32) ^ c1 ^ k0;
    const std::uint32_t n2 = std::uint32_t(p0 >> 32) ^ c3 ^ k1;
    c1 = std::uint32_t(p1);
    c3 = std::uint32_t(p0);
    c0 = n0;
    c2 = n2;
    k0 += 0x9E3779B9u;  // the Weyl sequence of the key schedule
    k1 += 0xBB67AE85u;
  }
  return {c0, c1, c2, c3};
}

/// A uniform in (0, 1) from 32 bits: (w + 1/2) / 2^32, never 0 (a logarithm takes it).
inline double uniform32(std::uint32_t w) { return (double(w) + 0.5) * 0x1p-32; }

/// A uniform in [0, 1) with 53 random bits, from two words.
inline double uniform53(std::uint32_t hi, std::uint32_t lo) {
  return double((std::uint64_t(hi) << 21) ^ (lo >> 11)) * 0x1p-53;
}

/// The two uniforms in [0, 1) of block (seed, stream, index).
inline std::array<double, 2> uniforms53(std::uint64_t seed, std::uint64_t stream,
                                        std::uint64_t index) {
  const auto w = philox4x32(seed, stream, index);
  return {uniform53(w[0], w[1]), uniform53(w[2], w[3])};
}

/// log(u) for u in (0, 1], in a loop the compiler vectorizes (only + - * / and bit
/// operations): u = m 2^e with m in [sqrt(1/2), sqrt(2)), log m = 2 atanh(s), s = (m - 1) / (m + 1)
/// (|s| < 0.172), its series to s^19 (the next term is below 1e-16 relative).
inline double log_unit(double u) {
  std::uint64_t bits;
  std::memcpy(&bits, &u, sizeof bits);
  std::int64_t e = std::int64_t(bits >> 52) - 1023;
  bits = (bits & 0x000FFFFFFFFFFFFFull) | 0x3FF0000000000000ull;  // m in [1, 2)
  double m;
  std::memcpy(&m, &bits, sizeof m);
  const bool high = m > 1.4142135623730951;
  m = high ? 0.5 * m : m;
  e += high;
  const double s = (m - 1.0) / (m + 1.0), s2 = s * s;
  const double series =
      1.0 + s2 * (1.0 / 3 + s2 * (1.0 / 5 + s2 * (1.0 / 7 + s2 * (1.0 / 9 + s2 * (1.0 / 11 + s2 * (1.0 / 13 +
      s2 * (1.0 / 15 + s2 * (1.0 / 17 + s2 * (1.0 / 19)))))))));
  return double(e) * 0.6931471805599453 + 2.0 * s * series;
}

/// The blocks (seed, stream, first + i) of philox4x32 for i < m, word j of block i into
/// words[j][i]: the same bits, with the rounds over arrays of counters so that the compiler
/// vectorizes them (a 32 x 32 -> 64-bit multiply per lane).
inline void philox4x32_batch(std::uint64_t seed, std::uint64_t stream, std::uint64_t first,
                             std::size_t m, std::uint32_t* const words[4]) {
  std::uint32_t* __restrict c0 = words[0];
  std::uint32_t* __restrict c1 = words[1];
  std::uint32_t* __restrict c2 = words[2];
  std::uint32_t* __restrict c3 = words[3];
  for (std::size_t i = 0; i < m; ++i) {
    c0[i] = std::uint32_t(first + i);
    c1[i] = std::uint32_t((first + i) >> 32);
    c2[i] = std::uint32_t(stream);
    c3[i] = std::uint32_t(stream >> 32);
  }
  std::uint32_t k0 = std::uint32_t(seed), k1 = std::uint32_t(seed >> 32);
  for (int round = 0; round < 10; ++round) {
    for (std::size_t i = 0; i < m; ++i) {
      const std::uint64_t p0 = std::uint64_t(0xD2511F53u) * c0[i];
      const std::uint64_t p1 = std::uint64_t(0xCD9E8D57u) * c2[i];
      const std::uint32_t n0 = std::uint32_t(p1 >> 32) ^ c1[i] ^ k0;
      const std::uint32_t n2 = std::uint32_t(p0 >> 32) ^ c3[i] ^ k1;
      c1[i] = std::uint32_t(p1);
      c3[i] = std::uint32_t(p0);
      c0[i] = n0;
      c2[i] = n2;
    }
    k0 += 0x9E3779B9u;
    k1 += 0xBB67AE85u;
  }
}

/// Most blocks box_muller_batch takes at once.
constexpr std::size_t kBoxMullerBatch = 128;

/// Box-Muller radii sqrt(-2 log u) and angles 2 pi u' of m <= kBoxMullerBatch blocks
/// (seed, stream, first + i): two of each per block, i.e. four standard normals r cos(a),
/// r sin(a) once the caller takes the sine and cosine. No rejection, so a draw is one block
/// whatever the values; written as plain loops over the blocks so that the compiler vectorizes
/// them.
inline void box_muller_batch(std::uint64_t seed, std::uint64_t stream, std::uint64_t first,
                             std::size_t m, double* radius, double* angle) {
  constexpr double kTwoPi = 6.283185307179586;
  std::uint32_t w[4][kBoxMullerBatch];
  std::uint32_t* const words[4] = {w[0], w[1], w[2], w[3]};
  philox4x32_batch(seed, stream, first, m, words);
  for (std::size_t i = 0; i < m; ++i) {
    radius[2 * i] = uniform32(w[0][i]);
    radius[2 * i + 1] = uniform32(w[2][i]);
    angle[2 * i] = kTwoPi * uniform32(w[1][i]);
    angle[2 * i + 1] = kTwoPi * uniform32(w[3][i]);
  }
  for (std::size_t i = 0; i < 2 * m; ++i) radius[i] = std::sqrt(-2.0 * log_unit(radius[i]));
}

}  // namespace rangelib
