"""Checks that a record stream can belong to a map, made as the replay streams it (wrong map, bad log)."""

from __future__ import annotations

import numpy as np

from localizer.core.grid_map import Map
from localizer.errors import LocalizerError
from localizer.io.records import Scan


def free_space_diameter(map: Map) -> float:
    """Diagonal of the bounding box of the map's free cells, metres (0 with no free cell)."""
    rows, cols = np.nonzero(map.free)
    if rows.size == 0:
        return 0.0
    return float(np.hypot(np.ptp(rows) + 1, np.ptp(cols) + 1) * map.resolution)


class FitChecks:
    """Checks that a record stream can belong to a map, made as it streams by.

    Raises LocalizerError naming the record when the first scan sees walls farther than the
    map's free space is wide, the odometry spans more than it, or a scan has another beam count
    than the first.
    """

    # Slack for odometry drift and the robot's size, metres.
    EXTENT_SLACK = 2.0

    def __init__(self, map: Map):
        self.diameter = free_space_diameter(map)
        self.low = np.full(2, np.inf)
        self.high = np.full(2, -np.inf)
        self.beams: int | None = None

    def odometry(self, pose: np.ndarray, source: str) -> None:
        self.low = np.minimum(self.low, pose[:2])
        self.high = np.maximum(self.high, pose[:2])
        span = float((self.high - self.low).max())
        if span > self.diameter + self.EXTENT_SLACK:
            raise LocalizerError(
                f"{source}: the log's odometry spans {span:.1f} m but the map's free space is only "
                f"{self.diameter:.1f} m across: wrong map (or its resolution)?"
            )

    def scan(self, scan: Scan) -> None:
        if self.beams is None:
            self.beams = len(scan.ranges)
            hits = scan.ranges[scan.ranges < scan.range_max]
            if hits.size and float(np.median(hits)) > self.diameter:
                raise LocalizerError(
                    f"{scan.source}: the first scan sees walls {np.median(hits):.1f} m away (median) but the map's "
                    f"free space is only {self.diameter:.1f} m across: wrong map (or its resolution)?"
                )
        elif len(scan.ranges) != self.beams:
            raise LocalizerError(f"{scan.source}: a scan has {len(scan.ranges)} ranges, the first had {self.beams}")
