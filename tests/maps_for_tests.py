"""Shared data paths and small grids for the rangelib tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

import rangelib

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CDDT_MAPS = DATA / "cddt-maps"


def image_grid(path: Path, resolution: float, origin=(0.0, 0.0, 0.0)) -> rangelib.OccupancyGrid:
    """Grid of a benchmark image: dark pixels occupied, top image row = largest y."""
    grey = np.asarray(Image.open(path).convert("L"))
    return rangelib.OccupancyGrid(np.flipud(grey < 128), resolution, origin)


def random_poses(grid: rangelib.OccupancyGrid, n: int, rng: np.random.Generator, margin: float = 0.1) -> np.ndarray:
    """Uniform poses over the grid's world rectangle grown by ``margin`` of its size each side.

    Returns
    -------
    ndarray, shape (n, 3)
        ``(x, y, theta)``, metres and radians, world frame.
    """
    h, w = grid.shape
    uv = np.c_[rng.uniform(-margin * w, (1 + margin) * w, n), rng.uniform(-margin * h, (1 + margin) * h, n)]
    xy = grid.cell_to_world(uv)
    return np.c_[xy, rng.uniform(-np.pi, np.pi, n)]
