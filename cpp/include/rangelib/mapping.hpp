// Occupancy-grid mapping with known poses: scans integrated into a log-odds grid
// (Probabilistic Robotics, section 9.2, Tables 9.1 and 9.2).
#pragma once

#include "rangelib/grid.hpp"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace rangelib {

/// The inverse range sensor model and the log-odds bounds. The defaults are OctoMap's
/// (hit 0.7, miss 0.4, clamped to [0.12, 0.97]), which ROS users know.
struct MappingParams {
  double l_occ = 0.8472978603872037;   ///< log-odds of a cell at or just past a reading (p 0.7)
  double l_free = -0.4054651081081643;  ///< log-odds of a cell before a reading (p 0.4)
  double l_0 = 0.0;                     ///< prior log-odds, the value of an unseen cell
  double l_min = -2.0, l_max = 3.5;     ///< every cell is clamped to [l_min, l_max]
  double alpha = 0.0;        ///< metres past a reading also marked occupied (0: the hit cell only)
  double clear_range = 0.0;  ///< metres a beam that hits nothing clears (0: none)
};

/// Throws std::invalid_argument unless the parameters are finite, l_min <= l_0 <= l_max,
/// l_occ > l_0 > l_free, alpha >= 0 and clear_range >= 0.
void check_mapping_params(const MappingParams& p);

/// A float32 log-odds occupancy grid in the frame of an OccupancyGrid (same cells, resolution,
/// origin) and the batched integration of scans into it.
///
/// The inverse sensor model of a beam with reading z (Table 9.2, its beam found by walking the
/// cells the beam crosses, walk_beam): a cell the beam leaves at a distance <= z is free; the cell
/// holding the reading and every cell the beam enters before z + alpha are occupied; a beam that
/// hits nothing (z >= max_range, or +inf) frees the cells it leaves within clear_range and marks
/// none occupied. A scan updates each cell at most once (Table 9.1): by l_occ - l_0 if any of its
/// beams marks it occupied, else by l_free - l_0 if any marks it free. A call adds the updates of
/// all its scans and then clamps, so one call over a whole log gives the book's sum of evidence;
/// scan-by-scan calls clamp after each scan, as OctoMap does.
class LogOddsGrid {
 public:
  /// A grid of height x width cells of `resolution` metres, lower-left corner at `origin`,
  /// every cell l_0. Throws std::invalid_argument on an empty grid or bad parameters.
  LogOddsGrid(int height, int width, double resolution, Pose2 origin, MappingParams params);

  int height() const { return frame_.height(); }
  int width() const { return frame_.width(); }
  double resolution() const { return frame_.resolution(); }
  const Pose2& origin() const { return frame_.origin(); }
  const MappingParams& params() const { return params_; }
  /// Row-major log-odds, height * width.
  float* data() { return values_.data(); }
  const float* data() const { return values_.data(); }

  /// Integrates `scans` scans of `beams` beams.
  ///
  /// `poses` holds scans x 3 sensor poses (x, y, theta) in the world frame (metres, radians);
  /// `angles` the beams' angles relative to the sensor heading (radians, shared by every scan);
  /// `ranges` scans x beams readings (metres): NaN or negative = no reading, >= max_range = hit
  /// nothing. A scan with a non-finite pose is skipped. Threads (0 = all cores) each take a block
  /// of scans into their own counts, merged at the end: the result does not depend on them.
  void integrate(const double* poses, std::size_t scans, const double* angles, std::size_t beams,
                 const double* ranges, double max_range, int threads);

 private:
  /// One block of scans' per-cell counts, over a window of the grid.
  struct Counts {
    int r0 = 0, c0 = 0, rows = 0, cols = 0;  // the window, cells
    std::vector<std::int32_t> occupied, free;
    std::vector<std::uint32_t> mark;  // the last scan that marked a cell, see count_scan
    std::vector<std::uint32_t> pending_free;
  };

  /// The window of cells the scans [first, last) can reach.
  void window_of(Counts& counts, const double* poses, std::size_t first, std::size_t last,
                 const double* angles, std::size_t beams, const double* ranges,
                 double max_range) const;
  /// Adds scan `s` (its local number `n` in the block) to the counts.
  void count_scan(Counts& counts, std::uint32_t n, const double* pose, const double* angles,
                  std::size_t beams, const double* ranges, double max_range) const;

  OccupancyGrid frame_;  // the frame only: cells, resolution, origin, world_to_grid
  MappingParams params_;
  std::vector<float> values_;
  std::vector<Counts> blocks_;  // kept between calls
};

}  // namespace rangelib
