// The likelihood field model's inner loop in vector lanes (builds with AVX2 and FMA): eight
// poses at a time with AVX2 (two vectors of four doubles), sixteen with AVX-512 F and DQ (two
// of eight). The same coordinates as weigh_block_scalar and integer sums, so the same results.
#pragma once

#include "rangelib/likelihood_field_kernel.hpp"

#include <immintrin.h>

#include <cstddef>
#include <cstdint>

namespace rangelib {

/// Largest ring side (grid side + 2) the vector paths take: rows and columns go through int16.
constexpr int kMaxSimdSide = 32767;

/// Ring cell indices of eight lanes from their truncated biased columns and rows (as
/// _mm256_cvttpd_epi32 gives them: exact for the coordinates that matter, >= 0 and below
/// 2^31; the rest, NaN included, come out negative or large). Columns and rows are packed to
/// int16 with saturation, clamped onto the ring by an unsigned minimum (a negative one lands on
/// the far ring instead of the near one, ring_cell's 0: both hold the cap), interleaved as
/// (col, row) pairs, and row * wb + col formed in one multiply-add: four instructions for eight
/// lanes, where clamping in 32 bits and a 32-bit multiply took eleven.
class RingIndex {
 public:
  explicit RingIndex(const FieldLookup& f)
      : last_(_mm256_setr_epi16(f.wb - 1, f.wb - 1, f.wb - 1, f.wb - 1, f.hb - 1, f.hb - 1,
                                f.hb - 1, f.hb - 1, f.wb - 1, f.wb - 1, f.wb - 1, f.wb - 1,
                                f.hb - 1, f.hb - 1, f.hb - 1, f.hb - 1)),
        pairs_(_mm256_setr_epi8(0, 1, 8, 9, 2, 3, 10, 11, 4, 5, 12, 13, 6, 7, 14, 15, 0, 1, 8, 9,
                                2, 3, 10, 11, 4, 5, 12, 13, 6, 7, 14, 15)),
        weights_(_mm256_set1_epi32(int(unsigned(f.wb) << 16 | 1u))) {}

  /// Lanes 0-3 of `col` and `row` give indices 0-3, lanes 4-7 indices 4-7.
  __m256i operator()(__m256i col, __m256i row) const {
    // Per 128-bit half: (col[0..3], row[0..3]) as int16.
    const __m256i packed = _mm256_packs_epi32(col, row);
    const __m256i clamped = _mm256_min_epu16(packed, last_);
    return _mm256_madd_epi16(_mm256_shuffle_epi8(clamped, pairs_), weights_);
  }

 private:
  __m256i last_, pairs_, weights_;
};

/// The field's stored values at eight indices: 32-bit words gathered at 2-byte steps (uint16
/// has no gather), the high half dropped; one value of padding after the last keeps its word
/// inside.
inline __m256i gather_field(const FieldLookup& f, __m256i index) {
  const __m256i words = _mm256_i32gather_epi32(reinterpret_cast<const int*>(f.field), index, 2);
  return _mm256_and_si256(words, _mm256_set1_epi32(0xFFFF));
}

#if defined(__AVX512F__) && defined(__AVX512DQ__)
/// Ring cell indices of sixteen lanes, given as two vectors of eight biased columns and rows,
/// in 64-bit lanes: each conversion and clamp is one instruction, where the 32-bit conversion
/// takes two and the 16-bit packing of RingIndex five more for eight lanes. Truncated (NaN and
/// anything beyond int64 come out as its minimum), then clamped by an unsigned minimum to the
/// ring's last column or row, so that a negative one lands on the far ring instead of the near
/// one (ring_cell's 0): both hold the cap. row * wb + col in 64 bits (both below 2^15), and the
/// low halves of the two vectors joined into one of sixteen 32-bit indices.
class RingIndex16 {
 public:
  explicit RingIndex16(const FieldLookup& f)
      : last_col_(_mm512_set1_epi64(f.wb - 1)),
        last_row_(_mm512_set1_epi64(f.hb - 1)),
        wb_(_mm512_set1_epi64(f.wb)),
        low_halves_(_mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30)) {}

  __m512i operator()(__m512d gx0, __m512d gy0, __m512d gx1, __m512d gy1) const {
    return _mm512_permutex2var_epi32(eight(gx0, gy0), low_halves_, eight(gx1, gy1));
  }

 private:
  __m512i eight(__m512d gx, __m512d gy) const {
    // The masked forms (all lanes kept): GCC 12 warns about the plain ones' undefined source.
    const __m512i col = _mm512_maskz_min_epu64(0xFF, _mm512_cvttpd_epi64(gx), last_col_);
    const __m512i row = _mm512_maskz_min_epu64(0xFF, _mm512_cvttpd_epi64(gy), last_row_);
    return _mm512_add_epi64(_mm512_maskz_mul_epu32(0xFF, row, wb_), col);
  }

  __m512i last_col_, last_row_, wb_, low_halves_;
};

/// Sixteen poses per pass, as two vectors of eight for the coordinates and one gather of
/// sixteen values.
inline void weigh_block_avx512(const FieldLookup& f, const LaserBlock& b, std::size_t count,
                               const double* ex, const double* ey, std::size_t k,
                               std::uint32_t* acc) {
  const RingIndex16 ring(f);
  const __m512i low16 = _mm512_set1_epi32(0xFFFF);
  for (std::size_t i = 0; i < count; i += 16) {
    const __m512d x0 = _mm512_load_pd(b.x + i), y0 = _mm512_load_pd(b.y + i),
                  c0 = _mm512_load_pd(b.c + i), s0 = _mm512_load_pd(b.s + i);
    const __m512d x1 = _mm512_load_pd(b.x + i + 8), y1 = _mm512_load_pd(b.y + i + 8),
                  c1 = _mm512_load_pd(b.c + i + 8), s1 = _mm512_load_pd(b.s + i + 8);
    __m512i sum = _mm512_setzero_si512();
    for (std::size_t j = 0; j < k; ++j) {
      const __m512d bx = _mm512_set1_pd(ex[j]), by = _mm512_set1_pd(ey[j]);
      const __m512i index =
          ring(_mm512_fnmadd_pd(s0, by, _mm512_fmadd_pd(c0, bx, x0)),
               _mm512_fmadd_pd(c0, by, _mm512_fmadd_pd(s0, bx, y0)),
               _mm512_fnmadd_pd(s1, by, _mm512_fmadd_pd(c1, bx, x1)),
               _mm512_fmadd_pd(c1, by, _mm512_fmadd_pd(s1, bx, y1)));
      // 32-bit words at 2-byte steps (uint16 has no gather), the high half dropped. The masked
      // form (all lanes kept): GCC 12 warns about the plain one's undefined source.
      const __m512i words =
          _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), 0xFFFF, index, f.field, 2);
      sum = _mm512_add_epi32(sum, _mm512_and_si512(words, low16));
    }
    _mm512_storeu_si512(acc + i, sum);
  }
}
#endif

inline void weigh_block_avx2(const FieldLookup& f, const LaserBlock& b, std::size_t count,
                             const double* ex, const double* ey, std::size_t k,
                             std::uint32_t* acc) {
  const RingIndex ring(f);
  for (std::size_t i = 0; i < count; i += 8) {
    const __m256d x0 = _mm256_load_pd(b.x + i), y0 = _mm256_load_pd(b.y + i),
                  c0 = _mm256_load_pd(b.c + i), s0 = _mm256_load_pd(b.s + i);
    const __m256d x1 = _mm256_load_pd(b.x + i + 4), y1 = _mm256_load_pd(b.y + i + 4),
                  c1 = _mm256_load_pd(b.c + i + 4), s1 = _mm256_load_pd(b.s + i + 4);
    __m256i sum = _mm256_setzero_si256();
    const auto truncated = [](__m256d x, __m256d y, __m256d c, __m256d s, __m256d bx,
                              __m256d by, __m128i& col, __m128i& row) {
      const __m256d gx = _mm256_fnmadd_pd(s, by, _mm256_fmadd_pd(c, bx, x));
      const __m256d gy = _mm256_fmadd_pd(c, by, _mm256_fmadd_pd(s, bx, y));
      col = _mm256_cvttpd_epi32(gx);
      row = _mm256_cvttpd_epi32(gy);
    };
    for (std::size_t j = 0; j < k; ++j) {
      const __m256d bx = _mm256_broadcast_sd(ex + j), by = _mm256_broadcast_sd(ey + j);
      __m128i col0, row0, col1, row1;
      truncated(x0, y0, c0, s0, bx, by, col0, row0);
      truncated(x1, y1, c1, s1, bx, by, col1, row1);
      sum = _mm256_add_epi32(
          sum, gather_field(f, ring(_mm256_set_m128i(col1, col0), _mm256_set_m128i(row1, row0))));
    }
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(acc + i), sum);
  }
}

/// count_block_scalar in lanes of eight (the AVX-512 build uses it too).
inline void count_block_avx2(const FieldLookup& f, const LaserBlock& b, std::size_t count,
                             const double* ex, const double* ey, std::size_t k,
                             std::uint16_t below, std::uint32_t* hits) {
  const RingIndex ring(f);
  const __m256i limit = _mm256_set1_epi32(below);
  for (std::size_t i = 0; i < count; i += 8) {
    const __m256d x0 = _mm256_load_pd(b.x + i), y0 = _mm256_load_pd(b.y + i),
                  c0 = _mm256_load_pd(b.c + i), s0 = _mm256_load_pd(b.s + i);
    const __m256d x1 = _mm256_load_pd(b.x + i + 4), y1 = _mm256_load_pd(b.y + i + 4),
                  c1 = _mm256_load_pd(b.c + i + 4), s1 = _mm256_load_pd(b.s + i + 4);
    for (std::size_t j = 0; j < k; ++j) {
      const __m256d bx = _mm256_broadcast_sd(ex + j), by = _mm256_broadcast_sd(ey + j);
      const auto cell = [&](__m256d x, __m256d y, __m256d c, __m256d s, __m128i& col,
                            __m128i& row) {
        col = _mm256_cvttpd_epi32(_mm256_fnmadd_pd(s, by, _mm256_fmadd_pd(c, bx, x)));
        row = _mm256_cvttpd_epi32(_mm256_fmadd_pd(c, by, _mm256_fmadd_pd(s, bx, y)));
      };
      __m128i col0, row0, col1, row1;
      cell(x0, y0, c0, s0, col0, row0);
      cell(x1, y1, c1, s1, col1, row1);
      const __m256i q =
          gather_field(f, ring(_mm256_set_m128i(col1, col0), _mm256_set_m128i(row1, row0)));
      const int mask = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(limit, q)));
      hits[j] += std::uint32_t(__builtin_popcount(unsigned(mask)));
    }
  }
}

}  // namespace rangelib
