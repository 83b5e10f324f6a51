"""Plots of maps and runs in the world frame (metres), drawn with matplotlib's Agg backend."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")  # files only: no display needed, and the same output everywhere

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.transforms import Affine2D  # noqa: E402

from localizer.core.grid_map import Map  # noqa: E402

if TYPE_CHECKING:
    from localizer.eval.evaluate import Evaluation
    from localizer.replay import ReplayResult

# Cell classes as drawn: free white, unknown light grey, occupied black.
_FREE, _UNKNOWN, _OCCUPIED = 0, 1, 2
_MAP_COLOURS = ListedColormap(["white", "#d0d0d0", "black"])
# Margin around the known part of the map when framing it, metres.
_FRAME_MARGIN = 1.0


def map_to_world(map: Map) -> Affine2D:
    """The transform from the grid frame (metres from cell (0, 0)'s corner) to the world frame."""
    x, y, yaw = map.origin
    return Affine2D().rotate(yaw).translate(x, y)


def known_extent(map: Map) -> tuple[float, float, float, float]:
    """World bounding box ``(xmin, xmax, ymin, ymax)`` of the map's free and occupied cells.

    Falls back to the whole grid when nothing is known.
    """
    rows, cols = np.nonzero(~map.unknown)
    if rows.size == 0:
        rows, cols = np.array([0, map.shape[0] - 1]), np.array([0, map.shape[1] - 1])
    r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    corners = np.array([[c0, r0], [c1, r0], [c1, r1], [c0, r1]], dtype=float) * map.resolution
    world = map_to_world(map).transform(corners)
    return world[:, 0].min(), world[:, 0].max(), world[:, 1].min(), world[:, 1].max()


def draw_map(ax: Axes, map: Map, *, frame: bool = True) -> None:
    """Draw ``map`` on ``ax`` in world coordinates (metres), rotated by its origin's yaw.

    Parameters
    ----------
    ax : matplotlib Axes
    map : Map
    frame : bool
        Set the axes limits to the known part of the map (plus a margin) and equal aspect.
    """
    classes = np.full(map.shape, _FREE, dtype=np.uint8)
    classes[map.unknown] = _UNKNOWN
    classes[map.occupied] = _OCCUPIED
    h, w = map.shape
    # Cell (r, c) covers [c, c+1] x [r, r+1] cells in the grid frame; the grid frame is placed in
    # the world by the origin (a rotation, then a translation).
    image = ax.imshow(
        classes,
        cmap=_MAP_COLOURS,
        vmin=0,
        vmax=2,
        origin="lower",
        extent=(0.0, w * map.resolution, 0.0, h * map.resolution),
        interpolation="nearest",
        zorder=0,
    )
    image.set_transform(map_to_world(map) + ax.transData)
    if frame:
        xmin, xmax, ymin, ymax = known_extent(map)
        ax.set_xlim(xmin - _FRAME_MARGIN, xmax + _FRAME_MARGIN)
        ax.set_ylim(ymin - _FRAME_MARGIN, ymax + _FRAME_MARGIN)
        ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_pose(ax: Axes, pose: np.ndarray, *, length: float = 0.6, colour: str = "tab:red") -> None:
    """An arrow at ``pose`` ``(x, y, theta)`` pointing along its heading, ``length`` metres."""
    x, y, theta = pose
    ax.annotate(
        "",
        xy=(x + length * np.cos(theta), y + length * np.sin(theta)),
        xytext=(x, y),
        arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.5),
        zorder=5,
    )


def _save(fig: plt.Figure, path: Path, *, layout: bool = True) -> Path:
    """Lay out ``fig`` (unless it is laid out already) and write it to ``path`` atomically
    (complete or not at all), creating its folder; returns ``path``."""
    from localizer.outputs import atomic_path

    if layout:
        fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temporary:
        fig.savefig(temporary)
    return path


# Layout of a map figure, inches: the longer side of the map panel, and the margins around it
# (labels on the left and bottom, the title on top, one row of the legend below).
_PANEL_INCHES = 9.0
_LEFT, _RIGHT, _TOP, _BOTTOM, _LEGEND_ROW = 0.8, 0.25, 0.45, 0.55, 0.3
_LEGEND_COLUMN = 2.4


def map_figure(map: Map, legend_entries: int, *, dpi: int = 110) -> tuple[plt.Figure, Axes]:
    """A figure whose map panel has the aspect of the map's known part (no empty bands), with
    room for a legend of ``legend_entries`` below it (outside the map).

    Returns
    -------
    fig, ax
        The map is drawn on ``ax`` (framed, equal aspect); the caller adds the legend with
        :func:`legend_below`.
    """
    xmin, xmax, ymin, ymax = known_extent(map)
    width, height = xmax - xmin + 2 * _FRAME_MARGIN, ymax - ymin + 2 * _FRAME_MARGIN
    scale = _PANEL_INCHES / max(width, height)
    panel_w, panel_h = width * scale, height * scale
    fig_w = max(panel_w + _LEFT + _RIGHT, 4.0)
    columns = max(1, min(legend_entries, int(fig_w // _LEGEND_COLUMN)))
    rows = -(-legend_entries // columns) if legend_entries else 0
    bottom = _BOTTOM + rows * _LEGEND_ROW
    fig_h = panel_h + bottom + _TOP
    fig = plt.figure(figsize=(fig_w, fig_h), dpi=dpi)
    left = (fig_w - panel_w - _LEFT - _RIGHT) / 2 + _LEFT
    ax = fig.add_axes((left / fig_w, bottom / fig_h, panel_w / fig_w, panel_h / fig_h))
    draw_map(ax, map)
    fig._legend_columns = columns  # type: ignore[attr-defined]
    fig._legend_top = (rows * _LEGEND_ROW + 0.1) / fig_h  # type: ignore[attr-defined]
    return fig, ax


def legend_below(fig: plt.Figure, ax: Axes, extra: list | None = None) -> None:
    """The legend of ``ax``'s labelled artists (and ``extra`` handles) in the band below the map."""
    handles, labels = ax.get_legend_handles_labels()
    for handle in extra or []:
        handles.append(handle)
        labels.append(handle.get_label())
    if handles:
        fig.legend(handles, labels, loc="upper center", ncol=getattr(fig, "_legend_columns", 3), frameon=False,
                   markerscale=3.0, bbox_to_anchor=(getattr(fig, "_legend_x", 0.5), getattr(fig, "_legend_top", 0.1)))


def _pose_handle(colour: str, label: str) -> Line2D:
    """A legend entry for the arrows of :func:`draw_pose`."""
    return Line2D([], [], color=colour, marker=">", markersize=3, lw=1.5, label=label)


def plot_run(
    path: str | Path,
    map: Map,
    trajectory: np.ndarray,
    particles: np.ndarray,
    scan_points: np.ndarray | None = None,
    *,
    estimate: np.ndarray | None = None,
    converged_from: int | None = 0,
    lost: list[tuple[int, int | None]] | None = None,
    weights: np.ndarray | None = None,
    truth: np.ndarray | None = None,
    title: str | None = None,
    max_particles: int = 5000,
    seed: int = 0,
) -> Path:
    """Save the picture of a run: map, estimated trajectory, final particle cloud, last scan.

    The figure has the map's aspect and the legend below the map (:func:`map_figure`).

    Parameters
    ----------
    path : path
        The image file (PNG by its suffix).
    map : Map
    trajectory : array_like, shape (T, 3)
        Estimated robot poses in time order, metres and radians.
    particles : array_like, shape (N, 3)
        The final particle cloud (at most ``max_particles`` drawn, picked at random).
    scan_points : array_like, shape (M, 2), optional
        World endpoints of the last scan seen from the final estimate
        (:func:`localizer.core.se2.scan_endpoints`).
    estimate : array_like, shape (3,), optional
        The final estimate, drawn as an arrow (default: the last trajectory pose).
    converged_from : int or None
        Index of the pose where the cloud settled; the poses before it (a multi-modal cloud's
        estimate, which jumps between modes) are drawn faint. None: nothing converged, all faint.
    lost : list of (int, int or None), optional
        Later stretches ``[start, end)`` of poses where the cloud had lost convergence (end None:
        to the last pose), drawn in their own style.
    weights : array_like, shape (N,), optional
        The particles' weights: heavier particles are drawn darker and on top.
    truth : array_like, shape (G, 3), optional
        The ground-truth path, metres.
    title : str, optional
    max_particles : int
        Cap on the particles drawn (keeps the file small).
    seed : int
        Seed of the random choice of drawn particles.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    trajectory = np.asarray(trajectory, dtype=float).reshape(-1, 3)
    particles = np.asarray(particles, dtype=float).reshape(-1, 3)
    weights = np.ones(len(particles)) if weights is None else np.asarray(weights, dtype=float).ravel()
    if len(particles) > max_particles:
        chosen = np.random.default_rng(seed).choice(len(particles), max_particles, replace=False)
        particles, weights = particles[chosen], weights[chosen]
    if estimate is None and len(trajectory):
        estimate = trajectory[-1]
    start = len(trajectory) if converged_from is None else max(0, converged_from)
    entries = (1 + (start > 0) + (start < len(trajectory)) + (truth is not None) + bool(lost) + (scan_points is not None)
               + (estimate is not None))
    fig, ax = map_figure(map, entries)
    try:
        order = np.argsort(weights, kind="stable")
        top = float(weights.max()) if weights.size and weights.max() > 0 else 1.0
        shade = 0.25 + 0.75 * np.clip(weights[order] / top, 0.0, 1.0)
        ax.scatter(particles[order, 0], particles[order, 1], s=4, c=shade, cmap="Blues", vmin=0.0, vmax=1.0, lw=0,
                   zorder=2, label="particles (darker: heavier)")
        if truth is not None:
            truth = np.asarray(truth, dtype=float).reshape(-1, 3)
            ax.plot(truth[:, 0], truth[:, 1], "-", color="tab:purple", lw=3, alpha=0.35, zorder=3, label="ground truth")
        if start > 0:
            before = trajectory[: start + 1]
            ax.plot(before[:, 0], before[:, 1], ":", color="tab:green", lw=0.8, alpha=0.5, zorder=3,
                    label="estimate before convergence")
        if start < len(trajectory):
            after = trajectory[start:]
            ax.plot(after[:, 0], after[:, 1], "-", color="tab:green", lw=1.2, zorder=3, label="estimate")
        for k, (first, end) in enumerate(lost or []):
            stretch = trajectory[max(first - 1, 0): len(trajectory) if end is None else end + 1]
            ax.plot(stretch[:, 0], stretch[:, 1], "-", color="tab:red", lw=1.2, zorder=3,
                    label="estimate while lost" if k == 0 else None)
        if scan_points is not None:
            scan_points = np.asarray(scan_points, dtype=float).reshape(-1, 2)
            ax.scatter(scan_points[:, 0], scan_points[:, 1], s=5, c="tab:orange", lw=0, zorder=4, label="last scan")
        extra = []
        if estimate is not None:
            draw_pose(ax, np.asarray(estimate, dtype=float))
            extra.append(_pose_handle("tab:red", "final estimate"))
        legend_below(fig, ax, extra)
        if title:
            ax.set_title(title)
        return _save(fig, path, layout=False)
    finally:
        plt.close(fig)


# The error figure's time panels, inches: their width, and the gap between them and the map.
_ERRORS_WIDTH, _ERRORS_GAP, _ERRORS_MIN_HEIGHT = 6.0, 1.2, 5.5
_ERRORS_MAP_HEIGHT, _ERRORS_MAP_WIDTH = 5.0, 8.0  # the map panel's height, and its widest


def errors_figure(map: Map | None = None) -> tuple[plt.Figure, Axes | None, Axes, Axes]:
    """The error plot's figure: a map panel with the aspect of the map's known part (no empty
    bands; the trajectories' legend below it) when there is a map, then the position and heading
    panels stacked.

    Returns
    -------
    fig, map_ax, position_ax, heading_ax
        ``map_ax`` is None without a map; with one, the map is drawn on it (framed, equal aspect)
        and the figure is laid out already (save it without ``tight_layout``).
    """
    if map is None:
        fig = plt.figure(figsize=(9, 6), dpi=110)
        grid = fig.add_gridspec(2, 1)
        ax_pos = fig.add_subplot(grid[0, 0])
        return fig, None, ax_pos, fig.add_subplot(grid[1, 0], sharex=ax_pos)
    xmin, xmax, ymin, ymax = known_extent(map)
    aspect = (ymax - ymin + 2 * _FRAME_MARGIN) / (xmax - xmin + 2 * _FRAME_MARGIN)
    panel_h = _ERRORS_MAP_HEIGHT
    panel_w = panel_h / aspect
    if panel_w > _ERRORS_MAP_WIDTH:
        panel_w, panel_h = _ERRORS_MAP_WIDTH, _ERRORS_MAP_WIDTH * aspect
    columns = 2 if panel_w >= 2 * _LEGEND_COLUMN else 1
    rows = 2 // columns
    needed = panel_h + _BOTTOM + rows * _LEGEND_ROW + _TOP
    fig_h = max(needed, _ERRORS_MIN_HEIGHT)  # the time panels need some height; a flat map is centred
    raise_by = (fig_h - needed) / 2
    bottom = raise_by + _BOTTOM + rows * _LEGEND_ROW
    fig_w = _LEFT + panel_w + _ERRORS_GAP + _ERRORS_WIDTH + _RIGHT
    fig = plt.figure(figsize=(fig_w, fig_h), dpi=110)
    ax_map = fig.add_axes((_LEFT / fig_w, bottom / fig_h, panel_w / fig_w, panel_h / fig_h))
    draw_map(ax_map, map)
    fig._legend_columns = columns  # type: ignore[attr-defined]
    fig._legend_top = (raise_by + rows * _LEGEND_ROW + 0.1) / fig_h  # type: ignore[attr-defined]
    fig._legend_x = (_LEFT + panel_w / 2) / fig_w  # type: ignore[attr-defined]
    x0, each = _LEFT + panel_w + _ERRORS_GAP, (fig_h - _TOP - _BOTTOM - 0.3) / 2
    ax_head = fig.add_axes((x0 / fig_w, _BOTTOM / fig_h, _ERRORS_WIDTH / fig_w, each / fig_h))
    ax_pos = fig.add_axes((x0 / fig_w, (_BOTTOM + each + 0.3) / fig_h, _ERRORS_WIDTH / fig_w, each / fig_h),
                          sharex=ax_head)
    ax_pos.tick_params(labelbottom=False)
    return fig, ax_map, ax_pos, ax_head


def plot_errors(path: str | Path, evaluation: "Evaluation", map: Map | None = None, *, title: str | None = None) -> Path:
    """Save the errors of a trajectory over time: position (m, log scale) and heading (deg).

    With ``map``, a first panel shows the true and estimated trajectories on the map, sized to
    the map's aspect (:func:`errors_figure`).

    Parameters
    ----------
    path : path
        The image file (PNG by its suffix).
    evaluation : localizer.evaluate.Evaluation
    map : Map, optional
    title : str, optional

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    t = evaluation.times - evaluation.times[0]
    converged = evaluation.convergence_time
    fig, ax_map, ax_pos, ax_head = errors_figure(map)
    try:
        if ax_map is not None:
            truth, estimate = evaluation.truth, evaluation.estimate
            ax_map.plot(truth[:, 0], truth[:, 1], "-", color="tab:green", lw=4, alpha=0.4, label="ground truth")
            ax_map.plot(estimate[:, 0], estimate[:, 1], "-", color="tab:red", lw=0.8, label="estimate")
            legend_below(fig, ax_map)
        ax_pos.semilogy(t, np.maximum(evaluation.position_error, 1e-4), color="tab:blue", lw=1)
        ax_pos.axhline(evaluation.convergence_threshold, color="grey", ls=":", label=f"{evaluation.convergence_threshold} m")
        ax_pos.set_ylabel("position error (m)")
        ax_head.plot(t, np.rad2deg(np.abs(evaluation.heading_error)), color="tab:orange", lw=1)
        ax_head.set_yscale("symlog", linthresh=1.0)
        ax_head.set_ylabel("heading error (deg)")
        ax_head.set_xlabel("time (s)")
        for ax in (ax_pos, ax_head):
            if converged is not None:
                ax.axvline(converged, color="tab:green", ls="--", lw=1, label=f"converged at {converged:.1f} s")
            ax.grid(True, which="both", alpha=0.3)
        ax_pos.legend(loc="upper right")
        if title:
            fig.suptitle(title)
        return _save(fig, path, layout=ax_map is None)
    finally:
        plt.close(fig)


def plot_replay(path: str | Path, map: Map, result: ReplayResult, *, title: str | None = None,
                truth: np.ndarray | None = None) -> Path:
    """``plot_run`` of a replayed log: the last scan is drawn from the pose estimated at that
    scan (the trajectory's last pose; the filter's own estimate may be some gated scans older).

    Parameters
    ----------
    path : path
        The image file.
    map : Map
    result : localizer.replay.ReplayResult
    title : str, optional
    truth : array_like, shape (G, 3), optional
        The ground-truth path, metres and radians.
    """
    from localizer.core.se2 import scan_endpoints

    last_pose = np.asarray(result.poses[-1], dtype=float)
    scan = None  # a replay of landmarks alone has no scan
    if len(result.ranges) and len(result.angles):
        scan = scan_endpoints(last_pose, result.ranges[-1], result.angles, result.laser_offset, result.max_range)
    return plot_run(path, map, result.poses, result.particles, scan, estimate=last_pose,
                    converged_from=result.converged_scan, lost=result.losses, weights=result.weights,
                    truth=truth, title=title)
