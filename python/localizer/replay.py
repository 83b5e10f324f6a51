"""Replay a recorded log through the particle filter: the loop behind ``localizer run`` and ``demo``.

The log is streamed. Odometry (the pose on every ``O`` and ``L`` line) is accumulated since the
last sensor update; a scan updates the filter, AMCL-style, only once the robot has moved
``update_min_d`` or turned ``update_min_a`` since then (the first scan always updates). An update
first moves the particles by the whole odometry increment since the last update
(``relative(odom_at_last_update, odom_now)``, the composition of every increment in between) and
then weighs them by the scan. Applying the motion noise once per update, not once per odometry
line, keeps the noise independent of the odometry rate, as AMCL does. A scan that does not update
gets the last estimate moved by that increment (dead reckoning).

Every scan's estimate is written to a TUM trajectory as it goes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from localizer.errors import LocalizerError
from localizer.estimate import Estimate
from localizer.logs import CMU_LASER, Laser, LaserLayout, read_cmu_log
from localizer.maps import Map
from localizer.motion_model import compose, relative
from localizer.trajectory import TumWriter

if TYPE_CHECKING:
    from localizer.filter import FilterConfig, ParticleFilter

# How far the log's laser pose (from the L lines) may be from the configured laser offset, metres:
# the CMU logs interpolate both poses, so they agree to a few millimetres.
LASER_OFFSET_TOLERANCE = 0.05


@dataclass(frozen=True)
class Convergence:
    """When a cloud counts as converged: one tight, dominant cluster.

    Attributes
    ----------
    position_std : float
        Largest standard deviation of the estimate's x-y covariance, metres.
    heading_std : float
        Standard deviation of its heading, radians.
    min_weight : float
        Share of the total weight in the estimate's cluster.
    """

    position_std: float = 0.5
    heading_std: float = float(np.deg2rad(10.0))
    min_weight: float = 0.9

    def spread(self, estimate: Estimate) -> tuple[float, float]:
        """(position std m, heading std rad) of an estimate's covariance."""
        cov = estimate.covariance
        position = float(np.sqrt(max(np.linalg.eigvalsh(cov[:2, :2]).max(), 0.0)))
        return position, float(np.sqrt(max(cov[2, 2], 0.0)))

    def holds(self, estimate: Estimate) -> bool:
        position, heading = self.spread(estimate)
        return position < self.position_std and heading < self.heading_std and estimate.weight >= self.min_weight


@dataclass
class ReplayStep:
    """What the loop hands ``on_scan`` after each scan.

    Attributes
    ----------
    index : int
        Scan index, from 0.
    scan : Laser
        The record.
    updated : bool
        Whether the filter was updated with it (else the pose is dead-reckoned).
    pose : ndarray, shape (3,)
        Estimated robot pose at the scan's time, metres and radians.
    angles : ndarray, shape (K,)
        Beam angles relative to the laser heading, radians.
    filter : ParticleFilter
        The filter after the scan (read only).
    """

    index: int
    scan: Laser
    updated: bool
    pose: np.ndarray
    angles: np.ndarray
    filter: "ParticleFilter"


@dataclass
class ReplayResult:
    """The outcome of a replay.

    Attributes
    ----------
    times : ndarray, shape (S,)
        Scan timestamps, seconds.
    poses : ndarray, shape (S, 3)
        Estimated robot poses at the scans, map frame, metres and radians.
    updated : ndarray, shape (S,), bool
        Which scans updated the filter.
    spreads : ndarray, shape (S, 2)
        Position std (m) and heading std (rad) of the estimate after each scan.
    cluster_weights : ndarray, shape (S,)
        Share of the weight in the estimate's cluster after each scan.
    ranges : ndarray, shape (S, K), float32
        The scans' readings, metres (for fit measurements and plots).
    angles : ndarray, shape (K,)
        Beam angles relative to the laser heading, radians.
    laser_offset : ndarray, shape (3,)
        Laser pose in the robot frame used by the filter.
    max_range : float
        The laser's saturation range: readings at or above it hit nothing, metres.
    update_seconds : ndarray, shape (U,)
        Wall time of each sensor update (motion, weighing, resampling, estimate), seconds.
    converged_scan : int or None
        First scan index from which the convergence test held through the end of the log.
    first_converged_scan : int or None
        First scan index at which the convergence test held at all.
    estimate : Estimate
        The final estimate.
    particles : ndarray, shape (N, 3)
    weights : ndarray, shape (N,)
        The final cloud.
    odometry_records, bad_lines, weight_resets : int, list of int, int
    wall_seconds : float
        Time of the whole replay, from opening the log to the last scan.
    """

    times: np.ndarray
    poses: np.ndarray
    updated: np.ndarray
    spreads: np.ndarray
    cluster_weights: np.ndarray
    ranges: np.ndarray
    angles: np.ndarray
    laser_offset: np.ndarray
    max_range: float
    update_seconds: np.ndarray
    converged_scan: int | None
    first_converged_scan: int | None
    estimate: Estimate
    particles: np.ndarray
    weights: np.ndarray
    odometry_records: int
    bad_lines: list[int] = field(default_factory=list)
    weight_resets: int = 0
    wall_seconds: float = 0.0

    @property
    def scans(self) -> int:
        return len(self.times)

    @property
    def converged(self) -> bool:
        return self.converged_scan is not None

    def summary(self) -> dict:
        """The run's figures as plain JSON types (without the parameters)."""
        seconds = self.update_seconds
        timing = {
            "median": float(np.median(seconds)) if seconds.size else None,
            "p95": float(np.percentile(seconds, 95)) if seconds.size else None,
            "max": float(seconds.max()) if seconds.size else None,
        }
        return {
            "scans": self.scans,
            "updates": int(self.updated.sum()),
            "odometry_records": self.odometry_records,
            "bad_lines_skipped": len(self.bad_lines),
            "final_particles": int(len(self.particles)),
            "wall_seconds": self.wall_seconds,
            "update_seconds": timing,
            "updates_per_second": float(seconds.size / seconds.sum()) if seconds.sum() > 0 else None,
            "converged": self.converged,
            "converged_scan": self.converged_scan,
            "first_converged_scan": self.first_converged_scan,
            "converged_time": float(self.times[self.converged_scan]) if self.converged else None,
            "weight_resets": self.weight_resets,
            "final_estimate": {
                "pose": [float(v) for v in self.estimate.pose],
                "covariance": np.asarray(self.estimate.covariance, dtype=float).tolist(),
                "cluster_weight": float(self.estimate.weight),
            },
        }


def free_space_diameter(map: Map) -> float:
    """Diagonal of the bounding box of the map's free cells, metres (0 with no free cell)."""
    rows, cols = np.nonzero(map.free)
    if rows.size == 0:
        return 0.0
    return float(np.hypot(np.ptp(rows) + 1, np.ptp(cols) + 1) * map.resolution)


class _FitChecks:
    """Checks that a log can belong to a map and laser, made as the log streams by.

    Raises LocalizerError naming the log line when a scan has the wrong number of beams, the
    log's laser sits elsewhere on the robot than the configuration says, the first scan sees
    walls farther than the map's free space is wide, or the odometry spans more than it.
    """

    # Slack for odometry drift and the robot's size, metres.
    EXTENT_SLACK = 2.0

    def __init__(self, path: Path, map: Map, laser: LaserLayout, laser_offset: np.ndarray):
        self.path, self.laser, self.laser_offset = path, laser, laser_offset
        self.diameter = free_space_diameter(map)
        self.low = np.full(2, np.inf)
        self.high = np.full(2, -np.inf)
        self.scans = 0

    def odometry(self, pose: np.ndarray, line: int) -> None:
        self.low = np.minimum(self.low, pose[:2])
        self.high = np.maximum(self.high, pose[:2])
        span = float((self.high - self.low).max())
        if span > self.diameter + self.EXTENT_SLACK:
            raise LocalizerError(
                f"{self.path}:{line}: the log's odometry spans {span:.1f} m but the map's free space is only "
                f"{self.diameter:.1f} m across: wrong map (or its resolution)?"
            )

    def scan(self, scan: Laser) -> None:
        where = f"{self.path}:{scan.line}"
        if len(scan.ranges) != self.laser.beams:
            raise LocalizerError(
                f"{where}: a scan has {len(scan.ranges)} ranges but the laser has {self.laser.beams} beams"
            )
        if self.scans == 0:
            seen = relative(scan.pose, scan.laser_pose)
            if np.hypot(*(seen[:2] - self.laser_offset[:2])) > LASER_OFFSET_TOLERANCE:
                raise LocalizerError(
                    f"{where}: the log's laser sits at ({seen[0]:.3f}, {seen[1]:.3f}) m on the robot but the "
                    f"configuration's laser_offset is ({self.laser_offset[0]:.3f}, {self.laser_offset[1]:.3f}) m"
                )
            hits = scan.ranges[scan.ranges < self.laser.max_range]
            if hits.size and float(np.median(hits)) > self.diameter:
                raise LocalizerError(
                    f"{where}: the first scan sees walls {np.median(hits):.1f} m away (median) but the map's "
                    f"free space is only {self.diameter:.1f} m across: wrong map (or its resolution)?"
                )
        self.scans += 1


def replay_log(
    map: Map,
    log_path: str | Path,
    config: "FilterConfig",
    *,
    laser: LaserLayout = CMU_LASER,
    initial_pose: np.ndarray | None = None,
    initial_covariance: np.ndarray | None = None,
    tum_path: str | Path | None = None,
    skip_bad_lines: bool = False,
    convergence: Convergence = Convergence(),
    on_scan: Callable[[ReplayStep], None] | None = None,
) -> ReplayResult:
    """Localize the robot of a CMU log in ``map``.

    Parameters
    ----------
    map : Map
    log_path : path
        CMU log, plain or gzipped (:func:`localizer.logs.read_cmu_log`).
    config : FilterConfig
        Filter parameters; ``laser_offset``, ``max_range``, ``update_min_d`` (m) and
        ``update_min_a`` (rad) are also read here.
    laser : LaserLayout
        Beam count, angles and saturation range of the log's scans; the filter uses
        ``config.laser_offset`` (checked against the log's laser poses).
    initial_pose : array_like, shape (3,), optional
        Start from a Gaussian around this pose (``initial_covariance``, or the config's sigmas);
        without it, global localization (uniform over free space).
    tum_path : path, optional
        Write each scan's estimate there as it goes (flushed per line).
    skip_bad_lines : bool
        Skip malformed log lines instead of failing.
    convergence : Convergence
        The test of a converged cloud.
    on_scan : callable, optional
        Called with a :class:`ReplayStep` after every scan (progress bars, animation frames).

    Returns
    -------
    ReplayResult

    Raises
    ------
    LocalizerError
        For a missing or malformed log, a log without scans, or one that cannot fit the map or
        the laser (see :class:`_FitChecks`).
    """
    from localizer.filter import ParticleFilter

    log_path = Path(log_path)
    start = time.perf_counter()
    reader = read_cmu_log(log_path, skip_bad_lines=skip_bad_lines)
    pf = ParticleFilter(map, config)
    if initial_pose is None:
        pf.initialize_global()
    else:
        pf.initialize_pose(np.asarray(initial_pose, dtype=float), initial_covariance)
    laser_offset = np.asarray(config.laser_offset, dtype=float)
    checks = _FitChecks(log_path, map, laser, laser_offset)
    angles = laser.angles()

    times: list[float] = []
    poses: list[np.ndarray] = []
    updated: list[bool] = []
    spreads: list[tuple[float, float]] = []
    cluster_weights: list[float] = []
    converged: list[bool] = []
    ranges: list[np.ndarray] = []
    update_seconds: list[float] = []
    odometry_records = 0
    odom_at_update: np.ndarray | None = None  # odometry pose of the last sensor update
    estimate: Estimate | None = None

    writer = TumWriter(tum_path) if tum_path is not None else None
    try:
        if writer is not None:
            writer.__enter__()
        with reader:
            for record in reader:
                checks.odometry(record.pose, record.line)
                if not isinstance(record, Laser):
                    odometry_records += 1
                    continue
                checks.scan(record)
                odom = record.pose
                delta = relative(odom_at_update, odom) if odom_at_update is not None else np.zeros(3)
                gate_open = (
                    estimate is None
                    or np.hypot(delta[0], delta[1]) >= config.update_min_d
                    or abs(delta[2]) >= config.update_min_a
                )
                if gate_open:
                    tick = time.perf_counter()
                    if estimate is not None:
                        pf.predict(delta)
                    pf.update(record.ranges, angles)
                    estimate = pf.estimate()
                    update_seconds.append(time.perf_counter() - tick)
                    odom_at_update = odom
                    pose = np.asarray(estimate.pose, dtype=float)
                else:
                    pose = compose(estimate.pose, delta)
                index = len(times)
                times.append(record.t)
                poses.append(pose)
                updated.append(gate_open)
                spreads.append(convergence.spread(estimate))
                cluster_weights.append(float(estimate.weight))
                converged.append(convergence.holds(estimate))
                ranges.append(record.ranges.astype(np.float32))
                if writer is not None:
                    writer.write(record.t, pose)
                if on_scan is not None:
                    on_scan(ReplayStep(index, record, gate_open, pose, angles, pf))
    finally:
        if writer is not None:
            writer.close()
    if not times:
        raise LocalizerError(f"{log_path}: the log has no laser scans (L lines)")

    holds = np.asarray(converged, dtype=bool)
    failing = np.flatnonzero(~holds)
    converged_scan = int(failing[-1] + 1) if failing.size else 0
    return ReplayResult(
        times=np.asarray(times, dtype=float),
        poses=np.asarray(poses, dtype=float),
        updated=np.asarray(updated, dtype=bool),
        spreads=np.asarray(spreads, dtype=float),
        cluster_weights=np.asarray(cluster_weights, dtype=float),
        ranges=np.asarray(ranges, dtype=np.float32),
        angles=angles,
        laser_offset=laser_offset,
        max_range=float(laser.max_range),
        update_seconds=np.asarray(update_seconds, dtype=float),
        converged_scan=converged_scan if converged_scan < len(times) else None,
        first_converged_scan=int(np.flatnonzero(holds)[0]) if holds.any() else None,
        estimate=estimate,
        particles=np.array(pf.particles, copy=True),
        weights=np.array(pf.weights, copy=True),
        odometry_records=odometry_records,
        bad_lines=list(reader.bad_lines),
        weight_resets=int(pf.weight_resets),
        wall_seconds=time.perf_counter() - start,
    )
