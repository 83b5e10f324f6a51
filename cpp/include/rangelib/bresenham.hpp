// Bresenham-style grid walking, done exactly: the cell traversal of Amanatides and Woo.
#pragma once

#include "rangelib/corner.hpp"
#include "rangelib/method.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace rangelib {

/// Walks the ray cell by cell (BL in the CDDT paper). Where Bresenham's line visits one cell per
/// step of the major axis and so can pass diagonally between two occupied cells, this walk
/// (Amanatides and Woo, "A Fast Voxel Traversal Algorithm", 1987) visits every cell the ray
/// crosses, in order, and returns the exact distance to the boundary of the first occupied one.
/// The per-step choice between the next column and the next row compares fixed-point integers
/// (one-cycle adds instead of four-cycle floating-point ones on the loop's critical path); the
/// distance returned is computed in floating point from the boundary actually crossed. Steps
/// whose fixed-point times are too close to order are decided on floating-point times by the
/// corner rule (corner.hpp), as every method decides them; that test measured about 10% of the
/// walk's speed on the basement map, the price of one answer at corners. Cost is linear in
/// the range; no precomputation.
class Bresenham : public Method {
 public:
  using Method::Method;

  /// Nothing beyond the grid.
  std::size_t memory_bytes() const { return 0; }

  double cast(const Ray& ray, double limit) const {
    const OccupancyGrid& g = grid();
    const int w = g.width(), h = g.height();
    auto [r, c] = g.cell_of(ray.x, ray.y);
    const std::uint8_t* cell = g.cells().data() + std::size_t(r) * w + c;
    if (*cell) return 0.0;
    const int sc = ray.dx > 0 ? 1 : -1, sr = ray.dy > 0 ? 1 : -1;
    const std::ptrdiff_t row_step = ray.dy > 0 ? w : -std::ptrdiff_t(w);
    // Distances along the ray to the next column / row boundary and between boundaries, in
    // fixed point; an axis the ray (almost) does not move along gets a distance past any limit,
    // and so does one it does not move along at all from a cell edge (0 * inf: NaN, which
    // std::min(far, NaN) turns into far; as a distance below every other it walked such a ray
    // off across rows, or to a range of -inf).
    const auto fixed = [](double v) { return std::int64_t(std::min(double(kFar), v * kOne)); };
    const double inv_dx = std::abs(1.0 / ray.dx), inv_dy = std::abs(1.0 / ray.dy);
    std::int64_t tc = fixed((ray.dx > 0 ? c + 1 - ray.x : ray.x - c) * inv_dx);
    std::int64_t tr = fixed((ray.dy > 0 ? r + 1 - ray.y : ray.y - r) * inv_dy);
    const std::int64_t dtc = fixed(inv_dx), dtr = fixed(inv_dy), end = fixed(limit);
    const int c_out = sc > 0 ? w : -1, r_out = sr > 0 ? h : -1;  // first index off the grid
    for (;;) {
      const std::int64_t gap = tc - tr;
      bool column = gap < -kNear;
      if (!column && __builtin_expect(gap <= kNear, 0)) {
        const NearStep next = near_step(ray, limit, r, c, sr, sc);
        if (next.what == Near::kDone) return next.hit;
        if (next.what == Near::kDiagonal) {
          r += sr;
          c += sc;
          cell = g.cells().data() + std::size_t(r) * w + c;
          tc += dtc;
          tr += dtr;
          continue;
        }
        column = next.what == Near::kColumn;
      }
      if (column) {
        c += sc;
        if (tc > end || c == c_out) return kNoHit;
        cell += sc;
        if (*cell) return exact(ray.x, ray.dx, sc > 0 ? c : c + 1, limit);
        tc += dtc;
      } else {
        r += sr;
        if (tr > end || r == r_out) return kNoHit;
        cell += row_step;
        if (*cell) return exact(ray.y, ray.dy, sr > 0 ? r : r + 1, limit);
        tr += dtr;
      }
    }
  }

 private:
  static constexpr double kOne = 4294967296.0;           // 2^32 per cell
  static constexpr std::int64_t kFar = std::int64_t(1) << 62;
  /// Fixed-point times closer than this (1/256 cell) are compared exactly: beyond the rounding
  /// that 2^24 steps can add up to.
  static constexpr std::int64_t kNear = std::int64_t(1) << 24;

  enum class Near { kColumn, kRow, kDiagonal, kDone };
  struct NearStep {
    Near what;
    double hit;  ///< when done
  };
  /// A step from cell (r, c) whose fixed-point times are too close to order (rare, so out of
  /// the loop, and by value: a reference to the loop's cell would keep it out of registers):
  /// decided on the times every method computes, by the corner rule (corner.hpp). Says which
  /// edge to cross, or that the ray goes through the corner into the diagonal cell, or is done
  /// (an occupied cell touched at the corner, or off the grid).
  [[gnu::cold, gnu::noinline]] NearStep near_step(const Ray& ray, double limit, int r, int c,
                                                  int sr, int sc) const {
    const OccupancyGrid& g = grid();
    const double tc = (c + (sc > 0) - ray.x) * (1.0 / ray.dx);
    const double tr = (r + (sr > 0) - ray.y) * (1.0 / ray.dy);
    if (!through_corner(tc, tr)) return {tc < tr ? Near::kColumn : Near::kRow, 0.0};
    const double t = std::max(0.0, std::min(tc, tr));
    if (t > limit) return {Near::kDone, kNoHit};
    step_through_corner(r, c, sr, sc, [&](int rr, int cc) { return g.inside(rr, cc) && g.occupied(rr, cc); });
    if (!g.inside(r, c)) return {Near::kDone, kNoHit};
    return {g.occupied(r, c) ? Near::kDone : Near::kDiagonal, t};  // only the diagonal is free
  }

  /// Exact distance from p along direction d to the boundary coordinate b.
  static double exact(double p, double d, double b, double limit) {
    const double t = (b - p) / d;
    return t <= limit ? t : kNoHit;
  }
};

}  // namespace rangelib
