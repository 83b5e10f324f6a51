"""Plots: the map lands in world coordinates (also with a rotated origin); run pictures are written."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from localizer.core.grid_map import Map
from localizer.plots import draw_map, known_extent, plot_run


def _pixel(fig, ax, xy: tuple[float, float]) -> np.ndarray:
    """RGB of the rendered figure at world point ``xy``."""
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    px, py = ax.transData.transform(xy)
    return rgba[rgba.shape[0] - int(round(py)), int(round(px)), :3]


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (5.0, -2.0, math.pi / 2), (-3.0, 4.0, 3.14)])
def test_draw_map_world_coordinates(origin: tuple[float, float, float]) -> None:
    # A 20 x 40 grid at 0.5 m with one occupied 4 x 4 block at rows 2..5, cols 30..33.
    occupied = np.zeros((20, 40), dtype=bool)
    occupied[2:6, 30:34] = True
    unknown = np.zeros_like(occupied)
    unknown[15:, :5] = True
    map = Map.from_occupancy(occupied, 0.5, origin, unknown=unknown)
    block_centre = map.cell_to_world(np.array([32.0, 4.0]))  # (u, v) = (col, row) in cells
    unknown_centre = map.cell_to_world(np.array([2.5, 17.5]))
    free_point = map.cell_to_world(np.array([10.0, 10.0]))
    fig, ax = plt.subplots(figsize=(6, 6), dpi=100)
    try:
        draw_map(ax, map)
        assert _pixel(fig, ax, tuple(block_centre)).max() < 60  # black
        assert _pixel(fig, ax, tuple(free_point)).min() > 240  # white
        grey = _pixel(fig, ax, tuple(unknown_centre))
        assert 150 < grey.min() and grey.max() < 240
        xmin, xmax, ymin, ymax = known_extent(map)
        corners = map.cell_to_world(np.array([[0.0, 0.0], [40.0, 0.0], [40.0, 20.0], [0.0, 20.0]]))
        assert xmin == pytest.approx(corners[:, 0].min()) and ymax == pytest.approx(corners[:, 1].max())
    finally:
        plt.close(fig)


def test_plot_run_writes_png(tmp_path: Path) -> None:
    occupied = np.zeros((50, 60), dtype=bool)
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    map = Map.from_occupancy(occupied, 0.1, (1.0, 2.0, 0.3))
    rng = np.random.default_rng(0)
    trajectory = np.column_stack([np.linspace(2, 5, 30), np.linspace(3, 5, 30), np.zeros(30)])
    particles = rng.normal([5, 5, 0], 0.1, size=(8000, 3))
    path = plot_run(tmp_path / "t.png", map, trajectory, particles, rng.uniform(2, 6, (50, 2)), title="x")
    image = np.asarray(Image.open(path))
    assert image.shape[0] > 500 and image.shape[1] > 500
    assert len(np.unique(image.reshape(-1, image.shape[2]), axis=0)) > 10  # something was drawn
