// The beam sensor model's scoring of a block of poses: each beam's range to its table cell, and
// the cell's log likelihood added to its pose's sum, in beam order.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#if defined(__AVX2__)
#include <immintrin.h>
#endif

namespace rangelib {

/// std::round(x) for x >= 0 or NaN, inline and branch-free (the library call was a tenth of the
/// sensor model, and a branch on the fraction is mispredicted half the time).
inline double round_nonnegative(double x) {
  const double t = std::trunc(x);
  const double up = x - t >= 0.5 ? 1.0 : 0.0;  // x - t is exact
  return t + up;
}

/// cells[q] = min(round(ranges[q] * inv), top) as an integer for q < n, negative where that is
/// below zero or NaN (top < 2^31). With AVX2 four at a time, the same operations in lanes.
inline void table_cells(const double* ranges, std::size_t n, double inv, double top,
                        std::int32_t* cells) {
  std::size_t q = 0;
#if defined(__AVX2__)
  const __m256d vinv = _mm256_set1_pd(inv), vtop = _mm256_set1_pd(top),
                half = _mm256_set1_pd(0.5), one = _mm256_set1_pd(1.0);
  for (; q + 4 <= n; q += 4) {
    const __m256d x = _mm256_mul_pd(_mm256_loadu_pd(ranges + q), vinv);
    const __m256d t = _mm256_round_pd(x, _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC);
    const __m256d up = _mm256_and_pd(_mm256_cmp_pd(_mm256_sub_pd(x, t), half, _CMP_GE_OQ), one);
    const __m256d d = _mm256_min_pd(vtop, _mm256_add_pd(t, up));  // NaN stays NaN
    // Truncation keeps d's sign; NaN comes out as INT32_MIN.
    _mm_storeu_si128(reinterpret_cast<__m128i*>(cells + q), _mm256_cvttpd_epi32(d));
  }
#endif
  for (; q < n; ++q) {
    const double d = std::min(round_nonnegative(ranges[q] * inv), top);
    cells[q] = d >= 0.0 ? std::int32_t(d) : -1;
  }
}

/// acc[i] += sum_j rows[j][cells[i * beams + j]] in beam order for the poses i < count; a
/// negative cell adds NaN.
inline void add_log_likelihoods(const double* const* rows, const std::int32_t* cells,
                                std::size_t count, std::size_t beams, double* acc) {
  const auto at = [](const double* row, std::int32_t d) {
    return d >= 0 ? row[d] : std::numeric_limits<double>::quiet_NaN();
  };
  // Four poses at a time: four independent chains of additions, in registers.
  std::size_t i = 0;
  for (; i + 4 <= count; i += 4) {
    const std::int32_t* c = cells + i * beams;
    double a0 = acc[i], a1 = acc[i + 1], a2 = acc[i + 2], a3 = acc[i + 3];
    for (std::size_t j = 0; j < beams; ++j) {
      const double* row = rows[j];
      a0 += at(row, c[j]);
      a1 += at(row, c[beams + j]);
      a2 += at(row, c[2 * beams + j]);
      a3 += at(row, c[3 * beams + j]);
    }
    acc[i] = a0, acc[i + 1] = a1, acc[i + 2] = a2, acc[i + 3] = a3;
  }
  for (; i < count; ++i)
    for (std::size_t j = 0; j < beams; ++j) acc[i] += at(rows[j], cells[i * beams + j]);
}

}  // namespace rangelib
