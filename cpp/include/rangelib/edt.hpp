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

/// Squared distance in half cells, 4 d^2 (an integer), from each cell centre to the surface of
/// the occupied cells, the boundary between them and the free cells, row-major (height * width):
/// for a free cell d is the distance to the nearest point of an occupied cell's square, for an
/// occupied cell to the nearest point of a free cell's square. The world outside the grid is
/// free. So a free cell beside a wall and the wall cell beside it are both half a cell from the
/// face between them, and a cell deep inside a solid block is as far as it is deep; +infinity in
/// a free cell of a grid with no occupied cell. Exact: the nearest point of a square to a cell
/// centre is a corner, an edge's midpoint or the centre of a cell, all on the lattice of half
/// cells, so it is distance_transform's algorithm on that lattice (4 times the points, twice:
/// once to the occupied squares, once to the free ones).
std::vector<double> surface_distance_transform(const OccupancyGrid& grid);

}  // namespace rangelib
