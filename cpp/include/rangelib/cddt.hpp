// The Compressed Directional Distance Transform (CDDT) and its pruned form (PCDDT).
#pragma once

#include "rangelib/angle_bins.hpp"
#include "rangelib/huge_page_allocator.hpp"
#include "rangelib/method.hpp"
#include "rangelib/occupancy_bits.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace rangelib {

/// CDDT (Walsh and Karaman, "CDDT: Fast Approximate 2D Ray Casting for Accelerated
/// Localization", arXiv:1705.01167). For each of `theta_bins` headings the grid is cut into
/// lateral lines (parallel to the heading, `kLinesPerCell` per cell of width); each line stores
/// the obstacle intervals it crosses, as a sorted array of entry/exit distances along the
/// heading, with touching intervals merged (that is the compression). A query goes to the
/// nearest heading bin and the nearest line and is one binary search there. Heading theta + pi
/// reads the same lines backwards, so an even `theta_bins` stores theta_bins / 2 directions.
/// A query point in an occupied cell gives 0 from the grid itself; the angle and line
/// discretization are the only approximations.
class CDDT : public Method {
 public:
  CDDT(std::shared_ptr<const OccupancyGrid> grid, double max_range, int theta_bins,
       int lines_per_cell = 1);

  /// Loads a structure saved by `save` for `grid`; throws std::invalid_argument when the file was
  /// built for another grid (shape, resolution, origin or cells) or is not a CDDT file.
  static CDDT load(const std::string& path, std::shared_ptr<const OccupancyGrid> grid);
  void save(const std::string& path) const;

  /// Removes the intervals that no query starting in a `free` cell answers with (PCDDT); the
  /// answers to those queries stay identical. `free` holds height * width bytes (nonzero = a
  /// query may start there); empty means every unoccupied cell.
  void prune(const std::vector<std::uint8_t>& free = {});
  bool pruned() const { return pruned_; }
  int theta_bins() const { return bins_.count(); }
  /// Obstacle intervals stored, over all directions and lines.
  std::size_t intervals() const { return coords_.size() / 2; }
  /// Bytes of the structure (not counting the grid it shares).
  std::size_t memory_bytes() const;

  double cast(const Ray& ray, double limit) const {
    const OccupancyGrid& g = grid();
    const int c = std::clamp(int(std::floor(ray.x)), 0, g.width() - 1);
    const int r = std::clamp(int(std::floor(ray.y)), 0, g.height() - 1);
    if (occupied_.occupied(r, c)) return 0.0;
    const int k = bins_.nearest(ray.theta);
    const int directions = int(dirs_.size());
    const bool reverse = k >= directions;
    const Direction& d = dirs_[std::size_t(reverse ? k - directions : k)];
    const int j = int((ray.y * d.cos - ray.x * d.sin - d.lateral_min) * lines_per_cell_);
    const std::uint32_t line = d.first_line + std::uint32_t(std::clamp(j, 0, d.lines - 1));
    const Coord* first = coords_.data() + line_start_[line];
    const std::size_t n = line_start_[line + 1] - line_start_[line];
    const double s = ray.x * d.cos + ray.y * d.sin;  // distance along the line
    const float u = float((s - d.s_lo) * scale_);    // the same in coordinate units
    // Entries and exits alternate in one sorted array: an odd index is an exit.
    if (!reverse) {
      const std::size_t i = first_not_below(first, n, u);
      if (i == n) return limit;
      return (i & 1) ? 0.0 : std::max(0.0, first[i] * inv_scale_ + d.s_lo - s);
    }
    const std::size_t i = first_above(first, n, u);
    if (i == 0) return limit;
    return (i & 1) ? 0.0 : std::max(0.0, s - first[i - 1] * inv_scale_ - d.s_lo);
  }

 private:
  /// Distance along a line in units of 1 / scale_ cells from the direction's s_lo: 16 bits
  /// halve the memory of floats (the basement map's 1700-cell diagonal gets 1/38-cell steps).
  using Coord = std::uint16_t;

  /// One stored direction: heading (cos, sin), the lateral coordinate y cos - x sin of the grid's
  /// lowest corner, the origin s_lo of its coordinates along the heading, and its lines
  /// first_line .. first_line + lines - 1.
  struct Direction {
    double cos, sin, lateral_min, s_lo;
    std::uint32_t first_line;
    int lines;
  };

  CDDT(std::shared_ptr<const OccupancyGrid> grid, double max_range, int theta_bins,
       int lines_per_cell, bool pruned, std::vector<std::uint32_t> line_start,
       std::vector<Coord> coords);
  /// The directions, from the grid and the bin count alone (so files need not store them).
  void lay_out_directions();
  void build();

  /// Branch-free binary searches over a sorted array of n coordinates: the first index whose
  /// value is >= v (first_not_below) or > v (first_above), n if none.
  static std::size_t first_not_below(const Coord* a, std::size_t n, float v) {
    if (n == 0) return 0;
    const Coord* base = a;
    for (; n > 1; n -= n / 2) base = base[n / 2] < v ? base + n / 2 : base;
    return std::size_t(base - a) + (*base < v);
  }
  static std::size_t first_above(const Coord* a, std::size_t n, float v) {
    if (n == 0) return 0;
    const Coord* base = a;
    for (; n > 1; n -= n / 2) base = base[n / 2] <= v ? base + n / 2 : base;
    return std::size_t(base - a) + (*base <= v);
  }

  AngleBins bins_;
  int lines_per_cell_;
  OccupancyBits occupied_;
  bool pruned_ = false;
  double scale_ = 1.0, inv_scale_ = 1.0;   ///< coordinate units per cell, and cells per unit
  std::vector<Direction> dirs_;
  std::vector<std::uint32_t> line_start_;  ///< coords_ offset of each line, plus the end
  std::vector<Coord, HugePageAllocator<Coord>> coords_;  ///< per line: entry, exit, ... ascending
};

}  // namespace rangelib
