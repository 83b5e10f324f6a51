"""Scans at known poses -> a log-odds grid -> a trinary map (the C++ kernel does the work).

:class:`MapBuilder` holds a :class:`rangelib.LogOddsGrid` over a rectangle of the world and
integrates scans at map-frame robot poses (each scan's laser mount and limits from its record);
:func:`build_map` does it for a whole set of scans in one batch, so the result is the book's sum
of evidence, clamped once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rangelib

from localizer.core.grid_map import Map
from localizer.core.se2 import laser_poses
from localizer.errors import LocalizerError
from localizer.io.maps import classify
from localizer.io.records import Scan
from localizer.mapping.config import MappingConfig
from localizer.mapping.poses import PosedScans

# A map this many cells or more is refused: 4 bytes a cell, and 12 more per thread while integrating.
MAX_CELLS = 100_000_000


def _readings(scan: Scan) -> np.ndarray:
    """A scan's ranges (K,) with the readings below ``range_min`` (or not positive) as NaN."""
    ranges = np.asarray(scan.ranges, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where((ranges >= scan.range_min) & (ranges > 0), ranges, np.nan)


def scan_extent(posed: PosedScans, margin: float = 1.0) -> tuple[float, float, float, float]:
    """The rectangle ``(x0, y0, x1, y1)`` (metres, map frame) of the lasers and their hits, grown by ``margin``."""
    points = []
    for scan, pose in zip(posed.scans, posed.poses):
        laser = laser_poses(pose[None, :], scan.laser_pose)[0]
        ranges = _readings(scan)
        hit = np.isfinite(ranges) & (ranges < scan.range_max)
        heading = laser[2] + np.asarray(scan.angles, dtype=float)[hit]
        points.append(laser[None, :2])
        points.append(laser[:2] + ranges[hit, None] * np.column_stack([np.cos(heading), np.sin(heading)]))
    if not points:
        raise LocalizerError("no scans to map")
    xy = np.vstack(points)
    lo, hi = xy.min(axis=0) - margin, xy.max(axis=0) + margin
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


class MapBuilder:
    """A log-odds occupancy grid over a world rectangle, fed scans at known robot poses.

    Parameters
    ----------
    extent : (float, float, float, float)
        ``(x0, y0, x1, y1)``, metres, map frame: the grid's origin is ``(x0, y0, 0)`` and it has
        ``ceil((x1 - x0) / resolution)`` columns, ``ceil((y1 - y0) / resolution)`` rows.
    config : MappingConfig
    """

    def __init__(self, extent: Sequence[float], config: MappingConfig = MappingConfig()) -> None:
        x0, y0, x1, y1 = (float(v) for v in extent)
        if not all(np.isfinite([x0, y0, x1, y1])) or not (x1 > x0 and y1 > y0):
            raise LocalizerError(f"the extent must be finite with x1 > x0 and y1 > y0, got {tuple(extent)}")
        res = config.resolution
        # Snapped to the resolution, so that the cells of maps of one frame line up.
        # (A rectangle on cell edges stays on them despite rounding: -1 / 0.05 is -20.000000000000004.)
        c0, r0 = np.floor(x0 / res + 1e-9), np.floor(y0 / res + 1e-9)
        width, height = int(np.ceil(x1 / res - 1e-9) - c0), int(np.ceil(y1 / res - 1e-9) - r0)
        if width * height >= MAX_CELLS:
            raise LocalizerError(f"a map of {height} x {width} cells of {res} m is too large; "
                                 "give a smaller --extent or a coarser --resolution")
        self.config = config
        self.grid = rangelib.LogOddsGrid((height, width), res, (c0 * res, r0 * res, 0.0), **config.kernel_params())

    @property
    def logodds(self) -> np.ndarray:
        """The log-odds, shape (H, W), float32 (a view: it changes as scans are added)."""
        return self.grid.logodds

    def occupancy(self) -> np.ndarray:
        """Probability of each cell being occupied, shape (H, W), float64."""
        return 1.0 - 1.0 / (1.0 + np.exp(self.logodds.astype(float)))

    def seen(self) -> np.ndarray:
        """Cells some scan updated (their log-odds is no longer the prior), shape (H, W), bool."""
        return self.logodds != np.float32(self.config.l_0)

    def add(self, posed: PosedScans) -> None:
        """Integrate scans: one kernel call per run of consecutive scans of the same laser geometry."""
        start = 0
        scans = posed.scans
        while start < len(scans):
            first = scans[start]
            end = start + 1
            while end < len(scans) and _same_laser(scans[end], first):
                end += 1
            lasers = laser_poses(posed.poses[start:end], first.laser_pose)
            ranges = np.array([_readings(s) for s in scans[start:end]])
            self.grid.integrate(np.ascontiguousarray(lasers), np.asarray(first.angles, dtype=float), ranges,
                                float(first.range_max), threads=self.config.threads)
            start = end

    def to_map(self, unknown_blocks: bool = True) -> Map:
        """The trinary map: occupied / free / unknown by the configuration's thresholds."""
        occupied, free, unknown = classify(self.occupancy(), self.config.occupied_thresh, self.config.free_thresh)
        return Map(occupied, free, unknown, self.grid.resolution, self.grid.origin, unknown_blocks)


def _same_laser(a: Scan, b: Scan) -> bool:
    return (a.range_max == b.range_max and np.array_equal(a.laser_pose, b.laser_pose)
            and np.array_equal(a.angles, b.angles))


def build_map(posed: PosedScans, config: MappingConfig = MappingConfig(),
              extent: Sequence[float] | None = None) -> MapBuilder:
    """A map from scans at known poses, integrated in one batch.

    Parameters
    ----------
    posed : PosedScans
    config : MappingConfig
    extent : (x0, y0, x1, y1), optional
        Metres; by default :func:`scan_extent` with ``config.margin``.
    """
    builder = MapBuilder(scan_extent(posed, config.margin) if extent is None else extent, config)
    builder.add(posed)
    return builder
