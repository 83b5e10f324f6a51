// The likelihood field sensor model (Probabilistic Robotics 6.4; ROS AMCL's `likelihood_field`):
// the distance from each cell to the obstacles' surface, stored once, and the fused kernel that
// weighs particles against a scan through it.
#pragma once

#include "rangelib/grid.hpp"
#include "rangelib/huge_page_allocator.hpp"
#include "rangelib/likelihood_field_kernel.hpp"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace rangelib {

/// Parameters of one likelihood-field evaluation (metres and radians).
struct LikelihoodFieldParams {
  double sigma_hit;  ///< std of the hit Gaussian, metres (> 0)
  double z_hit;      ///< weight of the hit Gaussian (>= 0)
  double z_rand;     ///< weight of the uniform random-reading density (>= 0)
  double range_max;  ///< sensor maximum range, metres (> 0): readings at or beyond it are skipped
  Pose2 laser_pose;  ///< laser pose in the robot frame
  double squash = 1.0;  ///< exponent of each particle's likelihood (> 0)
  bool log = true;      ///< return squash * log L instead of L ** squash
};

/// Throws std::invalid_argument with a clear message unless `p` is usable.
void check_params(const LikelihoodFieldParams& p);

/// AMCL's beam skipping (`likelihood_field_prob`: `beam_skip_distance`, `beam_skip_threshold`,
/// `beam_skip_error_threshold`).
struct BeamSkipParams {
  double distance = 0.5;  ///< metres (>= 0): an endpoint closer to an obstacle explains its beam
  double threshold = 0.3;  ///< in [0, 1]: a beam is kept when more poses than this share explain it
  double error_threshold = 0.9;  ///< in [0, 1]: at this share of beams skipped or more, none is
};

/// Throws std::invalid_argument with a clear message unless `p` is usable.
void check_params(const BeamSkipParams& p);

/// What beam skipping did with one scan.
struct BeamSkipResult {
  std::size_t used = 0;     ///< beams with a usable range (in [0, range_max))
  std::size_t skipped = 0;  ///< of those, left out of the weights
  bool fallback = false;    ///< some would have been skipped, too many: all were kept
};

/// The distance field of an occupancy grid and the likelihood field model over it.
///
/// Each cell holds its distance d from its centre to the surface of the occupied cells (the
/// boundary between occupied and free cells; surface_distance_transform of edt.hpp, exact): for
/// a free cell to the nearest occupied cell's square, for an occupied cell to the nearest free
/// cell's square, the world outside the grid free. ROS AMCL and Beluga measure from a cell's
/// centre to the nearest occupied cell's centre instead, 0 in every occupied cell and 1 cell in
/// the free cell beside a wall: a beam that ends on a wall's face (the map's surface) scores
/// best when it ends inside the wall cell, so the best pose is off the truth by up to a cell
/// wherever walls face one way more than the other. The surface distance is symmetric about the
/// face (half a cell on either side), and, measured from inside too, leaves an endpoint deep in
/// a solid block as far from a surface as it is deep, not a perfect hit. Stored as uint16: the
/// rank of 4 d^2 (an integer) among the values up to `max_dist` that occur, `cap()` for any
/// beyond it (2 bytes per cell, exact, independent of the model's parameters; the distance of
/// each rank is kept beside the field). max_dist is at most kMaxCells cells.
///
/// The weights come from a second field of 2 bytes per cell made from it for the model's
/// parameters (kept for the last ones: a filter weighs every scan with the same): each cell's
/// log p quantized to 16 bits, so that a beam costs one lookup and an integer add, where a
/// distance and then a table of log p cost two dependent lookups and took twice as long. The
/// levels are kLevels evenly spaced values from log p at max_dist (the smallest) to log p at
/// distance 0 (the largest), so a beam's log p is off by at most half a step,
/// (log p(0) - log p(max_dist)) / (2 (kLevels - 1)): 5e-5 at sigma_hit 0.1 m, z_hit 0.9,
/// z_rand 0.1, range_max 20 m.
/// p is floored at the smallest normal double (2.2e-308) so that every level is finite (only
/// z_rand = 0 with a small sigma_hit reaches it).
///
/// Endpoints as AMCL treats them: the cell that holds the endpoint is looked up (its centre's
/// distance); an endpoint off the map is at max_dist (the grid's far edges count as off it, as
/// in AMCL); an unknown cell is like any other cell (its distance to the surface), unless an
/// unknown mask was given, which puts the mask's unoccupied cells at max_dist.
///
/// The likelihood of a scan is the book's product over beams, not AMCL's (and Beluga's) sum of
/// p^3 per beam: that sum is a heuristic that is not a likelihood and flattens as beams are
/// added; the product is one, and `squash` tempers it for beams that are not independent.
class LikelihoodField {
 public:
  /// Longest max_dist in cells: the distinct distances up to it, plus one, must fit in uint16.
  static constexpr int kMaxCells = 255;
  /// Levels of a quantized log-likelihood.
  static constexpr int kLevels = 65536;

  /// `unknown`: empty, or height * width bytes, row-major, nonzero for an unknown cell.
  /// Throws std::invalid_argument for max_dist not positive and finite, over kMaxCells cells,
  /// a mask of the wrong size, or a grid too large for 32-bit cell indices.
  LikelihoodField(std::shared_ptr<const OccupancyGrid> grid, double max_dist,
                  const std::vector<std::uint8_t>& unknown = {});

  const OccupancyGrid& grid() const { return *grid_; }
  const std::shared_ptr<const OccupancyGrid>& grid_ptr() const { return grid_; }
  double max_dist() const { return max_dist_; }
  bool unknown_is_far() const { return unknown_is_far_; }
  /// The stored value of a distance beyond max_dist (and of off-map and masked endpoints), the
  /// largest: stored values rank the distances.
  std::uint16_t cap() const { return cap_; }
  /// The distance field's bytes and, once a weight has been asked for, the log-likelihood
  /// field's.
  std::size_t memory_bytes() const;
  /// Index of the stored value of world point (x, y) (finite), the ring's for off-grid points.
  std::size_t index_of(double x, double y) const;

  /// out[i] = distance in metres from the centre of world point (xy[2i], xy[2i+1])'s cell to the
  /// surface (see the class), capped at max_dist; max_dist off the map; NaN for a non-finite
  /// point.
  void distance(const double* xy, std::size_t m, double* out) const;

  /// The likelihood field model (Probabilistic Robotics 6.4, table 6.3) of one scan for each
  /// pose poses[3i .. 3i+3) = (x, y, theta): with each used beam's endpoint, the laser pose
  /// (pose composed with params.laser_pose) moved by (r cos a, r sin a), and d its cell's
  /// distance (above),
  ///   log L = sum_j log(z_hit * N(d_j; 0, sigma_hit) + z_rand / range_max),
  /// N the normalized Gaussian density, each term quantized (see the class). out[i] = squash *
  /// log L (params.log) or exp(squash * log L); 0 (or 1) when no beam is used; NaN for a
  /// non-finite pose, and for every pose when a used beam's angle is not finite. Beams whose
  /// range is not in [0, range_max) (NaN, infinite, negative, max range) are skipped. Threads
  /// over blocks of poses; each pose's levels are added as integers, so results do not depend on
  /// the thread count or on whether the build has AVX2. Throws std::invalid_argument for bad
  /// parameters.
  void eval_sensor_model(const double* poses, std::size_t n, const double* angles,
                         const double* ranges, std::size_t k, const LikelihoodFieldParams& params,
                         double* out, int threads) const;

  /// eval_sensor_model with AMCL's beam skipping (its `likelihood_field_prob`), in two passes
  /// over the poses and no N x K array. Pass 1 counts, per used beam, the poses whose endpoint
  /// explains it: its distance d (as `distance` gives it) has d < min(skip.distance, max_dist), so
  /// that an endpoint at max_dist, off the map or of a non-finite pose explains nothing. A beam is kept
  /// when count / n > skip.threshold, else skipped; but when the skipped beams are at least
  /// skip.error_threshold of the used beams (the poses are probably in the wrong place), every
  /// used beam is kept (AMCL's rule; AMCL also counts its max-range beams among the skipped,
  /// here only used beams count). Pass 2 is eval_sensor_model over the kept beams, in beam
  /// order: the same bits as eval_sensor_model given only those beams. `skipped`: null, or k
  /// bytes set to 1 for a skipped beam, 0 otherwise (unused beams too). The counts are integer
  /// sums, so results do not depend on the thread count or the build's vector path. No beam is
  /// skipped for n = 0 or when a used beam's angle is not finite (every weight NaN then).
  BeamSkipResult eval_sensor_model(const double* poses, std::size_t n, const double* angles,
                                   const double* ranges, std::size_t k,
                                   const LikelihoodFieldParams& params, const BeamSkipParams& skip,
                                   double* out, std::uint8_t* skipped, int threads) const;

  /// log p of each stored value q = 0 .. cap(): p = z_hit * N(d; 0, sigma_hit) +
  /// z_rand / range_max, d the stored value's distance (max_dist at cap()), p floored at the
  /// smallest normal double; exact, before quantization.
  std::vector<double> log_likelihoods(const LikelihoodFieldParams& params) const;

 private:
  class PoseFrame;
  struct LogField;
  struct LogFieldCache;  // the last parameters' field
  FieldLookup lookup() const;
  std::shared_ptr<const LogField> log_field_for(const LikelihoodFieldParams& p) const;
  /// The first stored value whose distance is not below `distance` (at most cap()).
  std::uint16_t first_not_below(double distance) const;
  /// The weights of the endpoints (ex, ey) (cells, laser frame), all finite.
  void weigh(const double* poses, std::size_t n, const std::vector<double>& ex,
             const std::vector<double>& ey, const LikelihoodFieldParams& params, double* out,
             int threads) const;
  /// hits[j] = poses whose endpoint j's stored value is below `below`.
  void count_hits(const double* poses, std::size_t n, const std::vector<double>& ex,
                  const std::vector<double>& ey, const Pose2& laser, std::uint16_t below,
                  std::uint32_t* hits, int threads) const;

  std::shared_ptr<const OccupancyGrid> grid_;
  double max_dist_;
  bool unknown_is_far_;
  std::uint16_t cap_;
  std::vector<double> distances_;  // metres, of each stored value 0 .. cap_
  // hb_ x wb_ values, row-major: the smallest box of grid cells that holds every value below
  // cap() (the cell at grid column col0_, row row0_ first) inside a ring of cap() (see
  // FieldLookup), then one of padding so that a 32-bit gather of the last value stays inside.
  // Cropped to the box, the field of a building in a larger map is smaller and misses the
  // cache less.
  std::vector<std::uint16_t, HugePageAllocator<std::uint16_t>> field_;
  int col0_ = 0, row0_ = 0, wb_ = 2, hb_ = 2;
  std::shared_ptr<LogFieldCache> cache_;
};

}  // namespace rangelib
