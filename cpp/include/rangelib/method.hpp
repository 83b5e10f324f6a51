// What every ray-casting method shares: the grid it answers for and its maximum range.
#pragma once

#include "rangelib/grid.hpp"

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

namespace rangelib {

/// What `cast` returns when the ray meets no occupied cell.
constexpr double kNoHit = std::numeric_limits<double>::infinity();

/// Base of the ray casters. A method `M` derives from it and provides
///   double cast(const Ray& ray, double limit) const;
/// the distance in cells from `ray`'s start, which lies in the closed grid rectangle, to the
/// first point of the ray in an occupied cell, or `kNoHit` when there is none within `limit`
/// cells (or once the ray leaves the grid). Clipping to the grid, units, capping and batching
/// live in batch.hpp, written once for every method.
class Method {
 public:
  Method(std::shared_ptr<const OccupancyGrid> grid, double max_range)
      : grid_(std::move(grid)), max_range_(max_range) {
    if (!grid_) throw std::invalid_argument("grid must not be None");
    if (!(max_range > 0.0) || !std::isfinite(max_range))
      throw std::invalid_argument("max_range must be a positive finite number of metres, got " +
                                  std::to_string(max_range));
    max_cells_ = max_range / grid_->resolution();
  }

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

/// `cast` of a method written as resumable steps (see has_steps in batch.hpp).
template <class M>
double cast_by_steps(const M& m, const Ray& ray, double limit) {
  auto state = m.begin(ray, limit);
  double hit;
  while (!m.step(state, hit)) {
  }
  return hit;
}

}  // namespace rangelib
