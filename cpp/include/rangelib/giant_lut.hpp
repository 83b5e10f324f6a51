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
  static constexpr bool kUsesDirection = false;  ///< start and heading suffice (method.hpp)
  static constexpr bool kOneStep = true;         ///< a query is one lookup (method.hpp)
  static constexpr std::uint16_t kBeyond = 0xffff;
  static constexpr std::size_t kDefaultMaxBytes = std::size_t(4) << 30;
  /// The CDDT paper's setting: the table grows with the bins (297 MiB on the basement map at
  /// 108).
  static constexpr int kDefaultThetaBins = 108;

  /// Throws std::invalid_argument, before allocating, when building needs more than max_bytes.
  GiantLUT(std::shared_ptr<const OccupancyGrid> grid, double max_range,
           int theta_bins = kDefaultThetaBins, std::size_t max_bytes = kDefaultMaxBytes);

  /// Bytes the build needs for `grid` at `theta_bins`: the table plus the sweep's scratch
  /// (std::invalid_argument for a bin count below 1).
  static std::size_t build_bytes(const OccupancyGrid& grid, int theta_bins = kDefaultThetaBins);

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

  /// A start point: its cell's entries (a fan reads adjacent bins of one cell).
  struct Fan {
    const std::uint16_t* bins;  ///< the cell's entries, one per heading bin
    double ox, oy;              ///< the start point's offset from the cell's centre
  };

  /// A query in one step after begin, which prefetches the table entry, so that the batch
  /// interleaves rays (method.hpp, has_steps) and their cache misses overlap.
  struct State {
    const std::uint16_t* entry;
    double ahead;  ///< the query's offset from its cell's centre along the bin's heading
  };

  State begin(const Ray& ray, double /*limit*/) const {
    const Fan f = cell(ray.x, ray.y);
    const int k = bins_.nearest(ray.theta);
    return {f.bins + k, ahead(f, heading_[k])};
  }

  static void prefetch(const State& st) { __builtin_prefetch(st.entry); }
  bool step(State& st, double& hit) const {
    hit = decode_unbranched(*st.entry, st.ahead, inv_scale_);
    return true;
  }

  /// The fan path (method.hpp, has_fan). Prefetches the cell's entries, which the beams read.
  Fan fan(double x, double y) const {
    const Fan f = cell(x, y);
    for (int k = 0; k < bins_.count(); k += kPerLine) __builtin_prefetch(f.bins + k);
    __builtin_prefetch(f.bins + bins_.count() - 1);
    return f;
  }
  template <class Hit>
  void cast_fan(const Fan& f, double a, const double* angle, std::size_t k, Hit&& hit) const {
    const Heading* heading = heading_.data();  // locals: stores through `hit` cannot change them
    const double inv_scale = inv_scale_;
    constexpr std::size_t kChunk = 64;  // beams whose bins are computed together
    int bin[kChunk];
    for (std::size_t j0 = 0; j0 < k; j0 += kChunk) {
      const std::size_t m = std::min(kChunk, k - j0);
      bins_.nearest_many(a, angle + j0, m, bin);
      for (std::size_t j = 0; j < m; ++j) {
        const int b = bin[j];
        hit(j0 + j, decode(f.bins[b], ahead(f, heading[b]), inv_scale));
      }
    }
  }

  double cast(const Ray& ray, double limit) const { return cast_by_steps(*this, ray, limit); }

 private:
  struct Heading {
    double cos, sin;
  };
  static constexpr int kPerLine = 64 / sizeof(std::uint16_t);  ///< entries per cache line

  /// The entries of the cell of a point of the closed grid rectangle (OccupancyGrid::cell_of).
  Fan cell(double x, double y) const {
    const auto [r, c] = grid().cell_of(x, y);
    const std::size_t first = (std::size_t(r) * grid().width() + c) * bins_.count();
    return {table_.data() + first, x - c - 0.5, y - r - 0.5};
  }
  /// The offset of the start point from its cell's centre along heading h.
  static double ahead(const Fan& f, const Heading& h) { return f.ox * h.cos + f.oy * h.sin; }
  /// The range in cells from an entry, with inv_scale = 1 / scale(). Along a fan neighbouring
  /// beams mostly agree, and branching on the two special values measured 8% faster than
  /// decode_unbranched.
  static double decode(std::uint16_t v, double ahead, double inv_scale) {
    return v == 0 ? 0.0 : v == kBeyond ? kNoHit : std::max(0.0, v * inv_scale - ahead);
  }
  /// decode without a branch, for random queries: ~40% of them are beyond range, and a branch
  /// mispredicted on a loaded entry also throws away the prefetches issued after it (20% faster).
  static double decode_unbranched(std::uint16_t v, double ahead, double inv_scale) {
    const double range[2] = {std::max(0.0, v * inv_scale - ahead) * (v != 0), kNoHit};
    return range[v == kBeyond];
  }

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
