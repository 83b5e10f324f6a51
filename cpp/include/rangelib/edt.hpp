// Exact Euclidean distance transform of an occupancy grid.
#pragma once

#include "rangelib/grid.hpp"

#include <vector>

namespace rangelib {

/// Distance in cells from each cell centre to the centre of the nearest occupied cell, row-major
/// (height * width). The world outside the grid is free; a grid with no occupied cell gives
/// +infinity everywhere. Felzenszwalb and Huttenlocher, "Distance Transforms of Sampled
/// Functions" (2012): two passes of the exact 1D squared-distance transform (lower envelope of
/// parabolas), O(cells).
std::vector<float> distance_transform(const OccupancyGrid& grid);

}  // namespace rangelib
