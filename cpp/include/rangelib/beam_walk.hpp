// The cells a beam crosses, in order, each with the distances at which the beam enters and
// leaves it: the traversal of Amanatides and Woo for a caller that needs every cell, not only
// the first occupied one (Bresenham::cast stops there and keeps its steps in fixed point).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

namespace rangelib {

/// A cell of a beam's walk: row, column, and the distances along the beam (cells) at which the
/// beam enters and leaves it.
struct WalkStep {
  std::int64_t r, c;
  double enter, exit;
};

/// Walks the cells of the unbounded grid that the beam from grid point (x, y) along the unit
/// direction (dx, dy) crosses, in order, calling visit(step) for each until it returns false or
/// the beam leaves the rectangle [0, width] x [0, height] moving away from it (no later cell can
/// be inside). Cell (r, c) is [c, c+1] x [r, r+1]. On a tie (the beam through a corner) the walk
/// steps to the next row. Plain double arithmetic with no multiply-add to contract, so that the
/// numpy reference (rangelib.reference_mapping) finds the same cells and distances. The caller
/// passes finite values.
template <class Visit>
void walk_beam(double x, double y, double dx, double dy, std::int64_t height, std::int64_t width,
               Visit&& visit) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  WalkStep s{std::int64_t(std::floor(y)), std::int64_t(std::floor(x)), 0.0, 0.0};
  const int sc = dx > 0 ? 1 : -1, sr = dy > 0 ? 1 : -1;
  double next_c = dx > 0 ? (double(s.c) + 1.0 - x) / dx : dx < 0 ? (x - double(s.c)) / -dx : kInf;
  double next_r = dy > 0 ? (double(s.r) + 1.0 - y) / dy : dy < 0 ? (y - double(s.r)) / -dy : kInf;
  const double delta_c = dx != 0 ? 1.0 / std::abs(dx) : kInf;
  const double delta_r = dy != 0 ? 1.0 / std::abs(dy) : kInf;
  for (;;) {
    const bool along_c = next_c < next_r;
    s.exit = along_c ? next_c : next_r;
    if (!visit(static_cast<const WalkStep&>(s))) return;
    const bool away = (s.c < 0 && sc < 0) || (s.c >= width && sc > 0) || (s.r < 0 && sr < 0) ||
                      (s.r >= height && sr > 0);
    if (away || s.exit == kInf) return;
    s.enter = s.exit;
    if (along_c) {
      s.c += sc;
      next_c += delta_c;
    } else {
      s.r += sr;
      next_r += delta_r;
    }
  }
}

}  // namespace rangelib
