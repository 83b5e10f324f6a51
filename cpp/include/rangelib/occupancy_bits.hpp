// A bit-packed copy of a grid's occupancy: 8x smaller than the grid, so that testing the start
// cell of a query stays in cache (the basement map's 1.4 MB grid is 180 KB as bits).
#pragma once

#include "rangelib/grid.hpp"

#include <cstdint>
#include <vector>

namespace rangelib {

class OccupancyBits {
 public:
  explicit OccupancyBits(const OccupancyGrid& g)
      : width_(g.width()), bits_((std::size_t(g.height()) * g.width() + 63) / 64, 0) {
    for (std::size_t i = 0; i < g.cells().size(); ++i)
      if (g.cells()[i]) bits_[i / 64] |= std::uint64_t(1) << (i % 64);
  }
  /// Unchecked, as OccupancyGrid::occupied.
  bool occupied(int r, int c) const {
    const std::size_t i = std::size_t(r) * width_ + c;
    return (bits_[i / 64] >> (i % 64)) & 1;
  }
  std::size_t memory_bytes() const { return bits_.size() * sizeof(std::uint64_t); }

 private:
  int width_;
  std::vector<std::uint64_t> bits_;
};

}  // namespace rangelib
