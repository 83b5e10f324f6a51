// A counter-based random generator: every number is a pure function of (seed, stream, index),
// so a loop over particles draws the same numbers on any number of threads, in any order.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#if defined(__AVX2__)
#include <immintrin.h>
#endif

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

#if defined(__AVX2__)
/// Blocks first + i, ..., first + i + Ops::kLanes - 1 of philox4x32 into words[j][i...], in the
/// 64-bit lanes of an Ops::V. A 32 x 32 -> 64-bit multiply is one instruction here (vpmuludq, of
/// each lane's low half) where the compiler's vectorized loop widened the words and multiplied
/// in 64 bits. The lanes keep their high halves unmasked: every operation's low half depends
/// only on low halves, and a product is exact.
template <class Ops>
inline void philox4x32_lanes(std::uint64_t seed, std::uint64_t stream, std::uint64_t first,
                             std::uint32_t* const words[4], std::size_t i) {
  using V = typename Ops::V;
  V c0 = Ops::add(Ops::set1(first + i), Ops::lane_index());
  V c1 = Ops::srl32(c0);
  V c2 = Ops::set1(stream), c3 = Ops::set1(stream >> 32);
  const V m0 = Ops::set1(0xD2511F53u), m1 = Ops::set1(0xCD9E8D57u);
  std::uint32_t k0 = std::uint32_t(seed), k1 = std::uint32_t(seed >> 32);
  for (int round = 0; round < 10; ++round) {
    const V p0 = Ops::mul32(c0, m0), p1 = Ops::mul32(c2, m1);
    c0 = Ops::xor3(Ops::srl32(p1), c1, Ops::set1(k0));
    c2 = Ops::xor3(Ops::srl32(p0), c3, Ops::set1(k1));
    c1 = p1;
    c3 = p0;
    k0 += 0x9E3779B9u;
    k1 += 0xBB67AE85u;
  }
  Ops::store_low_halves(words[0] + i, c0);
  Ops::store_low_halves(words[1] + i, c1);
  Ops::store_low_halves(words[2] + i, c2);
  Ops::store_low_halves(words[3] + i, c3);
}
#endif

#if defined(__AVX512F__)
struct PhiloxLanes {  // eight blocks in an AVX-512 register
  using V = __m512i;
  static constexpr std::size_t kLanes = 8;
  static V set1(std::uint64_t v) { return _mm512_set1_epi64(std::int64_t(v)); }
  static V lane_index() { return _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7); }
  static V add(V a, V b) { return _mm512_add_epi64(a, b); }
  // The zero-masked forms: GCC 12 warns of the plain ones' undefined pass-through operand.
  static V srl32(V a) { return _mm512_maskz_srli_epi64(0xFF, a, 32); }
  static V mul32(V a, V b) { return _mm512_maskz_mul_epu32(0xFF, a, b); }
  static V xor3(V a, V b, V c) { return _mm512_ternarylogic_epi64(a, b, c, 0x96); }
  static void store_low_halves(std::uint32_t* out, V a) { _mm512_mask_cvtepi64_storeu_epi32(out, 0xFF, a); }
};
#elif defined(__AVX2__)
struct PhiloxLanes {  // four blocks in an AVX2 register
  using V = __m256i;
  static constexpr std::size_t kLanes = 4;
  static V set1(std::uint64_t v) { return _mm256_set1_epi64x(std::int64_t(v)); }
  static V lane_index() { return _mm256_setr_epi64x(0, 1, 2, 3); }
  static V add(V a, V b) { return _mm256_add_epi64(a, b); }
  static V srl32(V a) { return _mm256_srli_epi64(a, 32); }
  static V mul32(V a, V b) { return _mm256_mul_epu32(a, b); }
  static V xor3(V a, V b, V c) { return _mm256_xor_si256(_mm256_xor_si256(a, b), c); }
  static void store_low_halves(std::uint32_t* out, V a) {
    const V packed = _mm256_permutevar8x32_epi32(a, _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out), _mm256_castsi256_si128(packed));
  }
};
#endif

/// Blocks first + i for i in [begin, m) of philox4x32 into words[j][i], round by round over
/// arrays of counters: a loop the compiler vectorizes in any build (SSE2 too), and the tail of
/// the lanes below.
inline void philox4x32_rounds(std::uint64_t seed, std::uint64_t stream, std::uint64_t first,
                              std::size_t begin, std::size_t m, std::uint32_t* const words[4]) {
  std::uint32_t* __restrict c0 = words[0];
  std::uint32_t* __restrict c1 = words[1];
  std::uint32_t* __restrict c2 = words[2];
  std::uint32_t* __restrict c3 = words[3];
  for (std::size_t i = begin; i < m; ++i) {
    c0[i] = std::uint32_t(first + i);
    c1[i] = std::uint32_t((first + i) >> 32);
    c2[i] = std::uint32_t(stream);
    c3[i] = std::uint32_t(stream >> 32);
  }
  std::uint32_t k0 = std::uint32_t(seed), k1 = std::uint32_t(seed >> 32);
  for (int round = 0; round < 10; ++round) {
    for (std::size_t i = begin; i < m; ++i) {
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

/// The blocks (seed, stream, first + i) of philox4x32 for i < m, word j of block i into
/// words[j][i]: the same bits, in vector lanes where the build has them (AVX-512 or AVX2),
/// the rest (all of them in a build without) round by round over arrays.
inline void philox4x32_batch(std::uint64_t seed, std::uint64_t stream, std::uint64_t first,
                             std::size_t m, std::uint32_t* const words[4]) {
  std::size_t i = 0;
#if defined(__AVX2__)
  for (; i + PhiloxLanes::kLanes <= m; i += PhiloxLanes::kLanes)
    philox4x32_lanes<PhiloxLanes>(seed, stream, first, words, i);
#endif
  philox4x32_rounds(seed, stream, first, i, m, words);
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
