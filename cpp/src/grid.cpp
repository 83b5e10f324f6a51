#include "rangelib/grid.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace rangelib {

OccupancyGrid::OccupancyGrid(std::vector<std::uint8_t> occupied, int height, int width,
                             double resolution, Pose2 origin)
    : cells_(std::move(occupied)),
      height_(height),
      width_(width),
      resolution_(resolution),
      origin_(origin),
      cos_(std::cos(origin.theta)),
      sin_(std::sin(origin.theta)) {
  if (height <= 0 || width <= 0)
    throw std::invalid_argument("occupied must have at least one cell, got shape (" +
                                std::to_string(height) + ", " + std::to_string(width) + ")");
  if (cells_.size() != std::size_t(height) * std::size_t(width))
    throw std::invalid_argument("grid data size does not match its shape");
  if (!(resolution > 0.0) || !std::isfinite(resolution))
    throw std::invalid_argument("resolution must be a positive finite number of metres per cell, got " +
                                std::to_string(resolution));
  if (!std::isfinite(origin.x) || !std::isfinite(origin.y) || !std::isfinite(origin.theta))
    throw std::invalid_argument("origin must be finite");
}

}  // namespace rangelib
