// The giant lookup table (GLT): a range for every cell and heading bin.
#pragma once

#include "rangelib/angle_bins.hpp"
#include "rangelib/huge_page_allocator.hpp"
#include "rangelib/method.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace rangelib {

/// Precomputed ranges (LUT in the CDDT paper): for each cell and each of `theta_bins` headings,
/// the range from the cell's centre, as uint16 in units of 1 / scale() cells, stored cell-major
/// so that a beam fan from one pose reads a few adjacent cache lines. A query from a point off
/// the centre subtracts the offset projected on the heading. 0 marks an occupied cell,
/// kBeyond a range beyond the maximum. Built by sweeping each heading's lateral lines once,
/// backwards, carrying the entry of the next obstacle.
class GiantLUT : public Method {
 public:
  static constexpr bool kUsesDirection = false;  ///< start and heading suffice (batch.hpp)
  static constexpr bool kFanLanes = false;  ///< a fan reads one cell's adjacent bins
  static constexpr std::uint16_t kBeyond = 0xffff;
  static constexpr std::size_t kDefaultMaxBytes = std::size_t(4) << 30;

  /// Throws std::invalid_argument, before allocating, when building needs more than max_bytes.
  GiantLUT(std::shared_ptr<const OccupancyGrid> grid, double max_range, int theta_bins,
           std::size_t max_bytes = kDefaultMaxBytes);

  /// Bytes the build needs for `grid` at `theta_bins`: the table plus the sweep's scratch.
  static std::size_t build_bytes(const OccupancyGrid& grid, int theta_bins);

  static GiantLUT load(const std::string& path, std::shared_ptr<const OccupancyGrid> grid,
                       std::size_t max_bytes = kDefaultMaxBytes);
  void save(const std::string& path) const;

  int theta_bins() const { return bins_.count(); }
  /// Table units per cell.
  double scale() const { return scale_; }
  /// Bytes of the table and its heading table (not counting the grid it shares).
  std::size_t memory_bytes() const {
    return table_.size() * sizeof(std::uint16_t) + heading_.size() * sizeof(Heading);
  }

  /// A query in one step after begin, which prefetches the table entry, so that the batch
  /// interleaves rays (batch.hpp, has_steps) and their cache misses overlap.
  struct State {
    const std::uint16_t* entry;
    double ahead;  ///< the query's offset from its cell's centre along the bin's heading
  };

  State begin(const Ray& ray, double /*limit*/) const {
    const OccupancyGrid& g = grid();
    const int c = std::clamp(int(std::floor(ray.x)), 0, g.width() - 1);
    const int r = std::clamp(int(std::floor(ray.y)), 0, g.height() - 1);
    const int k = bins_.nearest(ray.theta);
    const std::uint16_t* entry = table_.data() + (std::size_t(r) * g.width() + c) * bins_.count() + k;
    __builtin_prefetch(entry);
    const Heading& h = heading_[k];
    return {entry, (ray.x - c - 0.5) * h.cos + (ray.y - r - 0.5) * h.sin};
  }

  bool step(State& st, double& hit) const {
    const std::uint16_t v = *st.entry;
    // Selects, not branches, on the loaded value (see CDDT::finish).
    hit = v == 0 ? 0.0 : v == kBeyond ? kNoHit : std::max(0.0, v * inv_scale_ - st.ahead);
    return true;
  }

  double cast(const Ray& ray, double limit) const { return cast_by_steps(*this, ray, limit); }

 private:
  struct Heading {
    double cos, sin;
  };

  GiantLUT(std::shared_ptr<const OccupancyGrid> grid, double max_range, int theta_bins,
           std::size_t max_bytes, bool build);
  /// Everything but the table, from the grid, range and bin count alone.
  void set_up(std::size_t max_bytes);
  /// Fills plane[cell] with the encoded ranges at heading bin k.
  void sweep(int k, std::uint16_t* plane) const;
  void build();

  AngleBins bins_;
  std::vector<Heading> heading_;
  double scale_ = 1.0, inv_scale_ = 1.0, cap_cells_ = 0.0;
  using Table = std::vector<std::uint16_t, HugePageAllocator<std::uint16_t>>;
  Table table_;  ///< [(r * width + c) * theta_bins + k]
};

}  // namespace rangelib
