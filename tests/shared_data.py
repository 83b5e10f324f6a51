"""Where the shared reference data lies, and small helpers to read it (no file is read on import)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

import rangelib
from localizer.core.casters import EXACT, METHODS
from rangelib.bench import load_image_grid, random_poses as bench_random_poses

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CDDT_MAPS = DATA / "cddt-maps"
#: The exact ray casters of the method registry (their classes).
EXACT_METHODS = [METHODS[name][0] for name in EXACT]


@lru_cache(maxsize=None)
def image_grid(path: Path, resolution: float, origin: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> rangelib.OccupancyGrid:
    """An image map as a grid (dark pixels occupied, top row = largest y), read once per arguments."""
    return load_image_grid(path, resolution, origin)


def random_poses(grid: rangelib.OccupancyGrid, n: int, rng: np.random.Generator, margin: float = 0.1) -> np.ndarray:
    """Uniform poses over the grid's rectangle grown by ``margin`` each side (some from outside)."""
    return bench_random_poses(grid, n, rng, margin)
