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

#include "rangelib/parallel.hpp"

namespace rangelib {

/// The indices 0 .. n-1 of points (gx, gy) = cell(i) (grid cells, any values, NaN too) by
/// square tile of `side` cells over the box [0, w) x [0, h) (a point outside it in the nearest
/// tile, a NaN in the first): tiles row by row, every other row right to left so that
/// consecutive tiles touch, and within a tile in index order (a stable counting sort). Empty
/// (keep the given order) when n is below 2 or not below 2^32, or when the points, sampled, span
/// a box of at most `min_cells` cells: a cloud that tight gains nothing from the order.
/// The keys, counts and scatter run on `threads` threads (as parallel_for; `cell` is called
/// from them), one contiguous part of the points each: the counts are merged tile by tile, part
/// by part, so the order is the same on any number of threads.
template <class Cell>
std::vector<std::uint32_t> tile_order(std::size_t n, double w, double h, double side,
                                      double min_cells, int threads, Cell&& cell) {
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
  const std::size_t parts = thread_count(threads, n);
  const auto first = [&](std::size_t part) { return part * n / parts; };
  std::vector<std::uint32_t> key(n), next(parts * nt, 0);  // next: part p's counts at p * nt
  const double inv = 1.0 / t, last_col = double(tw - 1), last_row = double(th - 1);
  const std::uint32_t width = std::uint32_t(tw);
  parallel_for(parts, threads, [&](std::size_t p0, std::size_t p1) {
    for (std::size_t p = p0; p < p1; ++p) {
      for (std::size_t i = first(p); i < first(p + 1); ++i) {  // no branches: it vectorizes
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
      std::uint32_t* count = next.data() + p * nt;
      for (std::size_t i = first(p); i < first(p + 1); ++i) ++count[key[i]];
    }
  });
  // Each part's first slot in each tile: tile by tile, and within a tile part by part.
  std::uint32_t at = 0;
  for (std::size_t k = 0; k < nt; ++k)
    for (std::size_t p = 0; p < parts; ++p) at += std::exchange(next[p * nt + k], at);
  order.resize(n);
  parallel_for(parts, threads, [&](std::size_t p0, std::size_t p1) {
    for (std::size_t p = p0; p < p1; ++p) {
      std::uint32_t* slot = next.data() + p * nt;
      for (std::size_t i = first(p); i < first(p + 1); ++i)
        order[slot[key[i]]++] = std::uint32_t(i);
    }
  });
  return order;
}

}  // namespace rangelib
