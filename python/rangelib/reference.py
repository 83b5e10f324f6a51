"""An exact reference ray caster in plain numpy: slow, and written to be obviously correct.

It is what the compiled methods are measured against. Every ray is clipped to the grid
rectangle, then walks the cells it crosses in order (Amanatides and Woo, "A Fast Voxel
Traversal Algorithm", 1987), all rays advancing one cell per numpy step. The range is the
distance to the boundary of the first occupied cell (cells are closed squares), 0 inside one,
``max_range`` when the ray leaves the grid or runs out of range first, NaN for a non-finite
query. The tests check it against a brute-force intersection of the ray with every occupied
square.
"""

from __future__ import annotations

import numpy as np

from rangelib._rangelib import OccupancyGrid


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
    c, s = np.cos(yaw), np.sin(yaw)
    px, py = poses[:, 0] - ox, poses[:, 1] - oy
    with np.errstate(invalid="ignore"):  # inf - inf: a non-finite query stays NaN
        x = (c * px + s * py) / grid.resolution
        y = (-s * px + c * py) / grid.resolution
        a = poses[:, 2] - yaw
    return x, y, np.cos(a), np.sin(a)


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
    finite = np.isfinite(x) & np.isfinite(y) & np.isfinite(dx)
    out[~finite] = np.nan

    # Clip each ray to the closed rectangle [0, w] x [0, h]: t in [t0, t1].
    t0 = np.zeros(n)
    t1 = np.full(n, max_cells)
    hit_box = finite.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        for p, d, hi in ((x, dx, w), (y, dy, h)):
            parallel = d == 0
            hit_box &= ~parallel | ((p >= 0) & (p <= hi))
            a, b = (0 - p) / d, (hi - p) / d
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
    with np.errstate(divide="ignore", invalid="ignore"):  # axis-parallel rays: set to inf below
        delta_c = np.where(ddx != 0, np.abs(1 / ddx), np.inf)
        delta_r = np.where(ddy != 0, np.abs(1 / ddy), np.inf)
        # Distance along the ray from the start to the next column / row boundary.
        next_c = np.where(ddx > 0, col + 1 - sx, sx - col) * delta_c
        next_r = np.where(ddy > 0, row + 1 - sy, sy - row) * delta_r
    next_c[ddx == 0] = np.inf
    next_r[ddy == 0] = np.inf
    limit = t1[idx] - t0[idx]
    t = np.zeros(idx.size)
    result = np.full(idx.size, np.inf)  # distance from the clipped start; inf = no hit

    active = np.arange(idx.size)
    while active.size:
        hit = occupied[row[active], col[active]] & (t[active] <= limit[active])
        result[active[hit]] = t[active[hit]]
        active = active[~hit]
        along_c = next_c[active] < next_r[active]
        t[active] = np.where(along_c, next_c[active], next_r[active])
        ac, ar = active[along_c], active[~along_c]
        col[ac] += step_c[ac]
        next_c[ac] += delta_c[ac]
        row[ar] += step_r[ar]
        next_r[ar] += delta_r[ar]
        inside = (col[active] >= 0) & (col[active] < w) & (row[active] >= 0) & (row[active] < h)
        active = active[inside & (t[active] <= limit[active])]

    out[idx] = np.minimum(max_cells, t0[idx] + result)
    return out * grid.resolution
