"""Shared data paths and small grids for the rangelib tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import rangelib
from rangelib.bench import load_image_grid, random_poses as bench_random_poses

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CDDT_MAPS = DATA / "cddt-maps"


image_grid = load_image_grid  # dark pixels occupied, top image row = largest y


def random_poses(grid: rangelib.OccupancyGrid, n: int, rng: np.random.Generator, margin: float = 0.1) -> np.ndarray:
    """Uniform poses over the grid's rectangle grown by ``margin`` each side (some from outside)."""
    return bench_random_poses(grid, n, rng, margin)
