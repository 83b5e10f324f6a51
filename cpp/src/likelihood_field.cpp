#include "rangelib/likelihood_field.hpp"

#include "rangelib/edt.hpp"
#include "rangelib/likelihood_field_kernel.hpp"
#include "rangelib/parallel.hpp"
#include "rangelib/sincos.hpp"
#include "rangelib/tile_order.hpp"
#if defined(__AVX2__) && defined(__FMA__)
#include "rangelib/likelihood_field_simd.hpp"
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>

namespace rangelib {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

/// The build's inner loop: the widest vector path it has (grids up to 32765 cells a side: the
/// vector paths form cell indices from 16-bit rows and columns), else the scalar one.
void weigh_block(const FieldLookup& f, const LaserBlock& b, std::size_t count, const double* ex,
                 const double* ey, std::size_t k, std::uint32_t* acc) {
#if defined(__AVX2__) && defined(__FMA__)
  if (f.wb <= kMaxSimdSide && f.hb <= kMaxSimdSide) {
#if defined(__AVX512F__) && defined(__AVX512DQ__)
    weigh_block_avx512(f, b, count, ex, ey, k, acc);
#else
    weigh_block_avx2(f, b, count, ex, ey, k, acc);
#endif
    return;
  }
#endif
  weigh_block_scalar(f, b, count, ex, ey, k, acc);
}

/// Pass 1's inner loop: the vector path where weigh_block has one.
void count_block(const FieldLookup& f, const LaserBlock& b, std::size_t count, const double* ex,
                 const double* ey, std::size_t k, std::uint16_t below, std::uint32_t* hits) {
#if defined(__AVX2__) && defined(__FMA__)
  if (f.wb <= kMaxSimdSide && f.hb <= kMaxSimdSide) {
    count_block_avx2(f, b, count, ex, ey, k, below, hits);
    return;
  }
#endif
  count_block_scalar(f, b, count, ex, ey, k, below, hits);
}

/// log p(d) of the model: p = z_hit * N(d; 0, sigma_hit) + z_rand / range_max, floored at the
/// smallest normal double.
double log_p(const LikelihoodFieldParams& p, double d) {
  const double norm = p.z_hit / (std::sqrt(2.0 * kPi) * p.sigma_hit);
  return std::log(std::max(norm * std::exp(-d * d / (2.0 * p.sigma_hit * p.sigma_hit)) +
                               p.z_rand / p.range_max,
                           std::numeric_limits<double>::min()));
}

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

/// The used beams of a scan as endpoint offsets in cells in the laser frame.
struct ScanEndpoints {
  std::vector<double> ex, ey;
  bool finite = true;  // every used beam's angle is finite
};

ScanEndpoints scan_endpoints(const double* angles, const double* ranges, std::size_t k,
                             double range_max, double resolution) {
  ScanEndpoints scan;
  for (std::size_t j = 0; j < k; ++j) {
    const double r = ranges[j];
    if (!(r >= 0.0 && r < range_max)) continue;  // NaN, +-inf, negative, max range
    scan.finite = scan.finite && std::isfinite(angles[j]);
    scan.ex.push_back(r * std::cos(angles[j]) / resolution);
    scan.ey.push_back(r * std::sin(angles[j]) / resolution);
  }
  return scan;
}

}  // namespace

void check_params(const LikelihoodFieldParams& p) {
  const auto finite_at_least = [](double v, const char* name, bool strict) {
    if (!std::isfinite(v) || (strict ? !(v > 0.0) : !(v >= 0.0)))
      throw std::invalid_argument(std::string(name) + (strict ? " must be positive" :
                                  " must be non-negative") + " and finite, got " + num(v));
  };
  finite_at_least(p.sigma_hit, "sigma_hit", true);
  finite_at_least(p.z_hit, "z_hit", false);
  finite_at_least(p.z_rand, "z_rand", false);
  finite_at_least(p.range_max, "range_max", true);
  finite_at_least(p.squash, "squash", true);
  if (p.z_hit == 0.0 && p.z_rand == 0.0)
    throw std::invalid_argument(
        "z_hit and z_rand must not both be 0 (every likelihood would be 0)");
  if (!std::isfinite(p.laser_pose.x) || !std::isfinite(p.laser_pose.y) ||
      !std::isfinite(p.laser_pose.theta))
    throw std::invalid_argument("laser_pose must be finite, got (" + num(p.laser_pose.x) + ", " +
                                num(p.laser_pose.y) + ", " + num(p.laser_pose.theta) + ")");
}

void check_params(const BeamSkipParams& p) {
  if (!std::isfinite(p.distance) || !(p.distance >= 0.0))
    throw std::invalid_argument("beam_skip_distance must be non-negative and finite, got " +
                                num(p.distance));
  if (!(p.threshold >= 0.0 && p.threshold <= 1.0))
    throw std::invalid_argument("beam_skip_threshold must be in [0, 1], got " + num(p.threshold));
  if (!(p.error_threshold >= 0.0 && p.error_threshold <= 1.0))
    throw std::invalid_argument("beam_skip_error_threshold must be in [0, 1], got " +
                                num(p.error_threshold));
}

/// The log-likelihood field of one set of parameters: log p of cell value q is
/// lo + step * codes[q], and `field` holds codes[q] for each of the distance field's values.
struct LikelihoodField::LogField {
  double lo = 0.0, step = 0.0;
  std::vector<std::uint16_t, HugePageAllocator<std::uint16_t>> field;
};

struct LikelihoodField::LogFieldCache {
  std::mutex mutex;
  double key[4] = {kNaN, kNaN, kNaN, kNaN};  // sigma_hit, z_hit, z_rand, range_max
  std::shared_ptr<const LogField> field;
};

LikelihoodField::LikelihoodField(std::shared_ptr<const OccupancyGrid> grid, double max_dist,
                                 const std::vector<std::uint8_t>& unknown)
    : grid_(std::move(grid)), max_dist_(max_dist), unknown_is_far_(!unknown.empty()),
      cache_(std::make_shared<LogFieldCache>()) {
  if (!grid_) throw std::invalid_argument("grid must not be None");
  const double res = grid_->resolution();
  if (!(max_dist > 0.0) || !std::isfinite(max_dist))
    throw std::invalid_argument("max_dist must be positive and finite, got " + num(max_dist));
  const double cells = max_dist / res;
  if (!(cells <= kMaxCells))
    throw std::invalid_argument("max_dist must be at most " + std::to_string(kMaxCells) +
                                " cells (" + num(kMaxCells * res) + " m at resolution " +
                                num(res) + "), got " + num(max_dist));
  const std::size_t h = grid_->height(), w = grid_->width(), n = h * w;
  if ((h + 2) * (w + 2) + 1 > std::size_t(std::numeric_limits<std::int32_t>::max()))
    throw std::invalid_argument("grid too large for the likelihood field (over 2^31 cells)");
  if (unknown_is_far_ && unknown.size() != n)
    throw std::invalid_argument("unknown must have the grid's " + std::to_string(n) +
                                " cells, got " + std::to_string(unknown.size()));
  // The stored values are the ranks of the squared half-cell distances 4 d^2 (integers) that
  // occur up to max_dist, so that 2 bytes hold them exactly: below 4 * 255^2 there are 15,111
  // sums of two squares of odd numbers or 0, the only values 4 d^2 takes.
  const double beyond = std::floor(4.0 * cells * cells) + 1.0;  // the first 4 d^2 past max_dist
  const std::vector<double> sq = surface_distance_transform(*grid_);
  const std::vector<std::uint8_t>& occupied = grid_->cells();
  std::vector<std::uint32_t> quarter(n);  // 4 d^2, `beyond` for anything past max_dist
  std::vector<char> seen(std::size_t(beyond), 0);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t q = sq[i] < beyond ? std::uint32_t(sq[i]) : std::uint32_t(beyond);  // +inf too
    if (unknown_is_far_ && unknown[i] && !occupied[i]) q = std::uint32_t(beyond);
    quarter[i] = q;
    if (q < beyond) seen[q] = 1;
  }
  std::vector<std::uint16_t> rank(std::size_t(beyond) + 1);
  for (std::size_t q = 0; q < seen.size(); ++q) {
    if (!seen[q]) continue;
    rank[q] = std::uint16_t(distances_.size());
    distances_.push_back(std::min(0.5 * std::sqrt(double(q)) * res, max_dist_));
  }
  cap_ = std::uint16_t(distances_.size());
  rank.back() = cap_;
  distances_.push_back(max_dist_);
  std::vector<std::uint16_t> values(n);
  std::size_t r0 = h, r1 = 0, c0 = w, c1 = 0;  // the rows and columns of values below the cap
  for (std::size_t i = 0; i < n; ++i) {
    values[i] = rank[quarter[i]];
    if (values[i] == cap_) continue;
    r0 = std::min(r0, i / w), r1 = std::max(r1, i / w + 1);
    c0 = std::min(c0, i % w), c1 = std::max(c1, i % w + 1);
  }
  if (r0 >= r1) r0 = r1 = c0 = c1 = 0;  // all at the cap: the ring alone
  // Cells outside the box hold the cap, as the ring does: the ring stands in for them too.
  col0_ = int(c0);
  row0_ = int(r0);
  wb_ = int(c1 - c0) + 2;
  hb_ = int(r1 - r0) + 2;
  field_.assign(std::size_t(wb_) * hb_ + 1, cap_);
  field_.back() = 0;
  for (std::size_t r = r0; r < r1; ++r)
    std::copy(values.begin() + r * w + c0, values.begin() + r * w + c1,
              field_.begin() + (r - r0 + 1) * wb_ + 1);
}

std::size_t LikelihoodField::index_of(double x, double y) const {
  const Eigen::Vector2d p = grid_->world_to_grid({x, y});
  return field_index(lookup(), p.x() + (1.0 - col0_), p.y() + (1.0 - row0_));
}

FieldLookup LikelihoodField::lookup() const { return {field_.data(), wb_, hb_}; }

std::size_t LikelihoodField::memory_bytes() const {
  std::size_t bytes = field_.size() * sizeof(std::uint16_t);
  std::lock_guard<std::mutex> lock(cache_->mutex);
  if (cache_->field) bytes += cache_->field->field.size() * sizeof(std::uint16_t);
  return bytes;
}

std::vector<double> LikelihoodField::log_likelihoods(const LikelihoodFieldParams& p) const {
  check_params(p);
  std::vector<double> table(distances_.size());
  for (std::size_t q = 0; q < table.size(); ++q) table[q] = log_p(p, distances_[q]);
  return table;
}

std::shared_ptr<const LikelihoodField::LogField> LikelihoodField::log_field_for(
    const LikelihoodFieldParams& p) const {
  const double key[4] = {p.sigma_hit, p.z_hit, p.z_rand, p.range_max};
  const auto same = [&] { return std::equal(key, key + 4, cache_->key); };
  {
    std::lock_guard<std::mutex> lock(cache_->mutex);
    if (cache_->field && same()) return cache_->field;
  }
  // Built unlocked (about 1 ms on a 1300 x 1300 grid): other callers need not wait for it.
  const std::vector<double> table = log_likelihoods(p);
  auto made = std::make_shared<LogField>();
  // From log p(max_dist), the last value's, to log p(0), whichever distances the field holds.
  made->lo = table.back();
  made->step = (log_p(p, 0.0) - made->lo) / (kLevels - 1);
  std::vector<std::uint16_t> codes(table.size(), 0);
  if (made->step > 0.0)
    for (std::size_t q = 0; q < table.size(); ++q)
      codes[q] = std::uint16_t(std::min<double>(
          kLevels - 1, std::max(0.0, std::nearbyint((table[q] - made->lo) / made->step))));
  made->field.resize(field_.size());
  for (std::size_t i = 0; i + 1 < field_.size(); ++i) made->field[i] = codes[field_[i]];
  made->field.back() = 0;  // the padding (see field_)
  std::lock_guard<std::mutex> lock(cache_->mutex);
  std::copy(key, key + 4, cache_->key);
  cache_->field = made;
  return made;
}

void LikelihoodField::distance(const double* xy, std::size_t m, double* out) const {
  for (std::size_t i = 0; i < m; ++i) {
    const double x = xy[2 * i], y = xy[2 * i + 1];
    if (!std::isfinite(x) || !std::isfinite(y)) {
      out[i] = kNaN;
      continue;
    }
    out[i] = distances_[field_[index_of(x, y)]];
  }
}

/// Laser poses of blocks of robot poses in the biased grid frame.
class LikelihoodField::PoseFrame {
 public:
  /// `col0`, `row0`: the grid cell that the field's first cell inside the ring holds.
  PoseFrame(const OccupancyGrid& g, const Pose2& laser, int col0, int row0)
      : o_(laser), bias_x_(1.0 - col0), bias_y_(1.0 - row0) {
    // The laser's grid heading is the pose's heading turned by beta: one sine and cosine a pose.
    const double beta = g.world_to_grid_angle(o_.theta);
    cb_ = std::cos(beta);
    sb_ = std::sin(beta);
    // world_to_grid is affine: its coefficients, taken from it once, let a block's poses go
    // through it in vector lanes (called per pose, it cost a fifth of the call: Eigen packs its
    // result's two halves through memory, a store-forwarding stall each time).
    t_ = g.world_to_grid({0.0, 0.0});
    ax_ = g.world_to_grid({1.0, 0.0}) - t_;
    ay_ = g.world_to_grid({0.0, 1.0}) - t_;
  }

  /// The order to weigh poses in: as given (empty) unless they span over 512 x 512 cells (over
  /// half a MiB of levels, a small L2, missed in a random order), then by 32-cell tiles.
  auto order(const double* poses, std::size_t n, int wb, int hb) const {
    return tile_order(n, wb, hb, 32.0, 512.0 * 512.0, [&](auto i, double& x, double& y) {
      const double* p = poses + 3 * i;
      x = (t_.x() + (ax_.x() * p[0] + ay_.x() * p[1])) + bias_x_;
      y = (t_.y() + (ax_.y() * p[0] + ay_.y() * p[1])) + bias_y_;
    });
  }

  /// Fills `block` with poses [b0, b0 + count) (count > 0) of `order` (null: as given), valid[i]
  /// = pose finite; lanes past count and non-finite poses get NaN positions: on the ring.
  void fill(const double* poses, const std::uint32_t* order, std::size_t b0, std::size_t count,
            LaserBlock& block, bool* valid) const {
    alignas(64) double x[LaserBlock::kSize], y[LaserBlock::kSize], heading[LaserBlock::kSize];
    for (std::size_t i = 0; i < LaserBlock::kSize; ++i) {
      const std::size_t at = b0 + std::min(i, count - 1);
      const double* p = poses + 3 * (order ? order[at] : at);
      valid[i] = i < count && std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
      x[i] = valid[i] ? p[0] : kNaN;
      y[i] = valid[i] ? p[1] : kNaN;
      heading[i] = valid[i] ? p[2] : 0.0;
    }
    sincos_many(heading, LaserBlock::kSize, block.c, block.s);
    for (std::size_t i = 0; i < LaserBlock::kSize; ++i) {  // no branches: it vectorizes
      const double c = block.c[i], s = block.s[i];
      const double lx = x[i] + (c * o_.x - s * o_.y), ly = y[i] + (s * o_.x + c * o_.y);
      block.x[i] = (t_.x() + (ax_.x() * lx + ay_.x() * ly)) + bias_x_;  // onto the ring
      block.y[i] = (t_.y() + (ax_.y() * lx + ay_.y() * ly)) + bias_y_;
      block.c[i] = c * cb_ - s * sb_;
      block.s[i] = s * cb_ + c * sb_;
    }
  }

 private:
  Pose2 o_;
  double bias_x_, bias_y_;
  double cb_ = 1.0, sb_ = 0.0;
  Eigen::Vector2d t_, ax_, ay_;
};

void LikelihoodField::weigh(const double* poses, std::size_t n, const std::vector<double>& ex,
                            const std::vector<double>& ey, const LikelihoodFieldParams& params,
                            double* out, int threads) const {
  const std::shared_ptr<const LogField> logs = log_field_for(params);
  const FieldLookup f{logs->field.data(), wb_, hb_};
  const PoseFrame frame(*grid_, params.laser_pose, col0_, row0_);
  const std::size_t k = ex.size();
  const double base = double(k) * logs->lo;
  const std::vector<std::uint32_t> order = frame.order(poses, n, wb_, hb_);
  parallel_for_blocks(n, LaserBlock::kSize, threads, [&](std::size_t b, std::size_t e) {
    LaserBlock block;
    alignas(64) std::uint32_t acc[LaserBlock::kSize];
    std::uint64_t total[LaserBlock::kSize];
    bool valid[LaserBlock::kSize];
    for (std::size_t b0 = b; b0 < e; b0 += LaserBlock::kSize) {
      const std::size_t count = std::min(LaserBlock::kSize, e - b0);
      frame.fill(poses, order.data(), b0, count, block, valid);
      std::fill(total, total + count, std::uint64_t(0));
      for (std::size_t j0 = 0; j0 < k; j0 += kBeamsPerPass) {
        weigh_block(f, block, (count + 15) / 16 * 16, ex.data() + j0, ey.data() + j0,
                    std::min(kBeamsPerPass, k - j0), acc);
        for (std::size_t i = 0; i < count; ++i) total[i] += acc[i];
      }
      for (std::size_t i = 0; i < count; ++i) {
        const double ll = params.squash * (base + logs->step * double(total[i]));
        out[order.empty() ? b0 + i : order[b0 + i]] =
            !valid[i] ? kNaN : params.log ? ll : std::exp(ll);
      }
    }
  });
}

void LikelihoodField::eval_sensor_model(const double* poses, std::size_t n, const double* angles,
                                        const double* ranges, std::size_t k,
                                        const LikelihoodFieldParams& params, double* out,
                                        int threads) const {
  check_params(params);
  const ScanEndpoints scan =
      scan_endpoints(angles, ranges, k, params.range_max, grid_->resolution());
  if (!scan.finite) {
    std::fill(out, out + n, kNaN);
    return;
  }
  weigh(poses, n, scan.ex, scan.ey, params, out, threads);
}

std::uint16_t LikelihoodField::first_not_below(double distance) const {
  // The same distance as `distance` reports, so that its numbers predict the counts exactly.
  // Nothing at max_dist explains a beam, off the map included: min(distance, max_dist).
  const double limit = std::min(distance, max_dist_);
  std::uint16_t q = 0;
  while (q < cap_ && distances_[q] < limit) ++q;
  return q;
}

void LikelihoodField::count_hits(const double* poses, std::size_t n,
                                 const std::vector<double>& ex, const std::vector<double>& ey,
                                 const Pose2& laser, std::uint16_t below, std::uint32_t* hits,
                                 int threads) const {
  const std::size_t k = ex.size();
  const FieldLookup f = lookup();
  const PoseFrame frame(*grid_, laser, col0_, row0_);
  std::mutex merge;
  std::fill(hits, hits + k, 0u);
  const std::vector<std::uint32_t> order = frame.order(poses, n, wb_, hb_);
  parallel_for_blocks(n, LaserBlock::kSize, threads, [&](std::size_t b, std::size_t e) {
    // A chunk's own counters, added in under the lock: integer sums, so the order of the
    // merges does not matter.
    std::vector<std::uint32_t> local(k, 0u);
    LaserBlock block;
    bool valid[LaserBlock::kSize];
    for (std::size_t b0 = b; b0 < e; b0 += LaserBlock::kSize) {
      const std::size_t count = std::min(LaserBlock::kSize, e - b0);
      frame.fill(poses, order.data(), b0, count, block, valid);
      count_block(f, block, (count + 15) / 16 * 16, ex.data(), ey.data(), k, below,
                  local.data());
    }
    std::lock_guard<std::mutex> lock(merge);
    for (std::size_t j = 0; j < k; ++j) hits[j] += local[j];
  });
}

BeamSkipResult LikelihoodField::eval_sensor_model(const double* poses, std::size_t n,
                                                  const double* angles, const double* ranges,
                                                  std::size_t k,
                                                  const LikelihoodFieldParams& params,
                                                  const BeamSkipParams& skip, double* out,
                                                  std::uint8_t* skipped, int threads) const {
  check_params(params);
  check_params(skip);
  if (skipped) std::fill(skipped, skipped + k, std::uint8_t(0));
  const ScanEndpoints scan =
      scan_endpoints(angles, ranges, k, params.range_max, grid_->resolution());
  BeamSkipResult result;
  result.used = scan.ex.size();
  if (!scan.finite) {
    std::fill(out, out + n, kNaN);
    return result;
  }
  if (n == 0) return result;
  std::vector<std::uint32_t> hits(result.used);
  count_hits(poses, n, scan.ex, scan.ey, params.laser_pose, first_not_below(skip.distance),
             hits.data(), threads);
  std::vector<char> keep(result.used);
  std::size_t dropped = 0;
  for (std::size_t j = 0; j < result.used; ++j) {
    keep[j] = hits[j] / double(n) > skip.threshold;  // AMCL's strict comparison
    dropped += !keep[j];
  }
  if (dropped == 0 || double(dropped) >= skip.error_threshold * double(result.used)) {
    result.fallback = dropped > 0;
    weigh(poses, n, scan.ex, scan.ey, params, out, threads);
    return result;
  }
  result.skipped = dropped;
  std::vector<double> ex, ey;
  for (std::size_t j = 0; j < result.used; ++j) {
    if (!keep[j]) continue;
    ex.push_back(scan.ex[j]);
    ey.push_back(scan.ey[j]);
  }
  if (skipped) {  // back from used beams to the scan's indices
    std::size_t used = 0;
    for (std::size_t j = 0; j < k; ++j) {
      if (!(ranges[j] >= 0.0 && ranges[j] < params.range_max)) continue;
      skipped[j] = !keep[used++];
    }
  }
  weigh(poses, n, ex, ey, params, out, threads);
  return result;
}

}  // namespace rangelib
