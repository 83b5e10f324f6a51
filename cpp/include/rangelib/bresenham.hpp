// Bresenham-style grid walking, done exactly: the cell traversal of Amanatides and Woo.
#pragma once

#include "rangelib/method.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace rangelib {

/// Walks the ray cell by cell (BL in the CDDT paper). Where Bresenham's line visits one cell per
/// step of the major axis and so can pass diagonally between two occupied cells, this walk
/// (Amanatides and Woo, "A Fast Voxel Traversal Algorithm", 1987) visits every cell the ray
/// crosses, in order, and returns the exact distance to the boundary of the first occupied one.
/// Cost is linear in the range; no precomputation.
class Bresenham : public Method {
 public:
  using Method::Method;

  double cast(const Ray& ray, double limit) const {
    const OccupancyGrid& g = grid();
    const int w = g.width(), h = g.height();
    int c = std::clamp(int(std::floor(ray.x)), 0, w - 1);
    int r = std::clamp(int(std::floor(ray.y)), 0, h - 1);
    if (g.occupied(r, c)) return 0.0;
    constexpr double inf = std::numeric_limits<double>::infinity();
    const int sc = ray.dx > 0 ? 1 : -1, sr = ray.dy > 0 ? 1 : -1;
    const double dtc = ray.dx != 0 ? std::abs(1.0 / ray.dx) : inf;
    const double dtr = ray.dy != 0 ? std::abs(1.0 / ray.dy) : inf;
    // Distance along the ray to the next column and row boundary.
    double tc = ray.dx != 0 ? (ray.dx > 0 ? c + 1 - ray.x : ray.x - c) * dtc : inf;
    double tr = ray.dy != 0 ? (ray.dy > 0 ? r + 1 - ray.y : ray.y - r) * dtr : inf;
    for (;;) {
      double t;
      if (tc < tr) {
        t = tc;
        tc += dtc;
        c += sc;
        if (c < 0 || c >= w) return kNoHit;
      } else {
        t = tr;
        tr += dtr;
        r += sr;
        if (r < 0 || r >= h) return kNoHit;
      }
      if (t > limit) return kNoHit;
      if (g.occupied(r, c)) return t;
    }
  }
};

}  // namespace rangelib
