// Ray marching on the Euclidean distance transform, with exact cell steps near obstacles.
#pragma once

#include "rangelib/edt.hpp"
#include "rangelib/method.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace rangelib {

/// Sphere tracing on a distance transform (RM in the CDDT paper). A cell whose centre is d cells
/// from the nearest occupied cell centre is at least d - sqrt(2) from any point of an occupied
/// cell, so far from obstacles the ray jumps by that much, never past one. Within a few cells
/// of an obstacle it walks cell boundaries exactly (as Bresenham does) instead of taking ever
/// smaller steps, so the range is exact, not within an epsilon: the speed of marching in open
/// space, the answer of a traversal at the wall.
///
/// The safe jump is stored per cell in whole cells, rounded down and saturated at 255, in one
/// byte: a quarter of a float distance transform in cache, which is what a jump waits on.
class RayMarching : public Method {
 public:
  RayMarching(std::shared_ptr<const OccupancyGrid> grid, double max_range)
      : Method(std::move(grid), max_range) {
    const std::vector<float> distance = distance_transform(this->grid());
    jump_.resize(distance.size());
    for (std::size_t i = 0; i < distance.size(); ++i)
      jump_[i] = std::uint8_t(std::clamp(std::floor(double(distance[i]) - kSqrt2), 0.0, 255.0));
  }

  std::size_t memory_bytes() const { return jump_.size(); }

  double cast(const Ray& ray, double limit) const {
    constexpr double inf = std::numeric_limits<double>::infinity();
    const OccupancyGrid& g = grid();
    const int w = g.width();
    const double inv_dx = ray.dx != 0 ? 1.0 / ray.dx : inf;
    const double inv_dy = ray.dy != 0 ? 1.0 / ray.dy : inf;
    int c = std::clamp(int(std::floor(ray.x)), 0, w - 1);
    int r = std::clamp(int(std::floor(ray.y)), 0, g.height() - 1);
    double t = 0.0;
    for (;;) {
      const std::size_t i = std::size_t(r) * w + c;
      if (const int jump = jump_[i]) {
        t += jump;
        if (t > limit) return kNoHit;
        c = int(std::floor(ray.x + t * ray.dx));
        r = int(std::floor(ray.y + t * ray.dy));
      } else {
        if (g.cells()[i]) return t;
        // Leave the current cell through the nearer of its column and row boundaries.
        const double tc = ray.dx != 0 ? (c + (ray.dx > 0) - ray.x) * inv_dx : inf;
        const double tr = ray.dy != 0 ? (r + (ray.dy > 0) - ray.y) * inv_dy : inf;
        if (tc < tr) {
          t = tc;
          c += ray.dx > 0 ? 1 : -1;
        } else {
          t = tr;
          r += ray.dy > 0 ? 1 : -1;
        }
        if (t > limit) return kNoHit;
      }
      if (!g.inside(r, c)) return kNoHit;
    }
  }

 private:
  static constexpr double kSqrt2 = 1.4142135623730951;
  std::vector<std::uint8_t> jump_;  ///< safe jump in whole cells; 0 near or in an obstacle
};

}  // namespace rangelib
