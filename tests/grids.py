"""Occupancy grids for the tests."""

from __future__ import annotations

import numpy as np


def walled_blocks(shape: tuple[int, int], seed: int, blocks: int, largest: int) -> np.ndarray:
    """A room (H, W), bool: a wall around the border and ``blocks`` random blocks of 1 to
    ``largest - 1`` cells a side, placed by ``seed``."""
    rng = np.random.default_rng(seed)
    occ = np.zeros(shape, bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for _ in range(blocks):
        r, c = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        occ[r : r + rng.integers(1, largest), c : c + rng.integers(1, largest)] = True
    return occ
