// A counter-based random generator: every number is a pure function of (seed, stream, index),
// so a loop over particles draws the same numbers on any number of threads, in any order.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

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

/// Four standard normals of block (seed, stream, index), by Box and Muller (each pair of words
/// gives a radius and an angle; no rejection, so a draw is one block whatever the values).
/// `sincos` is the caller's cos and sin of the two angles.
struct Normals4 {
  double radius[2];
  double angle[2];  // radians in (0, 2 pi)
};
inline Normals4 box_muller_parts(std::uint64_t seed, std::uint64_t stream, std::uint64_t index) {
  constexpr double kTwoPi = 6.283185307179586;
  const auto w = philox4x32(seed, stream, index);
  return {{std::sqrt(-2.0 * std::log(uniform32(w[0]))), std::sqrt(-2.0 * std::log(uniform32(w[2])))},
          {kTwoPi * uniform32(w[1]), kTwoPi * uniform32(w[3])}};
}

}  // namespace rangelib
