// An order in which to visit many points that keeps nearby ones together: a kernel that reads
// the cells around each point, in a table larger than the cache, then finds most of them still
// there from the points before.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

namespace rangelib {

/// The indices 0 .. n-1 of points (gx, gy) = cell(i) (grid cells, any values, NaN too) by
/// square tile of `side` cells over the box [0, w) x [0, h) (a point outside it in the nearest
/// tile, a NaN in the first): tiles row by row, every other row right to left so that
/// consecutive tiles touch, and within a tile in index order (a stable counting sort). Empty
/// (keep the given order) when n is below 2 or not below 2^32, or when the points, sampled, span
/// a box of at most `min_cells` cells: a cloud that tight gains nothing from the order.
/// On the calling thread: split between two, the sort of 10,000 or 100,000 points took longer
/// than on one (its passes are short, and the threads shared the lines of the keys and order).
template <class Cell>
std::vector<std::uint32_t> tile_order(std::size_t n, double w, double h, double side,
                                      double min_cells, Cell&& cell) {
  std::vector<std::uint32_t> order;
  if (n < 2 || n > std::numeric_limits<std::uint32_t>::max()) return order;
  // The bounding box of every (n / 256)-th point, at most 511 (a NaN compares false).
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  const std::size_t stride = std::max<std::size_t>(1, n / 256);
  for (std::size_t i = 0; i < n; i += stride) {
    double gx, gy;
    cell(i, gx, gy);
    x0 = std::min(x0, gx), x1 = std::max(x1, gx);
    y0 = std::min(y0, gy), y1 = std::max(y1, gy);
  }
  const double span = std::max(0.0, std::min(x1, w) - std::max(x0, 0.0)) *
                     std::max(0.0, std::min(y1, h) - std::max(y0, 0.0));
  if (!(span > min_cells)) return order;  // NaN (no finite point) too
  // No more tiles than points.
  const double t = std::max(side, std::sqrt(w * h / double(n)));
  const auto tiles = [](double v, std::size_t most) {
    return std::size_t(std::min(std::max(std::ceil(v), 1.0), double(most)));
  };
  const std::size_t tw = tiles(w / t, n), th = tiles(h / t, n / tw), nt = tw * th;
  std::vector<std::uint32_t> key(n), next(nt, 0);  // next: the counts, then each tile's next slot
  const double inv = 1.0 / t, last_col = double(tw - 1), last_row = double(th - 1);
  const std::uint32_t width = std::uint32_t(tw);
  for (std::size_t i = 0; i < n; ++i) {  // no branches: it vectorizes
    double gx, gy;
    cell(i, gx, gy);
    // Clamped as doubles (NaN to 0: max returns its first argument then), so that the
    // conversions are defined.
    const double cx = std::min(last_col, std::max(0.0, gx * inv));
    const double cy = std::min(last_row, std::max(0.0, gy * inv));
    const std::uint32_t col = std::uint32_t(int(cx)), row = std::uint32_t(int(cy));
    const std::uint32_t odd = row & 1u;  // this row right to left
    key[i] = row * width + col + odd * (width - 1u - 2u * col);
  }
  for (std::size_t i = 0; i < n; ++i) ++next[key[i]];
  std::uint32_t at = 0;  // each tile's first slot
  for (std::uint32_t& slot : next) at += std::exchange(slot, at);
  order.resize(n);
  for (std::size_t i = 0; i < n; ++i) order[next[key[i]]++] = std::uint32_t(i);
  return order;
}

}  // namespace rangelib
