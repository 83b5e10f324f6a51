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


def _run_picture(tmp_path: Path, size: tuple[int, int]) -> tuple[Map, np.ndarray, Path]:
    """A walled map of ``size`` cells at 0.1 m and a run picture of a path across it (no title)."""
    occupied = np.zeros(size, dtype=bool)
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    map = Map.from_occupancy(occupied, 0.1, (0.0, 0.0, 0.0))
    h, w = size
    trajectory = np.column_stack([np.linspace(1, w * 0.1 - 1, 40), np.linspace(1, h * 0.1 - 1, 40), np.zeros(40)])
    particles = np.tile(trajectory[-1], (50, 1))
    path = plot_run(tmp_path / "run.png", map, trajectory, particles, truth=trajectory + [0.0, 0.3, 0.0],
                    converged_from=5, lost=[(10, 15)], weights=np.linspace(0, 1, 50))
    return map, trajectory, path


@pytest.mark.parametrize("size", [(50, 200), (200, 50), (100, 100)])
def test_the_run_picture_has_the_map_aspect_and_the_path_where_its_poses_are(tmp_path: Path, size) -> None:
    from localizer.plots import map_figure

    map, trajectory, path = _run_picture(tmp_path, size)
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    # The map panel: the figure the picture was drawn in, rebuilt (same layout, no title).
    fig, ax = map_figure(map, 6)  # the six legend entries of the picture
    try:
        fig.canvas.draw()
        box = ax.get_window_extent()
        xmin, xmax, ymin, ymax = known_extent(map)
        (left, right), (bottom, top) = ax.get_xlim(), ax.get_ylim()
        assert left < xmin and right > xmax and bottom < ymin and top > ymax  # the whole known map shows
        # Equal scales on both axes and no empty bands: the panel has the shape of its data limits.
        assert box.height / box.width == pytest.approx((top - bottom) / (right - left), rel=0.02)
        assert np.allclose(image.shape[:2], (fig.bbox.height, fig.bbox.width), atol=1)
        # The legend is below the map panel: the band under the panel holds drawn (non-white) text.
        below = image[int(image.shape[0] - box.y0) + 40:, :]
        assert (below.sum(axis=2) < 600).any()
        green = (image[..., 1] > 100) & (image[..., 0] < 80) & (image[..., 2] < 80)
        for x, y, _ in trajectory[20:40:5]:  # after the lost stretch: the green estimate line
            px, py = ax.transData.transform((x, y))
            row, col = int(round(image.shape[0] - py)), int(round(px))
            assert green[row - 3: row + 4, col - 3: col + 4].any(), (x, y)
    finally:
        plt.close(fig)


def test_every_marker_is_in_the_legend(tmp_path: Path) -> None:
    import matplotlib.pyplot as plt_module

    from localizer import plots

    captured = {}
    original = plots.legend_below

    def spy(fig, ax, extra=None):
        captured["labels"] = ax.get_legend_handles_labels()[1] + [h.get_label() for h in extra or []]
        original(fig, ax, extra)

    plots.legend_below = spy
    try:
        _run_picture(tmp_path, (50, 80))
    finally:
        plots.legend_below = original
        plt_module.close("all")
    assert set(captured["labels"]) == {"particles (darker: heavier)", "ground truth", "estimate before convergence",
                                       "estimate", "estimate while lost", "final estimate"}


@pytest.mark.parametrize("size, origin", [((50, 200), (0.0, 0.0, 0.0)), ((200, 50), (3.0, -1.0, 0.0)),
                                          ((120, 90), (1.0, 2.0, 0.5))])
def test_the_error_picture_has_a_map_panel_of_the_map_aspect_and_the_paths_on_it(tmp_path: Path, size, origin) -> None:
    from localizer.eval.evaluate import evaluate
    from localizer.plots import _FRAME_MARGIN, errors_figure, plot_errors

    h, w = size
    occupied = np.zeros(size, dtype=bool)
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    unknown = np.zeros(size, dtype=bool)
    unknown[:, : w // 4] = True  # a quarter of the grid unknown: the panel frames the known part only
    occupied[:, : w // 4] = False
    map = Map.from_occupancy(occupied, 0.1, origin, unknown=unknown)
    uv = np.column_stack([np.linspace(w * 0.3, w * 0.9, 60), np.linspace(h * 0.1, h * 0.9, 60)])
    xy = map.cell_to_world(uv)
    times = np.arange(60) * 0.1
    truth = np.column_stack([xy, np.zeros(60)])
    estimate = truth + [0.05, 0.0, 0.01]
    path = plot_errors(tmp_path / "errors.png", evaluate(times, truth, times, estimate), map, title="t")
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    fig, ax, ax_pos, ax_head = errors_figure(map)  # the same layout, rebuilt
    try:
        fig.canvas.draw()
        box = ax.get_window_extent()
        xmin, xmax, ymin, ymax = known_extent(map)
        assert ax.get_xlim() == pytest.approx((xmin - _FRAME_MARGIN, xmax + _FRAME_MARGIN))
        assert ax.get_ylim() == pytest.approx((ymin - _FRAME_MARGIN, ymax + _FRAME_MARGIN))
        data_aspect = (ymax - ymin + 2 * _FRAME_MARGIN) / (xmax - xmin + 2 * _FRAME_MARGIN)
        assert box.height / box.width == pytest.approx(data_aspect, rel=0.02)
        # The panel was laid out at that aspect: equal aspect did not have to shrink it (no bands).
        assert ax.get_position().bounds == pytest.approx(ax.get_position(original=True).bounds, rel=1e-3)
        assert box.x1 < ax_pos.get_window_extent().x0 and box.x1 < ax_head.get_window_extent().x0
        assert np.allclose(image.shape[:2], (fig.bbox.height, fig.bbox.width), atol=1)
        red = (image[..., 0] > image[..., 1] + 60) & (image[..., 0] > image[..., 2] + 60)  # over the green too
        for x, y in xy[5:55:10]:  # the estimate where its poses are
            px, py = ax.transData.transform((x + 0.05, y))
            row, col = int(round(image.shape[0] - py)), int(round(px))
            assert red[row - 3: row + 4, col - 3: col + 4].any(), (x, y)
        below = image[int(image.shape[0] - box.y0) + 35:, : int(box.x1)]
        assert (below.sum(axis=2) < 600).any()  # the legend, under the map panel
    finally:
        plt.close(fig)
