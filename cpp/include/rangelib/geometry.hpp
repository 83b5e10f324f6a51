// Where a line meets an axis-aligned box, and how far the grid reaches along and across a
// heading: the clipping and extents shared by the queries and the precomputed methods.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

namespace rangelib {

/// An interval [t0, t1] of a line's parameter t; empty when !(t0 <= t1).
struct Span {
  double t0, t1;
  bool empty() const { return !(t0 <= t1); }
};

/// An axis-aligned box [x0, x1] x [y0, y1].
struct Box {
  double x0, x1, y0, y1;
};

/// Narrows `span` to the t at which p + t d lies in [lo, hi] (one slab of the slab method). A
/// line parallel to the slab keeps its span inside it and empties it outside; so does one whose
/// 1 / d overflows (|d| < 6e-309: it moves less than 1e-290 cells along any span).
inline void clip_slab(double p, double d, double lo, double hi, Span& span) {
  const double inv = 1.0 / d;
  if (!std::isfinite(inv)) {
    if (!(p >= lo && p <= hi)) span.t0 = std::numeric_limits<double>::infinity();
    return;
  }
  double a = (lo - p) * inv, b = (hi - p) * inv;
  if (a > b) std::swap(a, b);
  span.t0 = std::max(span.t0, a);
  span.t1 = std::min(span.t1, b);
}

/// `span` narrowed to the t at which (x, y) + t (dx, dy) lies in `box`.
inline Span clip_to_box(double x, double y, double dx, double dy, const Box& box, Span span) {
  clip_slab(x, dx, box.x0, box.x1, span);
  clip_slab(y, dy, box.y0, box.y1, span);
  return span;
}

/// The grid rectangle [0, w] x [0, h] seen from heading (cos, sin): the ranges of the lateral
/// coordinate l = y cos - x sin and of the distance along the heading s = x cos + y sin over
/// its corners.
struct DirectionExtent {
  double l_lo, l_hi, s_lo, s_hi;
};

inline DirectionExtent direction_extent(double w, double h, double cos, double sin) {
  const double l[4] = {0.0, -w * sin, h * cos, h * cos - w * sin};
  const double s[4] = {0.0, w * cos, h * sin, w * cos + h * sin};
  return {*std::min_element(l, l + 4), *std::max_element(l, l + 4), *std::min_element(s, s + 4),
          *std::max_element(s, s + 4)};
}

}  // namespace rangelib
