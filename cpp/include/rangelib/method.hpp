// What every ray-casting method shares: the grid it answers for, its maximum range, and the
// capabilities through which the batched queries (batch.hpp) pick each method's fastest loop.
#pragma once

#include "rangelib/grid.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

namespace rangelib {

/// What `cast` returns when the ray meets no occupied cell.
constexpr double kNoHit = std::numeric_limits<double>::infinity();

/// A double as a message shows it (std::to_string prints 1e-300 as 0.000000).
inline std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

/// Base of the ray casters. A method `M` derives from it and provides
///   double cast(const Ray& ray, double limit) const;
/// the distance in cells from `ray`'s start, which lies in the closed grid rectangle, to the
/// first point of the ray in an occupied cell, or `kNoHit` when there is none within `limit`
/// cells (or once the ray leaves the grid). Clipping to the grid, units, capping and batching
/// live in batch.hpp, written once for every method; the traits below let a method offer more.
class Method {
 public:
  Method(std::shared_ptr<const OccupancyGrid> grid, double max_range)
      : grid_(std::move(grid)), max_range_(max_range) {
    checked_grid(grid_);
    if (!(max_range > 0.0) || !(max_range <= std::numeric_limits<float>::max()))
      throw std::invalid_argument(
          "max_range must be a positive number of metres that fits a float32, got " +
          number(max_range));
    max_cells_ = max_range / grid_->resolution();
    // Beyond 2^52 cells a double no longer tells one cell from the next.
    if (!(max_cells_ <= kMaxCells))
      throw std::invalid_argument("max_range / resolution = " + number(max_range) + " / " +
                                  number(grid_->resolution()) +
                                  " is too many cells (at most 2^52); use a smaller max_range");
  }

  /// The most cells a maximum range may span.
  static constexpr double kMaxCells = 4503599627370496.0;  // 2^52

  const OccupancyGrid& grid() const { return *grid_; }
  const std::shared_ptr<const OccupancyGrid>& grid_ptr() const { return grid_; }
  /// Maximum range in metres.
  double max_range() const { return max_range_; }
  /// Maximum range in cells.
  double max_cells() const { return max_cells_; }

 private:
  std::shared_ptr<const OccupancyGrid> grid_;
  double max_range_;
  double max_cells_;
};

/// Methods that answer from a ray's start and heading alone, never its direction vector, say
/// `static constexpr bool kUsesDirection = false;` and their rays that start inside the grid
/// skip the sine and cosine (a quarter of a table lookup's time).
template <class M, class = void>
struct uses_direction : std::true_type {};
template <class M>
struct uses_direction<M, std::void_t<decltype(M::kUsesDirection)>>
    : std::bool_constant<M::kUsesDirection> {};

/// Methods written as a resumable walk declare `State`, `State begin(const Ray&, double limit)`
/// and `bool step(State&, double& hit)` (true when done, with `hit` as `cast` would return it).
template <class M, class = void>
struct has_steps : std::false_type {};
template <class M>
struct has_steps<M, std::void_t<typename M::State>> : std::true_type {};

/// Stepped methods whose every query finishes in its first step (one lookup) say
/// `static constexpr bool kOneStep = true;` and declare `void prefetch(const State&) const`,
/// which asks for the memory that step reads: a batch then begins a whole block of queries,
/// prefetches their lookups while it begins the next block, and only then steps them, so many
/// cache and TLB misses overlap the arithmetic instead of a few at a time.
template <class M, class = void>
struct one_step : std::false_type {};
template <class M>
struct one_step<M, std::void_t<decltype(M::kOneStep)>> : std::bool_constant<M::kOneStep> {};

/// Methods that march many rays at once in vector lanes say `static constexpr bool kMarches =
/// true;` and declare
///   template <class Next, class Finish> void march(Next&& next, Finish&& finish) const;
/// which casts the rays that next(Ray& ray, double& limit, double& t0, std::size_t& index) gives
/// until it returns false, taking each as a lane frees up, and calls finish(index, t0, hit).
template <class M, class = void>
struct marches : std::false_type {};
template <class M>
struct marches<M, std::void_t<decltype(M::kMarches)>> : std::bool_constant<M::kMarches> {};

/// Methods whose beams from one start point share work declare `Fan`,
///   Fan fan(double x, double y) const;  // a start point in the closed grid rectangle
///   template <class Hit>
///   void cast_fan(const Fan& f, double a, const double* angle, std::size_t k, Hit&& hit) const;
/// which calls hit(j, cast({x, y, ., ., a + angle[j]}, max_cells())) for j = 0, 1, ..., k - 1
/// (any value when a + angle[j] is not finite: the batch answers NaN). The batch prepares each
/// pose's Fan while the previous pose's beams are cast, so `fan` may prefetch what they read.
template <class M, class = void>
struct has_fan : std::false_type {};
template <class M>
struct has_fan<M, std::void_t<typename M::Fan>> : std::true_type {};

/// Methods whose structure may change after construction (CDDT::prune) declare
///   Guard reading() const;
/// and every public call that reads the structure holds one for its length, so that calls
/// from several threads never see a change half made (change_gate.hpp).
template <class M, class = void>
struct guarded : std::false_type {};
template <class M>
struct guarded<M, std::void_t<decltype(std::declval<const M&>().reading())>> : std::true_type {};

/// What a call of a method that cannot change holds: nothing.
struct Unguarded {};

/// The guard a call on `m` holds (see `guarded`).
template <class M>
auto reading(const M& m) {
  if constexpr (guarded<M>::value)
    return m.reading();
  else
    return Unguarded{};
}

/// `cast` of a method written as resumable steps (has_steps).
template <class M>
double cast_by_steps(const M& m, const Ray& ray, double limit) {
  auto state = m.begin(ray, limit);
  double hit;
  while (!m.step(state, hit)) {
  }
  return hit;
}

}  // namespace rangelib
