// RayMarching::march: the batched calls' ray marching, eight rays at a time in AVX2 lanes.
#pragma once

#include "rangelib/ray_marching.hpp"

#include <immintrin.h>

#include <cstddef>

namespace rangelib {

/// Marches the rays that next(ray, limit, t0, index) gives (false once there are none) and
/// calls finish(index, t0, hit) for each, hit as `cast` returns it. Two groups of four lanes;
/// a group's step is the scalar `step` for all four at once, without a branch: each lane's
/// jump, cell step and hit are all computed and the right one selected. The only branch left
/// is whether a lane finished, and a finished lane takes the next ray at once, so the lanes
/// stay full. On the basement map's fans this measured 74 ns per ray against 112 for four
/// scalar marches interleaved, whose jump / cell step / hit branches mispredicted at every
/// ray's end. The arithmetic is the scalar step's, operation for operation (fused where
/// `along` is), so every range is the same.
template <class Next, class Finish>
void RayMarching::march(Next&& next, Finish&& finish) const {
  constexpr int kGroups = 2, kWidth = 4, kAll = kGroups * kWidth;
  struct alignas(32) Lanes {
    double x[kAll], y[kAll], dx[kAll], dy[kAll], inv_dx[kAll], inv_dy[kAll], t[kAll], limit[kAll];
    int c[kAll], r[kAll], sc[kAll], sr[kAll], ec[kAll], er[kAll];
    int code[kAll];  // the code of cell (c, r), read a group step ahead
    double t0[kAll];
    std::size_t index[kAll];
  } lanes;
  // A lane without a ray steps with its group but stays in cell (0, 0): at its middle and
  // still, so a jump moves it nowhere; a cell step's edge times are 0 (t stays) and its column
  // and row steps 0. (With infinite edge times, as before, t went to inf and a jump from there
  // to NaN cells, harmless only because the next code's index is masked off the grid.)
  const auto rest = [&](int l) {
    lanes.x[l] = lanes.y[l] = 0.5;
    lanes.dx[l] = lanes.dy[l] = lanes.t[l] = lanes.limit[l] = 0.0;
    lanes.inv_dx[l] = lanes.inv_dy[l] = 0.0;
    lanes.c[l] = lanes.r[l] = lanes.sc[l] = lanes.sr[l] = 0;
    lanes.ec[l] = lanes.er[l] = 2;
    lanes.code[l] = 0;
  };
  // Gives lane l the next ray; false (and the lane rests) when there is none.
  const auto take = [&](int l) {
    Ray ray;
    double limit, t0;
    std::size_t index;
    if (!next(ray, limit, t0, index)) {
      rest(l);
      return false;
    }
    const State s = begin(ray, limit);
    lanes.x[l] = s.ray.x;
    lanes.y[l] = s.ray.y;
    lanes.dx[l] = s.ray.dx;
    lanes.dy[l] = s.ray.dy;
    lanes.inv_dx[l] = s.inv_dx;
    lanes.inv_dy[l] = s.inv_dy;
    lanes.t[l] = s.t;
    lanes.limit[l] = s.limit;
    lanes.c[l] = s.c;
    lanes.r[l] = s.r;
    lanes.sc[l] = s.sc;
    lanes.sr[l] = s.sr;
    lanes.ec[l] = s.ec;
    lanes.er[l] = s.er;
    lanes.code[l] = code_at(s.r, s.c);
    lanes.t0[l] = t0;
    lanes.index[l] = index;
    return true;
  };
  int busy[kGroups] = {};  // bit k of group g: lane g * kWidth + k holds a ray
  int live = 0;
  for (int l = 0; l < kAll; ++l)
    if (take(l)) busy[l / kWidth] |= 1 << (l % kWidth), ++live;

  const std::uint8_t* code = code_.data();
  const int w = grid().width(), h = grid().height();
  const __m128i width = _mm_set1_epi32(w), last_c = _mm_set1_epi32(w - 1),
                last_r = _mm_set1_epi32(h - 1), none = _mm_set1_epi32(-1),
                occupied = _mm_set1_epi32(kOccupied), zero = _mm_setzero_si128();
  const __m256d unit = _mm256_set1_pd(1.0 / kPerCell), corner = _mm256_set1_pd(kCorner);
  const __m256i low_halves = _mm256_setr_epi32(0, 2, 4, 6, 0, 0, 0, 0);
  const auto ints = [](const int* p) { return _mm_load_si128(reinterpret_cast<const __m128i*>(p)); };
  while (live > 0) {
    for (int g = 0; g < kGroups; ++g) {
      if (!busy[g]) continue;
      const int o = g * kWidth;
      const __m128i c = ints(lanes.c + o), r = ints(lanes.r + o), k = ints(lanes.code + o);
      const __m128i hit = _mm_cmpeq_epi32(k, occupied);
      const __m128i jump = _mm_andnot_si128(_mm_or_si128(hit, _mm_cmpeq_epi32(k, zero)), none);
      const __m256d t = _mm256_load_pd(lanes.t + o), x = _mm256_load_pd(lanes.x + o),
                    y = _mm256_load_pd(lanes.y + o);
      // A jump, as `step` takes it.
      const __m256d tj = _mm256_fmadd_pd(_mm256_cvtepi32_pd(k), unit, t);
      const __m128i cj = _mm256_cvttpd_epi32(_mm256_floor_pd(_mm256_fmadd_pd(tj, _mm256_load_pd(lanes.dx + o), x)));
      const __m128i rj = _mm256_cvttpd_epi32(_mm256_floor_pd(_mm256_fmadd_pd(tj, _mm256_load_pd(lanes.dy + o), y)));
      // A cell step, as `step` takes it.
      const __m256d tc = _mm256_mul_pd(_mm256_sub_pd(_mm256_cvtepi32_pd(_mm_add_epi32(c, ints(lanes.ec + o))), x),
                                       _mm256_load_pd(lanes.inv_dx + o));
      const __m256d tr = _mm256_mul_pd(_mm256_sub_pd(_mm256_cvtepi32_pd(_mm_add_epi32(r, ints(lanes.er + o))), y),
                                       _mm256_load_pd(lanes.inv_dy + o));
      const __m256d column_pd = _mm256_cmp_pd(tc, tr, _CMP_LT_OQ);
      const __m128i column = _mm256_castsi256_si128(
          _mm256_permutevar8x32_epi32(_mm256_castpd_si256(column_pd), low_halves));
      const __m256d tw = _mm256_max_pd(_mm256_blendv_pd(tr, tc, column_pd), t);
      const __m128i cw = _mm_add_epi32(c, _mm_and_si128(column, ints(lanes.sc + o)));
      const __m128i rw = _mm_add_epi32(r, _mm_andnot_si128(column, ints(lanes.sr + o)));
      // Select per lane: a jump, a cell step, or (on an occupied cell) stay.
      const __m256d jump_pd = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(jump));
      const __m256d hit_pd = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(hit));
      const __m256d t1 = _mm256_blendv_pd(_mm256_blendv_pd(tw, t, hit_pd), tj, jump_pd);
      __m128i c1 = _mm_blendv_epi8(_mm_blendv_epi8(cw, c, hit), cj, jump);
      __m128i r1 = _mm_blendv_epi8(_mm_blendv_epi8(rw, r, hit), rj, jump);
      _mm256_store_pd(lanes.t + o, t1);
      _mm_store_si128(reinterpret_cast<__m128i*>(lanes.c + o), c1);
      _mm_store_si128(reinterpret_cast<__m128i*>(lanes.r + o), r1);
      // Lanes stepping through a cell corner (rare) take the corner rule, as `step` does.
      const int stepping = ~(_mm_movemask_ps(_mm_castsi128_ps(_mm_or_si128(hit, jump)))) & busy[g];
      const __m256d gap = _mm256_andnot_pd(_mm256_set1_pd(-0.0), _mm256_sub_pd(tc, tr));
      int corners = _mm256_movemask_pd(_mm256_cmp_pd(gap, corner, _CMP_LE_OQ)) & stepping;
      if (__builtin_expect(corners != 0, 0)) {
        alignas(16) int c0[kWidth], r0[kWidth];
        _mm_store_si128(reinterpret_cast<__m128i*>(c0), c);
        _mm_store_si128(reinterpret_cast<__m128i*>(r0), r);
        for (; corners; corners &= corners - 1) {
          const int lane = __builtin_ctz(corners), l = o + lane;
          lanes.c[l] = c0[lane];
          lanes.r[l] = r0[lane];
          step_through_corner(lanes.r[l], lanes.c[l], lanes.sr[l], lanes.sc[l],
                              [&](int rr, int cc) { return blocked(rr, cc); });
        }
        c1 = ints(lanes.c + o);
        r1 = ints(lanes.r + o);
      }
      const __m128i outside =
          _mm_or_si128(_mm_or_si128(_mm_cmplt_epi32(c1, zero), _mm_cmplt_epi32(r1, zero)),
                       _mm_or_si128(_mm_cmpgt_epi32(c1, last_c), _mm_cmpgt_epi32(r1, last_r)));
      // The next step's codes, read now so that their loads overlap the other group's step
      // (four byte loads: measured faster than a gather; a lane that left the grid reads cell 0).
      const __m128i at = _mm_andnot_si128(outside, _mm_add_epi32(_mm_mullo_epi32(r1, width), c1));
      _mm_store_si128(reinterpret_cast<__m128i*>(lanes.code + o),
                      _mm_setr_epi32(code[_mm_extract_epi32(at, 0)], code[_mm_extract_epi32(at, 1)],
                                     code[_mm_extract_epi32(at, 2)], code[_mm_extract_epi32(at, 3)]));
      const int hits = _mm_movemask_ps(_mm_castsi128_ps(hit));
      const int beyond = _mm256_movemask_pd(_mm256_cmp_pd(t1, _mm256_load_pd(lanes.limit + o), _CMP_GT_OQ));
      int done = (hits | beyond | _mm_movemask_ps(_mm_castsi128_ps(outside))) & busy[g];
      for (; done; done &= done - 1) {
        const int lane = __builtin_ctz(done), l = o + lane;
        finish(lanes.index[l], lanes.t0[l], (hits >> lane) & 1 ? lanes.t[l] : kNoHit);
        if (!take(l)) busy[g] &= ~(1 << lane), --live;
      }
    }
  }
}

}  // namespace rangelib
