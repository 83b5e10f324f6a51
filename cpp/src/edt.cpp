#include "rangelib/edt.hpp"

#include <cmath>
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

}  // namespace rangelib
