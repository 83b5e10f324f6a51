// The likelihood field model's inner loop: a block of laser poses against a scan's endpoints,
// scalar here, in vector lanes in likelihood_field_simd.hpp. All paths do the same operations
// in the same order, the endpoints' four fused multiply-adds included (std::fma here: an
// instruction where the build has FMA, a library call in the portable build), so they give the
// same bits.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>


namespace rangelib {

/// What the inner loop reads: a uint16 per cell (a distance's rank, capped, or a
/// quantized log-likelihood) of the grid with a ring of one cell around it that holds the
/// value of a point off the map, row-major, `wb` = W + 2 columns and `hb` = H + 2 rows.
/// Coordinates are biased by one cell so that grid cell (r, c) is ring cell (r + 1, c + 1):
/// every point off the grid is clamped onto the ring, so no lane needs a mask.
struct FieldLookup {
  const std::uint16_t* field;
  int wb, hb;
};

/// Most beams one weigh_block call adds up: 65535 * kBeamsPerPass still fits its uint32 sums.
constexpr std::size_t kBeamsPerPass = 65536;

/// Laser poses in the biased grid frame: position (x, y) in cells plus one, heading cosine c
/// and sine s. Lanes past a block's last pose hold x = y = NaN, which land on the ring.
struct LaserBlock {
  static constexpr std::size_t kSize = 64;  // poses per block, a multiple of 16
  alignas(64) double x[kSize], y[kSize], c[kSize], s[kSize];  // aligned for 512-bit loads
};

/// The ring column (or row) of biased coordinate g: floor(g) in [0, last], the ring for
/// anything outside (NaN too). As the vector paths' truncate-and-clamp (which put a negative
/// one on the far ring): all land every point off the grid on the ring, whose cells all hold
/// the cap, so all read the same value. The
/// grid's far edges are off it, as in AMCL (a point there has floor == W).
inline int ring_cell(double g, int last) { return g >= 0.0 ? (g < last ? int(g) : last) : 0; }

/// Index into FieldLookup::field of biased grid point (gx, gy).
inline std::size_t field_index(const FieldLookup& f, double gx, double gy) {
  return std::size_t(ring_cell(gy, f.hb - 1)) * f.wb + ring_cell(gx, f.wb - 1);
}

/// acc[i] = sum over j < k (k <= kBeamsPerPass) of field[cell of endpoint j of pose i], for
/// i < count (a multiple of 16); endpoint j is the pose's position plus the beam offset
/// (ex[j], ey[j]) (cells, laser frame) rotated by its heading, x + c ex - s ey and
/// y + s ex + c ey, each as two fused multiply-adds. Integer sums: exact in any order.
inline void weigh_block_scalar(const FieldLookup& f, const LaserBlock& b, std::size_t count,
                               const double* ex, const double* ey, std::size_t k,
                               std::uint32_t* acc) {
  for (std::size_t i = 0; i < count; ++i) {
    const double x = b.x[i], y = b.y[i], c = b.c[i], s = b.s[i];
    std::uint32_t sum = 0;
    for (std::size_t j = 0; j < k; ++j) {
      const double gx = std::fma(-s, ey[j], std::fma(c, ex[j], x));
      const double gy = std::fma(c, ey[j], std::fma(s, ex[j], y));
      sum += f.field[field_index(f, gx, gy)];
    }
    acc[i] = sum;
  }
}

/// hits[j] += the poses i < count whose endpoint j (as in weigh_block_scalar) has a stored
/// value below `below`; a lane past the block's last pose lands on the ring and adds nothing
/// as long as below <= the cap.
inline void count_block_scalar(const FieldLookup& f, const LaserBlock& b, std::size_t count,
                               const double* ex, const double* ey, std::size_t k,
                               std::uint16_t below, std::uint32_t* hits) {
  for (std::size_t i = 0; i < count; ++i) {
    const double x = b.x[i], y = b.y[i], c = b.c[i], s = b.s[i];
    for (std::size_t j = 0; j < k; ++j) {
      const double gx = std::fma(-s, ey[j], std::fma(c, ex[j], x));
      const double gy = std::fma(c, ey[j], std::fma(s, ex[j], y));
      hits[j] += f.field[field_index(f, gx, gy)] < below;
    }
  }
}

}  // namespace rangelib
