"""Unmapped obstacles for the simulator: boxes in the world the scans see, not in the map.

People, carts and moved furniture: what AMCL's beam skipping is for. The boxes stand near the
robot's path (so that its laser sees them) but never on it (so that it never drives through one).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from localizer.core.grid_map import Map


def place_boxes(map: Map, path_xy: np.ndarray, count: int, size: float, rng: np.random.Generator, reach: float = 2.0) -> np.ndarray:
    """The map's blocking cells with ``count`` square boxes added near the path.

    Parameters
    ----------
    map : Map
    path_xy : ndarray, shape (M, 2)
        The robot's positions along its drive, metres.
    count : int
        Boxes to place (fewer if the free space near the path runs out).
    size : float
        Side of each box, metres (axis-aligned in the grid).
    rng : numpy.random.Generator
    reach : float
        Greatest distance from a box's centre to the path, metres.

    Returns
    -------
    ndarray, shape (H, W), bool
        ``map.grid.occupied`` with the boxes' cells set.
    """
    world = map.grid.occupied.copy()
    if count <= 0:
        return world
    res = map.resolution
    on_path = np.zeros(world.shape, bool)
    rows, cols, inside = map.cell_index(np.asarray(path_xy, float))
    on_path[rows[inside], cols[inside]] = True
    to_path = ndimage.distance_transform_edt(~on_path) * res
    # A box's corner stays 0.25 m clear of the path (the robot's half-width, roughly).
    near = map.free & (to_path > size / np.sqrt(2) + 0.25) & (to_path < reach)
    candidates = np.argwhere(near)
    half = max(1, int(round(size / (2 * res))))
    for r, c in candidates[rng.permutation(len(candidates))[:count]]:
        world[max(0, r - half) : r + half, max(0, c - half) : c + half] = True
    return world
