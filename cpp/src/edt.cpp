#include "rangelib/edt.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace rangelib {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// 1D squared distance transform of f (length n) into d, with scratch v (n) and z (n + 1).
void transform_1d(const double* f, double* d, int n, int* v, double* z) {
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (f[q] == kInf) continue;
    double s = -kInf;
    while (k >= 0) {
      s = ((f[q] + double(q) * q) - (f[v[k]] + double(v[k]) * v[k])) / (2.0 * (q - v[k]));
      if (s > z[k]) break;
      --k;
    }
    ++k;
    v[k] = q;
    z[k] = k == 0 ? -kInf : s;
    z[k + 1] = kInf;
  }
  if (k < 0) {  // no finite sample on this line
    for (int q = 0; q < n; ++q) d[q] = kInf;
    return;
  }
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while (z[j + 1] < q) ++j;
    const double dq = q - v[j];
    d[q] = dq * dq + f[v[j]];
  }
}

}  // namespace

std::vector<float> distance_transform(const OccupancyGrid& grid) {
  const int h = grid.height(), w = grid.width(), n = std::max(h, w);
  std::vector<double> sq(std::size_t(h) * w);
  std::vector<double> f(n), d(n), z(n + 1);
  std::vector<int> v(n);
  for (int r = 0; r < h; ++r) {  // along rows
    for (int c = 0; c < w; ++c) f[c] = grid.occupied(r, c) ? 0.0 : kInf;
    transform_1d(f.data(), d.data(), w, v.data(), z.data());
    for (int c = 0; c < w; ++c) sq[std::size_t(r) * w + c] = d[c];
  }
  std::vector<float> out(sq.size());
  for (int c = 0; c < w; ++c) {  // along columns
    for (int r = 0; r < h; ++r) f[r] = sq[std::size_t(r) * w + c];
    transform_1d(f.data(), d.data(), h, v.data(), z.data());
    for (int r = 0; r < h; ++r) out[std::size_t(r) * w + c] = float(std::sqrt(d[r]));
  }
  return out;
}

std::vector<double> surface_distance_transform(const OccupancyGrid& grid) {
  // Lattice point (R, C), R in [0, 2h], C in [0, 2w], is the grid point (C / 2, R / 2) in cells:
  // cell (r, c) spans [2r, 2r + 2] x [2c, 2c + 2], its centre at (2r + 1, 2c + 1).
  const int h = grid.height(), w = grid.width(), lh = 2 * h + 1, lw = 2 * w + 1;
  const int n = std::max(lh, lw);
  std::vector<double> f_occ(n), f_free(n), d(n), z(n + 1);
  std::vector<int> v(n);
  std::vector<char> occ_any(w), free_any(w);
  // Pass 1 along the lattice's rows, kept at the centres' columns only: all that pass 2 reads.
  // Floats: exact up to 2^24, far past any distance the field keeps.
  std::vector<float> to_occ(std::size_t(lh) * w), to_free(std::size_t(lh) * w);
  for (int R = 0; R < lh; ++R) {
    // The cell rows whose squares hold lattice row R: one for odd R, the two it parts for even.
    const int r0 = std::max(0, (R - 1) / 2), r1 = std::min(h - 1, R / 2);
    for (int c = 0; c < w; ++c) {
      occ_any[c] = free_any[c] = 0;
      for (int r = r0; r <= r1; ++r) (grid.occupied(r, c) ? occ_any[c] : free_any[c]) = 1;
    }
    const bool edge_row = R == 0 || R == lh - 1;  // on the grid's edge: the free world outside
    for (int C = 0; C < lw; ++C) {
      const int c0 = std::max(0, (C - 1) / 2), c1 = std::min(w - 1, C / 2);
      const bool on_edge = edge_row || C == 0 || C == lw - 1;
      f_occ[C] = occ_any[c0] || occ_any[c1] ? 0.0 : kInf;
      f_free[C] = on_edge || free_any[c0] || free_any[c1] ? 0.0 : kInf;
    }
    transform_1d(f_occ.data(), d.data(), lw, v.data(), z.data());
    for (int c = 0; c < w; ++c) to_occ[std::size_t(R) * w + c] = float(d[2 * c + 1]);
    transform_1d(f_free.data(), d.data(), lw, v.data(), z.data());
    for (int c = 0; c < w; ++c) to_free[std::size_t(R) * w + c] = float(d[2 * c + 1]);
  }
  std::vector<double> out(std::size_t(h) * w);
  for (int c = 0; c < w; ++c) {  // along the lattice's columns, kept at the centres' rows
    for (int side = 0; side < 2; ++side) {
      const std::vector<float>& pass1 = side == 0 ? to_occ : to_free;
      for (int R = 0; R < lh; ++R) f_occ[R] = pass1[std::size_t(R) * w + c];
      transform_1d(f_occ.data(), d.data(), lh, v.data(), z.data());
      // Free cells take the distance to the occupied squares, occupied cells to the free ones.
      for (int r = 0; r < h; ++r)
        if (grid.occupied(r, c) == (side == 1)) out[std::size_t(r) * w + c] = d[2 * r + 1];
    }
  }
  return out;
}

}  // namespace rangelib
