// Built with -ffp-contract=off (CMakeLists.txt): the numpy reference computes the same cells and
// the same float32 values only if no multiply-add is fused.
#include "rangelib/mapping.hpp"

#include "rangelib/beam_walk.hpp"
#include "rangelib/parallel.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace rangelib {
namespace {

// A sensor this many cells off the grid is skipped: a beam from there could walk for ever.
constexpr double kFarCells = 1e6;

bool finite_pose(const double* pose) {
  return std::isfinite(pose[0]) && std::isfinite(pose[1]) && std::isfinite(pose[2]);
}

}  // namespace

void check_mapping_params(const MappingParams& p) {
  for (double v : {p.l_occ, p.l_free, p.l_0, p.l_min, p.l_max, p.alpha, p.clear_range})
    if (!std::isfinite(v)) throw std::invalid_argument("mapping parameters must be finite");
  if (!(p.l_min <= p.l_0 && p.l_0 <= p.l_max))
    throw std::invalid_argument("mapping needs l_min <= l_0 <= l_max, got l_min=" +
                                std::to_string(p.l_min) + ", l_0=" + std::to_string(p.l_0) +
                                ", l_max=" + std::to_string(p.l_max));
  if (!(p.l_occ > p.l_0 && p.l_0 > p.l_free))
    throw std::invalid_argument("mapping needs l_occ > l_0 > l_free, got l_occ=" +
                                std::to_string(p.l_occ) + ", l_0=" + std::to_string(p.l_0) +
                                ", l_free=" + std::to_string(p.l_free));
  if (p.alpha < 0 || p.clear_range < 0)
    throw std::invalid_argument("mapping needs alpha >= 0 and clear_range >= 0 metres");
}

LogOddsGrid::LogOddsGrid(int height, int width, double resolution, Pose2 origin,
                         MappingParams params)
    : frame_(std::vector<std::uint8_t>(std::size_t(std::max(height, 0)) * std::max(width, 0)),
             height, width, resolution, origin),
      params_(params),
      values_(std::size_t(height) * width, float(params.l_0)) {
  check_mapping_params(params);
}

void LogOddsGrid::window_of(Counts& counts, const double* poses, std::size_t first,
                            std::size_t last, const double* angles, std::size_t beams,
                            const double* ranges, double max_range) const {
  // The bounding box of the beams' segments, from the sensor to the reading plus alpha (or to
  // the clearing distance): every cell a walk visits touches its segment.
  double lo_x = std::numeric_limits<double>::infinity(), lo_y = lo_x, hi_x = -lo_x, hi_y = -lo_x;
  const auto add = [&](double x, double y) {
    lo_x = std::min(lo_x, x), hi_x = std::max(hi_x, x);
    lo_y = std::min(lo_y, y), hi_y = std::max(hi_y, y);
  };
  for (std::size_t s = first; s < last; ++s) {
    const double* pose = poses + 3 * s;
    if (!finite_pose(pose)) continue;
    const Eigen::Vector2d g = frame_.world_to_grid({pose[0], pose[1]});
    add(g.x(), g.y());
    for (std::size_t k = 0; k < beams; ++k) {
      const double z = ranges[s * beams + k];
      if (!(z >= 0)) continue;
      const double reach = (z < max_range ? z + params_.alpha : params_.clear_range) / resolution();
      const double a = frame_.world_to_grid_angle(pose[2] + angles[k]);
      add(g.x() + reach * std::cos(a), g.y() + reach * std::sin(a));
    }
  }
  const auto clip = [](double v, int n) { return int(std::clamp(std::floor(v), 0.0, double(n))); };
  counts.c0 = clip(lo_x - 2, width());
  counts.r0 = clip(lo_y - 2, height());
  counts.cols = lo_x <= hi_x ? std::max(0, clip(hi_x + 3, width()) - counts.c0) : 0;
  counts.rows = lo_y <= hi_y ? std::max(0, clip(hi_y + 3, height()) - counts.r0) : 0;
  const std::size_t cells = std::size_t(counts.rows) * counts.cols;
  counts.occupied.assign(cells, 0);
  counts.free.assign(cells, 0);
  counts.mark.assign(cells, 0);
}

void LogOddsGrid::count_scan(Counts& counts, std::uint32_t n, const double* pose,
                             const double* angles, std::size_t beams, const double* ranges,
                             double max_range) const {
  const Eigen::Vector2d g = frame_.world_to_grid({pose[0], pose[1]});
  const double h = height(), w = width();
  if (!(g.x() > -kFarCells && g.x() < w + kFarCells && g.y() > -kFarCells && g.y() < h + kFarCells))
    return;
  // Stamps of this scan in `mark`: a cell is counted once per scan, occupied before free.
  const std::uint32_t occupied_stamp = 2 * n + 1, free_stamp = 2 * n + 2;
  const double alpha = params_.alpha / resolution();
  counts.pending_free.clear();
  for (std::size_t k = 0; k < beams; ++k) {
    const double z = ranges[k];
    if (!(z >= 0)) continue;  // NaN or negative: no reading
    const bool hit = z < max_range;
    if (!hit && !(params_.clear_range > 0)) continue;
    const double until = (hit ? z : params_.clear_range) / resolution();
    const double occupied_until = until + alpha;
    const double a = frame_.world_to_grid_angle(pose[2] + angles[k]);
    walk_beam(g.x(), g.y(), std::cos(a), std::sin(a), height(), width(), [&](const WalkStep& s) {
      const bool is_free = s.exit <= until;
      if (!is_free && !(hit && (s.enter <= until || s.enter < occupied_until))) return false;
      const std::int64_t r = s.r - counts.r0, c = s.c - counts.c0;
      if (r < 0 || c < 0 || r >= counts.rows || c >= counts.cols) return true;
      const std::size_t i = std::size_t(r) * counts.cols + std::size_t(c);
      if (is_free) {
        counts.pending_free.push_back(std::uint32_t(i));
      } else if (counts.mark[i] != occupied_stamp) {
        counts.mark[i] = occupied_stamp;
        ++counts.occupied[i];
      }
      return true;
    });
  }
  for (const std::uint32_t i : counts.pending_free) {
    if (counts.mark[i] == occupied_stamp || counts.mark[i] == free_stamp) continue;
    counts.mark[i] = free_stamp;
    ++counts.free[i];
  }
}

void LogOddsGrid::integrate(const double* poses, std::size_t scans, const double* angles,
                            std::size_t beams, const double* ranges, double max_range,
                            int threads) {
  check_threads(threads);
  if (std::isnan(max_range)) throw std::invalid_argument("max_range must not be NaN");
  if (scans == 0 || beams == 0) return;
  const std::size_t nblocks = thread_count(threads, scans);
  blocks_.resize(std::max(blocks_.size(), nblocks));
  // Block b takes the scans [b * scans / nblocks, (b + 1) * scans / nblocks).
  const auto first = [&](std::size_t b) { return b * scans / nblocks; };
  parallel_for(nblocks, threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t b = begin; b < end; ++b) {
      Counts& counts = blocks_[b];
      window_of(counts, poses, first(b), first(b + 1), angles, beams, ranges, max_range);
      if (counts.rows == 0 || counts.cols == 0) continue;
      for (std::size_t s = first(b); s < first(b + 1); ++s)
        if (finite_pose(poses + 3 * s))
          count_scan(counts, std::uint32_t(s - first(b)), poses + 3 * s, angles, beams,
                     ranges + s * beams, max_range);
    }
  });

  int r0 = height(), r1 = 0, c0 = width(), c1 = 0;  // the union of the windows
  for (std::size_t b = 0; b < nblocks; ++b) {
    const Counts& k = blocks_[b];
    if (k.rows == 0 || k.cols == 0) continue;
    r0 = std::min(r0, k.r0), r1 = std::max(r1, k.r0 + k.rows);
    c0 = std::min(c0, k.c0), c1 = std::max(c1, k.c0 + k.cols);
  }
  if (r0 >= r1 || c0 >= c1) return;
  const double d_occ = params_.l_occ - params_.l_0, d_free = params_.l_free - params_.l_0;
  parallel_for(std::size_t(r1 - r0), threads, [&](std::size_t begin, std::size_t end) {
    for (int r = r0 + int(begin); r < r0 + int(end); ++r) {
      for (int c = c0; c < c1; ++c) {
        std::int64_t n_occ = 0, n_free = 0;
        for (std::size_t b = 0; b < nblocks; ++b) {
          const Counts& k = blocks_[b];
          if (r < k.r0 || r >= k.r0 + k.rows || c < k.c0 || c >= k.c0 + k.cols) continue;
          const std::size_t i = std::size_t(r - k.r0) * k.cols + std::size_t(c - k.c0);
          n_occ += k.occupied[i], n_free += k.free[i];
        }
        if (n_occ == 0 && n_free == 0) continue;
        float& value = values_[std::size_t(r) * width() + c];
        double v = double(value);
        v += double(n_occ) * d_occ;
        v += double(n_free) * d_free;
        value = float(std::clamp(v, params_.l_min, params_.l_max));
      }
    }
  });
}

}  // namespace rangelib
