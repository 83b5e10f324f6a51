// The Compressed Directional Distance Transform (CDDT) and its pruned form (PCDDT).
#pragma once

#include "rangelib/angle_bins.hpp"
#include "rangelib/change_gate.hpp"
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
/// lateral lines (parallel to the heading, kLinesPerCell per cell of width); each line stores
/// the obstacle intervals it crosses, as a sorted array of entry/exit distances along the
/// heading, with touching intervals merged (that is the compression). A query goes to the
/// nearest heading bin and the nearest line and is one binary search there. Heading theta + pi
/// reads the same lines backwards, so an even `theta_bins` stores theta_bins / 2 directions.
/// A query point in an occupied cell gives 0 from the grid itself; the angle and line
/// discretization are the only approximations.
class CDDT : public Method {
 public:
  static constexpr bool kUsesDirection = false;  ///< start and heading suffice (method.hpp)
  /// Lateral lines per cell of width: half-cell lines measured 2 points more rays within a cell
  /// of exact than one line per cell at 1440 bins (BENCHMARKS.md).
  static constexpr int kLinesPerCell = 2;
  /// The accurate operating point: >= 95% of rays within a cell of exact on the basement map
  /// (BENCHMARKS.md); 108 is the CDDT paper's (and range_libc's) setting.
  static constexpr int kDefaultThetaBins = 1440;
  static constexpr std::size_t kDefaultMaxBytes = std::size_t(4) << 30;

  /// Builds the structure, and prunes it with every unoccupied cell free if `prune_now`.
  /// Throws std::invalid_argument, before building, when build_bytes exceeds max_bytes.
  CDDT(std::shared_ptr<const OccupancyGrid> grid, double max_range,
       int theta_bins = kDefaultThetaBins, bool prune_now = false,
       std::size_t max_bytes = kDefaultMaxBytes);

  /// The least memory a build for `grid` at `theta_bins` takes: its line table and directions
  /// (the intervals come on top, as many as the obstacles' boundary makes).
  static std::size_t build_bytes(const OccupancyGrid& grid, int theta_bins);

  /// Loads a structure saved by `save` for `grid`; throws std::invalid_argument, naming the
  /// file, when it was built for another grid (shape, resolution, origin or cells), is not a
  /// CDDT file or is corrupt, or would need more than max_bytes.
  static CDDT load(const std::string& path, std::shared_ptr<const OccupancyGrid> grid,
                   std::size_t max_bytes = kDefaultMaxBytes);
  void save(const std::string& path) const;

  /// Removes the intervals that no query starting in a `free` cell answers with (PCDDT); the
  /// answers to those queries stay identical. `free` holds height * width bytes (nonzero = a
  /// query may start there); empty means every unoccupied cell.
  /// Safe while other threads query: the pruned arrays are built aside and swapped in between
  /// calls (change_gate.hpp).
  void prune(const std::vector<std::uint8_t>& free = {});
  bool pruned() const {
    const ChangeGate::Reading guard(*gate_);
    return pruned_;
  }
  int theta_bins() const { return bins_.count(); }
  /// Obstacle intervals stored, over all directions and lines.
  std::size_t intervals() const {
    const ChangeGate::Reading guard(*gate_);
    return (coords_.size() - 2) / 2;
  }
  /// Held by every query for its length (method.hpp, guarded): prune waits for it.
  ChangeGate::Reading reading() const { return ChangeGate::Reading(*gate_); }
  /// Bytes of the structure (not counting the grid it shares).
  std::size_t memory_bytes() const;

  /// Distance along a line in units of 1 / scale_ cells from the direction's s_lo: 16 bits
  /// halve the memory of floats (the basement map's 1700-cell diagonal gets 1/38-cell steps).
  using Coord = std::uint16_t;

  /// A query in two steps, so that the batch interleaves rays (method.hpp, has_steps): begin
  /// finds the line and prefetches its entry in the line table, the first step reads it and
  /// prefetches the line's coordinates, the second searches them.
  struct State {
    const Coord* first;  ///< the line's coordinates, once read
    std::uint32_t line, n;
    double s, s_lo;  ///< distance along the line, and its coordinate origin
    int bound;       ///< coordinates below it are behind the query (see finish)
    bool reverse, inside;
  };

  /// A start point, with the occupancy of its cell.
  struct Fan {
    double x, y;
    bool inside;  ///< in an occupied cell: every range is 0
  };
  Fan fan(double x, double y) const {
    const OccupancyGrid::Cell cell = grid().cell_of(x, y);
    return {x, y, occupied_.occupied(cell.r, cell.c)};
  }

  State begin(const Ray& ray, double /*limit*/) const {
    return start(fan(ray.x, ray.y), bins_.nearest(ray.theta));
  }

  bool step(State& st, double& hit) const {
    if (!st.first) {
      st.first = coords_.data() + line_start_[st.line];
      st.n = line_start_[st.line + 1] - line_start_[st.line];
      __builtin_prefetch(st.first + st.n / 2);
      return false;
    }
    hit = finish(st);
    return true;
  }

  double cast(const Ray& ray, double limit) const { return cast_by_steps(*this, ray, limit); }

  /// The fan path (method.hpp, has_fan): the beams a chunk at a time, each step for the whole
  /// chunk before the next, so that their cache misses overlap; a beam in the same heading bin
  /// as the one before it has its answer.
  template <class Hit>
  void cast_fan(const Fan& f, double a, const double* angle, std::size_t k, Hit&& hit) const {
    if (f.inside) {
      for (std::size_t j = 0; j < k; ++j) hit(j, 0.0);
      return;
    }
    constexpr std::size_t kChunk = 32;  // beams whose loads are in flight together
    State state[kChunk];
    std::size_t answer[kChunk];  // beam b + i takes the answer of state[answer[i]]
    double range[kChunk];
    int bin[kChunk];
    for (std::size_t b = 0; b < k; b += kChunk) {
      const std::size_t n = std::min(kChunk, k - b);
      bins_.nearest_many(a, angle + b, n, bin);
      std::size_t queries = 0;
      int last = -1;
      for (std::size_t i = 0; i < n; ++i) {
        if (bin[i] != last) state[queries++] = start(f, bin[i]);
        last = bin[i];
        answer[i] = queries - 1;
      }
      for (std::size_t q = 0; q < queries; ++q) step(state[q], range[q]);  // reads the line table
      for (std::size_t q = 0; q < queries; ++q) step(state[q], range[q]);  // searches the line
      for (std::size_t i = 0; i < n; ++i) hit(b + i, range[answer[i]]);
    }
  }

 private:
  /// One stored direction: heading (cos, sin), the lateral coordinate y cos - x sin of the grid's
  /// lowest corner, the origin s_lo of its coordinates along the heading, and its lines
  /// first_line .. first_line + lines - 1.
  struct Direction {
    double cos, sin, lateral_min, s_lo;
    std::uint32_t first_line;
    int lines;
  };

  /// begin's query from start point f at heading bin k.
  State start(const Fan& f, int k) const {
    const int directions = int(dirs_.size());
    const bool reverse = k >= directions;
    const Direction& d = dirs_[std::size_t(reverse ? k - directions : k)];
    const int j = int((f.y * d.cos - f.x * d.sin - d.lateral_min) * kLinesPerCell);
    const std::uint32_t line = d.first_line + std::uint32_t(std::clamp(j, 0, d.lines - 1));
    __builtin_prefetch(line_start_.data() + line);
    const double s = f.x * d.cos + f.y * d.sin;
    const double u = (s - d.s_lo) * scale_;  // s in coordinate units
    // Forward, the hit is the first coordinate >= u; backward, the last <= u: both follow
    // from the count of coordinates below an integer bound.
    const int bound = int(std::clamp(reverse ? std::floor(u) + 1 : std::ceil(u), 0.0, 65536.0));
    return {nullptr, line, 0, s, d.s_lo, bound, reverse, f.inside};
  }

  CDDT(std::shared_ptr<const OccupancyGrid> grid, double max_range, int theta_bins, bool pruned,
       std::vector<std::uint32_t> line_start, std::vector<Coord> coords);
  /// The directions, from the grid and the bin count alone (so files need not store them).
  void lay_out_directions();
  /// Builds the lines, the directions in parallel on all cores (the result does not depend
  /// on the thread count).
  void build();

  /// The range from the line's coordinates, branch-free after their loads but for the length
  /// of the search (selects), so that a mispredicted branch waiting on a cache miss does not
  /// throw away the work already started on other rays. (A search as long as the longest
  /// line's, the same for every line, measured 10% slower on fans: most lines are short.)
  /// Entries and exits alternate in one sorted array, so an odd count below the query means
  /// it is inside an obstacle interval.
  double finish(const State& st) const {
    const std::size_t i = count_below(st.first, st.n, st.bound);
    const bool none = st.reverse ? i == 0 : i == st.n;
    const Coord at = st.first[std::ptrdiff_t(i) - st.reverse];  // a sentinel when none
    const double ahead = (at * inv_scale_ + st.s_lo - st.s) * (st.reverse ? -1.0 : 1.0);
    const double hit = (i & 1) ? 0.0 : std::max(0.0, ahead);
    return st.inside ? 0.0 : none ? kNoHit : hit;
  }

  /// Coordinates below `bound` among a[0 .. n): a binary search of 1 + floor(log2 n) steps, each
  /// a select. a[-1] must be readable (coords_ starts with a sentinel).
  static std::size_t count_below(const Coord* a, std::size_t n, int bound) {
    std::size_t pos = 0;
    for (std::size_t step = n ? std::size_t(1) << (63 - __builtin_clzll(n)) : 0; step > 0; step >>= 1) {
      const std::size_t next = pos + step;
      const bool below = a[std::ptrdiff_t(std::min(next, n)) - 1] < bound;
      pos = next <= n && below ? next : pos;
    }
    return pos;
  }

  AngleBins bins_;
  OccupancyBits occupied_;
  bool pruned_ = false;
  double scale_ = 1.0, inv_scale_ = 1.0;   ///< coordinate units per cell, and cells per unit
  std::vector<Direction> dirs_;
  /// coords_ offset of each line, plus the end; in huge pages too (10 MB at 1440 bins on the
  /// basement map: with 4 KiB pages nearly every fan beam missed the TLB on it, 25% of a fan).
  std::vector<std::uint32_t, HugePageAllocator<std::uint32_t>> line_start_;
  /// A sentinel, then per line: entry, exit, entry, ... ascending, then a sentinel.
  std::vector<Coord, HugePageAllocator<Coord>> coords_;
  /// Orders prune against the queries (held by pointer: a CDDT is moved out of its builders).
  std::unique_ptr<ChangeGate> gate_ = std::make_unique<ChangeGate>();
};

}  // namespace rangelib
