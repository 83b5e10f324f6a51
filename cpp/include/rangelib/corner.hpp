// The one rule for a ray through a cell corner, shared by every cell walk (and by the numpy
// reference, rangelib/reference.py): cells are closed squares, so a ray through a corner
// touches all four cells that meet there (docs/RAY_CASTING.md).
#pragma once

#include <cmath>

namespace rangelib {

/// A walk leaving a cell crosses the next column edge at tc and the next row edge at tr (cells
/// along the ray, each computed as (edge - start) * (1 / direction)); it passes through their
/// corner when |tc - tr| <= kCorner. Far above the rounding of those times (about 1e-12 on a
/// grid 10^4 cells wide), far below any distance that matters.
constexpr double kCorner = 1e-9;

inline bool through_corner(double tc, double tr) { return std::abs(tc - tr) <= kCorner; }

/// Moves a walk in cell (r, c), stepping sr rows and sc columns (each +1 or -1), through the
/// corner it leaves by: into a side cell, (r, c + sc) before (r + sr, c), if blocked(r, c)
/// says it is occupied (false off the grid), so that the walk's next look finds it; else on
/// to the diagonal cell. Either way at the corner's distance.
template <class Blocked>
void step_through_corner(int& r, int& c, int sr, int sc, Blocked&& blocked) {
  if (blocked(r, c + sc)) {
    c += sc;
  } else if (blocked(r + sr, c)) {
    r += sr;
  } else {
    r += sr;
    c += sc;
  }
}

}  // namespace rangelib
