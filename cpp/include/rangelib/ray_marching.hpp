// Ray marching on the Euclidean distance transform, with exact cell steps near obstacles.
#pragma once

#include "rangelib/corner.hpp"
#include "rangelib/edt.hpp"
#include "rangelib/method.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

namespace rangelib {

/// Sphere tracing on a distance transform (RM in the CDDT paper). A cell whose centre is d cells
/// from the nearest occupied cell centre is at least d - sqrt(2) from any point of an occupied
/// cell, so far from obstacles the ray jumps by that much, never past one. Within a few cells
/// of an obstacle it walks cell boundaries exactly (as Bresenham does) instead of taking ever
/// smaller steps, so the range is exact, not within an epsilon: the speed of marching in open
/// space, the answer of a traversal at the wall.
///
/// One byte per cell says all a step needs: the safe jump in half cells, rounded down and
/// saturated at 254 (127 cells), 0 in a free cell near an obstacle, or kOccupied. The march is
/// written as resumable steps; with AVX2 the batched calls march eight rays at once in vector
/// lanes instead (ray_marching_avx2.hpp), with the same arithmetic, so the same answers.
class RayMarching : public Method {
 public:
  RayMarching(std::shared_ptr<const OccupancyGrid> grid, double max_range)
      : Method(std::move(grid), max_range) {
    if (std::size_t(this->grid().height()) * this->grid().width() > std::size_t(INT32_MAX))
      throw std::invalid_argument("RayMarching takes grids of fewer than 2^31 cells");
    const std::vector<float> distance = distance_transform(this->grid());
    const std::vector<std::uint8_t>& cells = this->grid().cells();
    code_.resize(distance.size());
    for (std::size_t i = 0; i < distance.size(); ++i) {
      const double jump = std::floor((double(distance[i]) - kSqrt2) * kPerCell);
      code_[i] = cells[i] ? kOccupied : std::uint8_t(std::clamp(jump, 0.0, kOccupied - 1.0));
    }
  }

  std::size_t memory_bytes() const { return code_.size(); }

  /// The code of an occupied cell; codes 1 .. kOccupied - 1 are jumps of code / kPerCell cells.
  static constexpr int kOccupied = 255;
  /// Jump units per cell: rounding the jump down to half cells instead of whole ones measured
  /// 14% faster (fewer, longer jumps), and saturating at 127 cells costs little indoors.
  static constexpr double kPerCell = 2.0;
  /// The point t cells along a ray from p in direction d, as both marches compute it (fused, so
  /// that the scalar steps and the vector lanes land in the same cells).
  static double along(double p, double t, double d) {
#ifdef __FMA__
    return std::fma(t, d, p);
#else
    return p + t * d;
#endif
  }

  /// A ray part-way through its march.
  struct State {
    Ray ray;
    double inv_dx, inv_dy;  ///< 1 / direction, infinite along an axis the ray does not move on
    double t, limit;        ///< cells marched so far, and how far to go
    int c, r;               ///< the cell the ray is in
    int sc, sr;             ///< the column and row steps along the ray: +1 or -1
    int ec, er;             ///< the edge of a cell the ray leaves by: far (1), near (0), none (2)
  };

  State begin(const Ray& given, double limit) const {
    constexpr double inf = std::numeric_limits<double>::infinity();
    const OccupancyGrid& g = grid();
    // A ray from the grid's far edge (x = width, or y = height) that does not move out across
    // it runs in the last column's (row's) closed cells, as cell_of says, not off the grid:
    // moved in by the least amount so that its cells after a jump, floor(x), say so too (else
    // a ray along the edge, or leaving it at a slant of 1e-16, was cut off at its first jump).
    // (The rare test first: a branch on the direction's sign is a coin toss.)
    Ray ray = given;
    if (ray.x == g.width() && ray.dx <= 0) ray.x = inner_width_;
    if (ray.y == g.height() && ray.dy <= 0) ray.y = inner_height_;
    const OccupancyGrid::Cell cell = g.cell_of(ray.x, ray.y);
    // Along an axis the ray does not move on, an edge a cell beyond: its time is +inf (the
    // edge it stands on would be 0 * inf, NaN). An axis whose 1 / d overflows counts as one
    // the ray does not move on, as for Bresenham and the clipping (geometry.hpp).
    const double ix = 1.0 / ray.dx, iy = 1.0 / ray.dy;
    const bool still_x = !std::isfinite(ix), still_y = !std::isfinite(iy);
    return {ray,
            still_x ? inf : ix,
            still_y ? inf : iy,
            0.0,
            limit,
            cell.c,
            cell.r,
            2 * (ray.dx > 0) - 1,  // as arithmetic on the comparisons: headings are random, and
            2 * (ray.dy > 0) - 1,  // branches on their signs measured 8% slower on random rays
            still_x ? 2 : int(ray.dx > 0),
            still_y ? 2 : int(ray.dy > 0)};
  }

  /// One jump or one cell step; true when the march is over, with `hit` set as for `cast`.
  bool step(State& s, double& hit) const {
    const OccupancyGrid& g = grid();
    const int code = code_at(s.r, s.c);
    if (unsigned(code - 1) < unsigned(kOccupied - 1)) {  // a jump
      s.t += code * (1.0 / kPerCell);
      s.c = int(std::floor(along(s.ray.x, s.t, s.ray.dx)));
      s.r = int(std::floor(along(s.ray.y, s.t, s.ray.dy)));
    } else {
      if (code == kOccupied) {
        hit = s.t;
        return true;
      }
      // Leave the current cell through the nearer of its column and row edges, without a branch
      // (which way is a coin toss: the selects measured 2.5% faster than the branch). Never
      // back in time: a jump that lands within rounding of a cell edge can put the ray in the
      // cell beside the exact one, which it then leaves at once; had t gone back to the edge,
      // a ray along that edge would jump back across it forever.
      const double tc = (s.c + s.ec - s.ray.x) * s.inv_dx;
      const double tr = (s.r + s.er - s.ray.y) * s.inv_dy;
      const bool column = tc < tr;
      const double leave = column ? tc : tr;
      s.t = leave > s.t ? leave : s.t;
      if (__builtin_expect(through_corner(tc, tr), 0)) {
        step_through_corner(s.r, s.c, s.sr, s.sc, [&](int r, int c) { return blocked(r, c); });
      } else {
        s.c += column ? s.sc : 0;
        s.r += column ? 0 : s.sr;
      }
    }
    if (s.t > s.limit || !g.inside(s.r, s.c)) {
      hit = kNoHit;
      return true;
    }
    return false;
  }

  double cast(const Ray& ray, double limit) const { return cast_by_steps(*this, ray, limit); }

#if defined(__AVX2__) && defined(__FMA__)
  /// Batched calls march their rays in vector lanes (see `marches` in method.hpp).
  static constexpr bool kMarches = true;
  template <class Next, class Finish>
  void march(Next&& next, Finish&& finish) const;
#endif

 private:
  static constexpr double kSqrt2 = 1.4142135623730951;
  /// The code of cell (r, c) of the grid.
  int code_at(int r, int c) const { return code_[std::size_t(r) * grid().width() + c]; }
  /// Whether (r, c) is an occupied cell of the grid (the corner rule's test, corner.hpp).
  bool blocked(int r, int c) const { return grid().inside(r, c) && code_at(r, c) == kOccupied; }
  /// The largest doubles below the grid's width and height (see begin).
  double inner_width_ = std::nextafter(double(grid().width()), 0.0);
  double inner_height_ = std::nextafter(double(grid().height()), 0.0);
  std::vector<std::uint8_t> code_;  ///< per cell: kOccupied, or the safe jump in 1 / kPerCell cells
};

}  // namespace rangelib

#if defined(__AVX2__) && defined(__FMA__)
#include "rangelib/ray_marching_avx2.hpp"
#endif
