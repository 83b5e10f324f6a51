"""An exact reference ray caster in plain numpy: slow, and written to be obviously correct.

It is what the compiled methods are measured against. Every ray is clipped to the grid
rectangle, then walks the cells it crosses in order (Amanatides and Woo, "A Fast Voxel
Traversal Algorithm", 1987), all rays advancing one cell per numpy step. The range is the
distance to the boundary of the first occupied cell (cells are closed squares, so a ray through a
cell corner touches all four cells that meet there, and hits any of them that is occupied:
docs/RAY_CASTING.md), 0 inside one,
``max_range`` when the ray leaves the grid or runs out of range first, NaN for a non-finite
query. The tests check it against a brute-force intersection of the ray with every occupied
square.
"""

from __future__ import annotations

import math

import numpy as np

from rangelib._rangelib import OccupancyGrid

#: A ray crossing a cell's next column edge and next row edge within this many cells of each
#: other passes through their corner (the compiled methods' kCorner, cpp/include/rangelib/corner.hpp).
CORNER = 1e-9


def to_grid_rays(grid: OccupancyGrid, poses: np.ndarray) -> tuple[np.ndarray, ...]:
    """World rays -> grid rays.

    Parameters
    ----------
    grid : OccupancyGrid
    poses : array_like, shape (N, 3)
        ``(x, y, theta)`` in the world frame, metres and radians.

    Returns
    -------
    x, y, dx, dy : ndarray, shape (N,)
        Start in cells and unit direction in the grid frame.
    """
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    ox, oy, yaw = grid.origin
    # The C++ library's arithmetic, operation for operation and with the C library's sine and
    # cosine (numpy's own may differ in the last bit), so that the two start every ray at the
    # same point and heading.
    c, s = math.cos(yaw), math.sin(yaw)
    # inf - inf: a non-finite query stays NaN; far points may overflow to inf.
    with np.errstate(invalid="ignore", over="ignore"):
        px, py = poses[:, 0] - ox, poses[:, 1] - oy
        x = (c * px + s * py) / grid.resolution
        y = (-s * px + c * py) / grid.resolution
        a = poses[:, 2] - yaw
    trig = [(math.cos(v), math.sin(v)) if math.isfinite(v) else (math.nan, math.nan) for v in a.tolist()]
    cos_sin = np.array(trig, dtype=np.float64).reshape(-1, 2)
    return x, y, cos_sin[:, 0], cos_sin[:, 1]


def reference_ranges(grid: OccupancyGrid, max_range: float, poses: np.ndarray) -> np.ndarray:
    """Exact range of each ray.

    Parameters
    ----------
    grid : OccupancyGrid
    max_range : float
        Maximum range, metres.
    poses : array_like, shape (N, 3)
        Ray origins and headings ``(x, y, theta)``, world frame, metres and radians.

    Returns
    -------
    ndarray, shape (N,), float64
        Ranges in metres.
    """
    occupied = grid.occupied
    h, w = occupied.shape
    max_cells = max_range / grid.resolution
    x, y, dx, dy = to_grid_rays(grid, poses)
    n = x.size
    out = np.full(n, max_cells)
    # A heading that overflows in the grid frame is not finite; a finite point whose cells
    # overflow is farther than any maximum range: it misses.
    finite = np.isfinite(np.asarray(poses, dtype=np.float64).reshape(-1, 3)).all(axis=1)
    finite &= np.isfinite(dx)
    out[~finite] = np.nan
    finite &= np.isfinite(x) & np.isfinite(y)

    # Clip each ray to the closed rectangle [0, w] x [0, h]: t in [t0, t1].
    t0 = np.zeros(n)
    t1 = np.full(n, max_cells)
    hit_box = finite.copy()
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for p, d, hi in ((x, dx, w), (y, dy, h)):
            inv = 1 / d
            parallel = ~np.isfinite(inv)  # d == 0, or so small that 1 / d overflows
            hit_box &= ~parallel | ((p >= 0) & (p <= hi))
            a, b = (0 - p) * inv, (hi - p) * inv
            lo, up = np.minimum(a, b), np.maximum(a, b)
            t0 = np.where(parallel, t0, np.maximum(t0, lo))
            t1 = np.where(parallel, t1, np.minimum(t1, up))
    hit_box &= t0 <= t1

    idx = np.flatnonzero(hit_box)
    sx, sy = x[idx] + t0[idx] * dx[idx], y[idx] + t0[idx] * dy[idx]
    ddx, ddy = dx[idx], dy[idx]
    col = np.clip(np.floor(sx), 0, w - 1).astype(np.int64)
    row = np.clip(np.floor(sy), 0, h - 1).astype(np.int64)
    step_c = np.where(ddx > 0, 1, -1)
    step_r = np.where(ddy > 0, 1, -1)
    edge_c = (ddx > 0).astype(np.int64)  # a cell is left by its far (1) or near (0) edge
    edge_r = (ddy > 0).astype(np.int64)
    with np.errstate(divide="ignore", over="ignore"):
        inv_c, inv_r = 1 / ddx, 1 / ddy  # not finite: an axis the ray does not move on
    limit = t1[idx] - t0[idx]
    t = np.zeros(idx.size)
    result = np.full(idx.size, np.inf)  # distance from the clipped start; inf = no hit

    def blocked(r: np.ndarray, c: np.ndarray) -> np.ndarray:
        inside = (c >= 0) & (c < w) & (r >= 0) & (r < h)
        return inside & occupied[np.clip(r, 0, h - 1), np.clip(c, 0, w - 1)]

    active = np.arange(idx.size)
    while active.size:
        hit = occupied[row[active], col[active]] & (t[active] <= limit[active])
        result[active[hit]] = t[active[hit]]
        a = active[~hit]
        # Distance along the ray to the cell's next column / row edge; none along an axis the
        # ray does not move on.
        with np.errstate(invalid="ignore"):
            tc = np.where(np.isfinite(inv_c[a]), (col[a] + edge_c[a] - sx[a]) * inv_c[a], np.inf)
            tr = np.where(np.isfinite(inv_r[a]), (row[a] + edge_r[a] - sy[a]) * inv_r[a], np.inf)
            corner = np.abs(tc - tr) <= CORNER
        column = tc < tr
        t[a] = np.maximum(t[a], np.where(column, tc, tr))
        r, c = row[a], col[a]
        sr, sc = step_r[a], step_c[a]
        # Through a corner the ray touches all four cells there: it enters an occupied side
        # cell (the column's first), else the diagonal one.
        side_c = corner & blocked(r, c + sc)
        side_r = corner & ~side_c & blocked(r + sr, c)
        col[a] = c + np.where((column & ~corner) | (corner & ~side_r), sc, 0)
        row[a] = r + np.where((~column & ~corner) | (corner & ~side_c), sr, 0)
        inside = (col[a] >= 0) & (col[a] < w) & (row[a] >= 0) & (row[a] < h)
        active = a[inside & (t[a] <= limit[a])]

    out[idx] = np.minimum(max_cells, t0[idx] + result)
    with np.errstate(over="ignore"):
        return np.minimum(max_range, out * grid.resolution)  # max_cells * resolution may round above
