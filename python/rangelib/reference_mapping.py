"""A reference of occupancy-grid mapping with known poses in plain Python: slow, obviously correct.

It is what :class:`rangelib.LogOddsGrid` is measured against, as :mod:`rangelib.reference` is
for the ray casters. The method is Probabilistic Robotics' (Thrun, Burgard, Fox), section 9.2:
each cell holds the log-odds ``l = log(p / (1 - p))`` of being occupied, starts at the prior
``l_0``, and each measurement adds ``inverse_sensor_model - l_0`` to the cells it sees
(Table 9.1). The inverse sensor model (Table 9.2) of a beam with reading ``z``:

- a cell the beam leaves at a distance ``<= z`` (wholly before the reading) is free: ``l_free``;
- the cell holding the reading, and every cell the beam enters before ``z + alpha`` (a
  thickness ``alpha`` behind the surface), is occupied: ``l_occ``;
- cells further on are not seen (no update); a beam that hits nothing (``z >= max_range``)
  frees the cells it leaves within ``clear_range`` and marks none occupied.

One measurement (scan) updates each cell at most once, occupied before free (a cell one beam
hits and another passes is occupied), and the updated cells are clamped to ``[l_min, l_max]``
after each call. :func:`lane_update` is the 1D form: a lane of cells ``[k res, (k + 1) res)``
and a sensor at 0 looking along it, one reading per measurement; with ``alpha = 0.2`` m,
``l_free = logit(0.3)``, ``l_occ = logit(0.6)`` and a prior of 0.5 it is the 1D exercise of the
mapping chapter in the usual course homework (cells before the reading free, cells at or past
it within ``alpha`` occupied, probabilities back from the log-odds, a threshold at 0.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# A sensor this many cells off the grid is skipped (as in the C++ kernel).
FAR_CELLS = 1e6


@dataclass(frozen=True)
class Model:
    """The inverse sensor model and bounds; the defaults are LogOddsGrid's (OctoMap's)."""

    l_occ: float = math.log(0.7 / 0.3)
    l_free: float = math.log(0.4 / 0.6)
    l_0: float = 0.0
    l_min: float = -2.0
    l_max: float = 3.5
    alpha: float = 0.0
    clear_range: float = 0.0


def walk(x: float, y: float, dx: float, dy: float, height: int, width: int):
    """The cells ``(r, c, enter, exit)`` the beam from grid point (x, y) along (dx, dy) crosses.

    Distances are along the beam in cells. Stops once the beam is off the rectangle
    ``[0, width] x [0, height]`` moving away from it; steps to the next row on a tie.
    """
    inf = math.inf
    r, c = math.floor(y), math.floor(x)
    sc, sr = (1 if dx > 0 else -1), (1 if dy > 0 else -1)
    next_c = (c + 1.0 - x) / dx if dx > 0 else (x - c) / -dx if dx < 0 else inf
    next_r = (r + 1.0 - y) / dy if dy > 0 else (y - r) / -dy if dy < 0 else inf
    delta_c = 1.0 / abs(dx) if dx != 0 else inf
    delta_r = 1.0 / abs(dy) if dy != 0 else inf
    enter = 0.0
    while True:
        along_c = next_c < next_r
        exit = next_c if along_c else next_r
        yield r, c, enter, exit
        away = (c < 0 and sc < 0) or (c >= width and sc > 0) or (r < 0 and sr < 0) or (r >= height and sr > 0)
        if away or exit == inf:
            return
        enter = exit
        if along_c:
            c += sc
            next_c += delta_c
        else:
            r += sr
            next_r += delta_r


def beam_cells(x: float, y: float, dx: float, dy: float, z: float, shape: tuple[int, int],
               alpha: float | None = 0.0) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """The free and occupied cells of one beam (Table 9.2), in grid units.

    Parameters
    ----------
    x, y : float
        Start, cells.
    dx, dy : float
        Unit direction.
    z : float
        Distance of the reading along the beam, cells (for a beam that hits nothing: the
        clearing distance).
    shape : (H, W)
    alpha : float or None
        Cells past the reading also occupied; ``None`` for a beam that hits nothing (no cell
        is occupied).

    Returns
    -------
    free, occupied : list of (r, c)
        Cells inside the grid, in walk order.
    """
    height, width = shape
    free: list[tuple[int, int]] = []
    occupied: list[tuple[int, int]] = []
    for r, c, enter, exit in walk(x, y, dx, dy, height, width):
        inside = 0 <= r < height and 0 <= c < width
        if exit <= z:
            if inside:
                free.append((r, c))
        elif alpha is not None and (enter <= z or enter < z + alpha):
            if inside:
                occupied.append((r, c))
        else:
            break
    return free, occupied


def apply(logodds: np.ndarray, occupied_counts: np.ndarray, free_counts: np.ndarray, model: Model) -> np.ndarray:
    """``l + n_occ (l_occ - l_0) + n_free (l_free - l_0)``, clamped, on the cells with counts (float32)."""
    touched = (occupied_counts > 0) | (free_counts > 0)
    value = logodds.astype(np.float64) + occupied_counts * (model.l_occ - model.l_0)
    value = value + free_counts * (model.l_free - model.l_0)
    out = logodds.copy()
    out[touched] = np.clip(value[touched], model.l_min, model.l_max).astype(np.float32)
    return out


def integrate(logodds: np.ndarray, resolution: float, origin: tuple[float, float, float], poses: np.ndarray,
              angles: np.ndarray, ranges: np.ndarray, max_range: float, model: Model = Model()) -> np.ndarray:
    """The log-odds after integrating scans, as :meth:`rangelib.LogOddsGrid.integrate`.

    Parameters
    ----------
    logodds : ndarray, shape (H, W), float32
        Before, unchanged.
    resolution : float
        Metres per cell.
    origin : (float, float, float)
        World pose of the grid's lower-left corner.
    poses : array_like, shape (N, 3)
        Sensor poses, world frame, metres and radians.
    angles : array_like, shape (K,)
        Beam angles relative to the sensor heading, radians.
    ranges : array_like, shape (N, K)
        Readings, metres (NaN or negative: none; ``>= max_range``: nothing hit).
    max_range : float
        Metres.
    model : Model

    Returns
    -------
    ndarray, shape (H, W), float32
    """
    shape = logodds.shape
    n_occ = np.zeros(shape, dtype=np.int64)
    n_free = np.zeros(shape, dtype=np.int64)
    ox, oy, yaw = (float(v) for v in origin)
    cos, sin = math.cos(yaw), math.sin(yaw)
    for pose, scan in zip(np.asarray(poses, dtype=float), np.asarray(ranges, dtype=float)):
        px, py, theta = (float(v) for v in pose)
        if not all(math.isfinite(v) for v in (px, py, theta)):
            continue
        wx, wy = px - ox, py - oy
        x, y = (cos * wx + sin * wy) / resolution, (-sin * wx + cos * wy) / resolution
        if not (-FAR_CELLS < x < shape[1] + FAR_CELLS and -FAR_CELLS < y < shape[0] + FAR_CELLS):
            continue
        occupied: set[tuple[int, int]] = set()
        free: set[tuple[int, int]] = set()
        for angle, z in zip(np.asarray(angles, dtype=float), scan):
            z = float(z)
            if not z >= 0:
                continue
            hit = z < max_range
            if not hit and not model.clear_range > 0:
                continue
            a = (theta + float(angle)) - yaw
            f, o = beam_cells(x, y, math.cos(a), math.sin(a), (z if hit else model.clear_range) / resolution, shape,
                              model.alpha / resolution if hit else None)
            free.update(f)
            occupied.update(o)
        for r, c in occupied:
            n_occ[r, c] += 1
        for r, c in free - occupied:
            n_free[r, c] += 1
    return apply(logodds, n_occ, n_free, model)


def lane_update(logodds: np.ndarray, z: float, resolution: float, model: Model) -> np.ndarray:
    """One reading ``z`` (metres) of a sensor at 0 looking along a lane of cells ``[k res, (k+1) res)``.

    Parameters
    ----------
    logodds : ndarray, shape (N,)
        Log-odds of the lane's cells before the reading, unchanged.
    z : float
        The reading, metres (a hit; ``model.alpha`` metres past it also occupied).
    resolution : float
        Metres per cell.
    model : Model

    Returns
    -------
    ndarray, shape (N,), float32
        Cells ``k`` with ``(k + 1) res <= z`` get ``l_free - l_0``; the cell holding ``z`` and the
        cells with ``k res < z + alpha`` get ``l_occ - l_0``; the rest are unchanged.
    """
    lane = np.asarray(logodds, dtype=np.float32).reshape(1, -1)
    out = integrate(lane, resolution, (0.0, -0.5 * resolution, 0.0), np.zeros((1, 3)), np.zeros(1),
                    np.array([[z]]), math.inf, model)
    return out[0]
