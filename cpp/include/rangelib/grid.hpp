// The occupancy grid and its frame: the one place that knows how world poses map to cells.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <vector>

namespace rangelib {

/// World pose (x, y, yaw): metres and radians.
struct Pose2 {
  double x = 0.0, y = 0.0, theta = 0.0;
};

/// A ray in grid units: start (x, y) in cells, unit direction (dx, dy), heading theta in the
/// grid frame (radians, not normalized).
struct Ray {
  double x, y, dx, dy, theta;
};

/// A row-major occupancy grid. Cell (r, c) is the closed square [c, c+1] x [r, r+1] in grid
/// units; `origin` is the world pose of the grid's lower-left corner (as ROS map_server's).
class OccupancyGrid {
 public:
  /// `occupied` holds height * width bytes, row-major; nonzero means occupied.
  OccupancyGrid(std::vector<std::uint8_t> occupied, int height, int width, double resolution,
                Pose2 origin);

  int height() const { return height_; }
  int width() const { return width_; }
  double resolution() const { return resolution_; }
  const Pose2& origin() const { return origin_; }
  const std::vector<std::uint8_t>& cells() const { return cells_; }

  bool inside(int r, int c) const { return r >= 0 && c >= 0 && r < height_ && c < width_; }
  /// Whether grid point (x, y), in cells, lies in the closed grid rectangle [0, W] x [0, H].
  bool contains(double x, double y) const {
    return x >= 0.0 && x <= width_ && y >= 0.0 && y <= height_;
  }
  /// A cell's row and column.
  struct Cell {
    int r, c;
  };
  /// The cell of grid point (x, y) of the closed grid rectangle: its far edges belong to the
  /// last row and column. (Clamped as doubles: a point a rounding error outside, far from
  /// the origin, must not overflow an int.)
  Cell cell_of(double x, double y) const {
    return {int(std::clamp(std::floor(y), 0.0, height_ - 1.0)),
            int(std::clamp(std::floor(x), 0.0, width_ - 1.0))};
  }
  /// Unchecked: the caller has tested `inside(r, c)`.
  bool occupied(int r, int c) const { return cells_[std::size_t(r) * width_ + c] != 0; }

  /// World point (metres) -> grid point (cells).
  Eigen::Vector2d world_to_grid(const Eigen::Vector2d& p) const {
    const Eigen::Vector2d d = p - Eigen::Vector2d(origin_.x, origin_.y);
    return Eigen::Vector2d(cos_ * d.x() + sin_ * d.y(), -sin_ * d.x() + cos_ * d.y()) /
           resolution_;
  }
  /// Grid point (cells) -> world point (metres).
  Eigen::Vector2d grid_to_world(const Eigen::Vector2d& g) const {
    const Eigen::Vector2d d = g * resolution_;
    return Eigen::Vector2d(origin_.x + cos_ * d.x() - sin_ * d.y(),
                           origin_.y + sin_ * d.x() + cos_ * d.y());
  }
  /// World heading -> grid heading (radians).
  double world_to_grid_angle(double theta) const { return theta - origin_.theta; }

 private:
  std::vector<std::uint8_t> cells_;
  int height_, width_;
  double resolution_;
  Pose2 origin_;
  double cos_, sin_;
};

/// *grid, or std::invalid_argument when there is none (None from Python).
inline const OccupancyGrid& checked_grid(const std::shared_ptr<const OccupancyGrid>& grid) {
  if (!grid) throw std::invalid_argument("grid must be an OccupancyGrid, not None");
  return *grid;
}

}  // namespace rangelib
