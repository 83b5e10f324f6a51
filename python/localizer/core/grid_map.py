"""The occupancy-grid map the filter works in: cells occupied, free or unknown, in the world frame.

A :class:`Map` is what the filter, the simulator and the plots share: the occupancy used for
ray casting (a :class:`rangelib.OccupancyGrid`), which cells are free and which unknown, and
the world <-> cell conversion. Conventions are those of ROS map_server: row ``r`` runs along
+y, column ``c`` along +x, ``origin`` is the world pose of the lower-left corner of cell (0, 0).
Map files are read by :mod:`localizer.io.maps`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import rangelib


@dataclass(frozen=True)
class Map:
    """An occupancy-grid map.

    Attributes
    ----------
    occupied, free, unknown : ndarray, shape (H, W), bool
        Disjoint masks; every cell is exactly one of them.
    resolution : float
        Metres per cell.
    origin : tuple of float
        World pose ``(x, y, yaw)`` of the lower-left corner of cell (0, 0), metres and radians.
    unknown_blocks : bool
        Whether unknown cells stop rays (they do in ``grid`` when True).
    grid : rangelib.OccupancyGrid
        What ray casting sees: ``occupied`` (or ``occupied | unknown`` when ``unknown_blocks``).
    """

    occupied: np.ndarray
    free: np.ndarray
    unknown: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    unknown_blocks: bool = True
    grid: rangelib.OccupancyGrid = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        occupied, free, unknown = (np.asarray(a, dtype=bool) for a in (self.occupied, self.free, self.unknown))
        if occupied.ndim != 2 or occupied.size == 0:
            raise ValueError(f"a map needs a non-empty 2D grid, got shape {occupied.shape}")
        if free.shape != occupied.shape or unknown.shape != occupied.shape:
            raise ValueError("occupied, free and unknown masks must have the same shape")
        if np.any(occupied.astype(int) + free + unknown != 1):
            raise ValueError("every cell must be exactly one of occupied, free, unknown")
        blocking = occupied | unknown if self.unknown_blocks else occupied
        object.__setattr__(self, "occupied", occupied)
        object.__setattr__(self, "free", free)
        object.__setattr__(self, "unknown", unknown)
        object.__setattr__(self, "origin", tuple(float(v) for v in self.origin))
        object.__setattr__(self, "grid", rangelib.OccupancyGrid(blocking, float(self.resolution), self.origin))

    def __reduce__(self) -> tuple:
        """Pickle the masks and geometry; the ray-casting grid is rebuilt from them (it does not pickle)."""
        return type(self), (self.occupied, self.free, self.unknown, self.resolution, self.origin, self.unknown_blocks)

    @classmethod
    def from_occupancy(
        cls,
        occupied: np.ndarray,
        resolution: float,
        origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
        unknown: np.ndarray | None = None,
        unknown_blocks: bool = True,
    ) -> "Map":
        """Map from an occupancy mask (and optionally an unknown mask); every other cell is free.

        Parameters
        ----------
        occupied : array_like, shape (H, W), bool
        resolution : float
            Metres per cell.
        origin : (float, float, float)
            World pose of the lower-left corner, metres and radians.
        unknown : array_like, shape (H, W), bool, optional
            Unknown cells (not occupied); none by default.
        unknown_blocks : bool
            Whether unknown cells stop rays.
        """
        occupied = np.asarray(occupied, dtype=bool)
        unknown = np.zeros_like(occupied) if unknown is None else np.asarray(unknown, dtype=bool) & ~occupied
        return cls(occupied, ~occupied & ~unknown, unknown, resolution, origin, unknown_blocks)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W): rows, columns."""
        return self.occupied.shape

    def world_to_cell(self, points: np.ndarray) -> np.ndarray:
        """World ``(x, y)`` (metres), shape (N, 2) or (2,) -> continuous cell ``(u, v)``.

        The point lies in cell ``(row, col) = (floor(v), floor(u))``.
        """
        return self.grid.world_to_cell(points)

    def cell_to_world(self, cells: np.ndarray) -> np.ndarray:
        """Continuous cell ``(u, v)``, shape (N, 2) or (2,) -> world ``(x, y)``, metres."""
        return self.grid.cell_to_world(cells)

    def cell_index(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Integer cell of each world point.

        Parameters
        ----------
        points : array_like, shape (N, 2)
            World ``(x, y)``, metres.

        Returns
        -------
        rows, cols : ndarray, shape (N,), int
            Cell indices (clipped into the grid).
        inside : ndarray, shape (N,), bool
            Whether the point lies inside the grid.
        """
        uv = np.floor(self.world_to_cell(np.asarray(points, dtype=float).reshape(-1, 2)))
        h, w = self.shape
        with np.errstate(invalid="ignore"):
            inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        cols = np.clip(np.nan_to_num(uv[:, 0]), 0, w - 1).astype(np.intp)
        rows = np.clip(np.nan_to_num(uv[:, 1]), 0, h - 1).astype(np.intp)
        return rows, cols, inside

    def is_free(self, points: np.ndarray) -> np.ndarray:
        """Whether each world point (N, 2), metres, lies in a free cell of the map -> (N,) bool."""
        rows, cols, inside = self.cell_index(points)
        return inside & self.free[rows, cols]
