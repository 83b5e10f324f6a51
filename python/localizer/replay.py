"""Replay a record stream through the particle filter: the loop behind ``localizer run`` and ``demo``.

The records (:mod:`localizer.io.records`, from any reader) are streamed. Odometry (every
record's pose) is accumulated since the last sensor update; a scan updates the filter,
AMCL-style, only once the robot has moved ``update.min_d`` or turned ``update.min_a`` since then
(the first scan always updates). An update
first moves the particles by the whole odometry increment since the last update
(``relative(odom_at_last_update, odom_now)``, the composition of every increment in between) and
then weighs them by the scan. Applying the motion noise once per update, not once per odometry
line, keeps the noise independent of the odometry rate, as AMCL does. A scan that does not update
gets the last estimate moved by that increment (dead reckoning).

Landmark observations (given a landmark map) update the filter the same way, gated from their
own last update, after a motion step from the last update of any sensor.

Every scan's estimate is written to a TUM trajectory as it goes (a stream without scans: every
landmark observation's).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from localizer.core.config import FilterConfig
from localizer.core.estimate import Estimate
from localizer.core.filter import ParticleFilter
from localizer.core.grid_map import Map
from localizer.convergence import Convergence, Posterior, settle
from localizer.core.landmarks import LandmarkMap
from localizer.core.se2 import compose, relative
from localizer.errors import LocalizerError
from localizer.fit_checks import FitChecks
from localizer.io.records import Odometry, Record, Scan
from localizer.io.trajectory import TumWriter


@dataclass
class ReplayStep:
    """What the loop hands ``on_scan`` after each scan.

    Attributes
    ----------
    index : int
        Scan index, from 0.
    scan : Scan
        The record.
    updated : bool
        Whether the filter was updated with it (else the pose is dead-reckoned).
    pose : ndarray, shape (3,)
        Estimated robot pose at the scan's time, metres and radians.
    angles : ndarray, shape (K,)
        Beam angles relative to the laser heading, radians.
    filter : ParticleFilter
        The filter after the scan (read only).
    estimate : Estimate or None
        The filter's estimate after its last update (this scan's when ``updated``).
    """

    index: int
    scan: Scan
    updated: bool
    pose: np.ndarray
    angles: np.ndarray
    filter: ParticleFilter
    estimate: Estimate | None = None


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
    ranges : ndarray, shape (S, K) or (1, K), float32
        The scans' readings, metres (for fit measurements and plots); only the last scan's
        when the replay was told not to keep them (``keep_ranges=False``).
    angles : ndarray, shape (K,)
        Beam angles relative to the laser heading, radians.
    laser_offset : ndarray, shape (3,)
        The laser's mount pose in the robot frame (the first scan's), metres and radians.
    max_range : float
        The laser's range_max (the first scan's): readings at or above it hit nothing, metres.
    update_seconds : ndarray, shape (U,)
        Wall time of each sensor update (motion, weighing, resampling, estimate), seconds.
    converged_scan : int or None
        The scan at which the cloud settled and stayed: the first of at least
        ``convergence.settle_scans`` consecutive scans that pass the convergence test (or of a
        shorter run that lasts to the end); see :func:`localizer.convergence.settle`.
    first_converged_scan : int or None
        First scan index at which the convergence test held at all.
    estimate : Estimate
        The final estimate.
    particles : ndarray, shape (N, 3)
    weights : ndarray, shape (N,)
        The final cloud.
    odometry_records, weight_resets : int
    wall_seconds : float
        Time of the whole replay, from the first record to the last scan.
    stamps_ns : ndarray, shape (S,), int64, or None
        The scans' exact times, integer nanoseconds, when every scan carried one (ROS bags).
    losses : list of (int, int or None)
        After ``converged_scan``, the stretches where the test failed: (first failing scan,
        first scan passing again, None if it never did).
    stable_scan : int or None
        First scan from which the test held through the last scan.
    interrupted : bool
        The replay was stopped (Ctrl-C, SIGTERM) before the records ended.
    landmark_observations, landmark_updates : int
        Landmark observation records seen, and how many of them updated the filter.
    posterior : Posterior or None
        The final cloud's modes and state (:meth:`Convergence.posterior`).

    A stream without scans has one entry (S) per landmark observation instead of per scan, no
    ``ranges`` (shape (0,)) and no ``angles``.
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
    weight_resets: int = 0
    wall_seconds: float = 0.0
    stamps_ns: np.ndarray | None = None
    losses: list[tuple[int, int | None]] = field(default_factory=list)
    stable_scan: int | None = None
    interrupted: bool = False
    landmark_observations: int = 0
    landmark_updates: int = 0
    posterior: Posterior | None = None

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
        exact = {}
        if self.stamps_ns is not None:
            exact["first_stamp_ns"] = int(self.stamps_ns[0]) if self.scans else None
            exact["converged_stamp_ns"] = int(self.stamps_ns[self.converged_scan]) if self.converged else None
        return {
            "status": "interrupted" if self.interrupted else "complete",
            "scans": self.scans,
            "updates": int(self.updated.sum()),
            "odometry_records": self.odometry_records,
            "final_particles": len(self.particles),
            "wall_seconds": self.wall_seconds,
            "update_seconds": timing,
            "updates_per_second": float(seconds.size / seconds.sum()) if seconds.sum() > 0 else None,
            "converged": self.converged,
            "converged_scan": self.converged_scan,
            "first_converged_scan": self.first_converged_scan,
            "converged_time": float(self.times[self.converged_scan]) if self.converged else None,
            "converged_at_end": self.stable_scan is not None,
            "stable_from_scan": self.stable_scan,
            "convergence_losses": [
                {"lost_scan": lost, "lost_time": float(self.times[lost]),
                 "regained_scan": back, "regained_time": None if back is None else float(self.times[back])}
                for lost, back in self.losses
            ],
            **exact,
            "weight_resets": self.weight_resets,
            "landmark_observations": self.landmark_observations,
            "landmark_updates": self.landmark_updates,
            "final_estimate": {
                "pose": [float(v) for v in self.estimate.pose],
                "covariance": np.asarray(self.estimate.covariance, dtype=float).tolist(),
                "cluster_weight": float(self.estimate.weight),
            },
            "posterior": self.posterior.to_dict() if self.posterior is not None else None,
            "cluster_weight_per_scan": [round(float(w), 3) for w in self.cluster_weights],  # the heaviest mode's
        }


def replay(
    map: Map,
    records: Iterable[Record],
    config: FilterConfig,
    *,
    initial_pose: np.ndarray | None = None,
    initial_covariance: np.ndarray | None = None,
    tum_path: str | Path | None = None,
    convergence: Convergence = Convergence(),
    on_scan: Callable[[ReplayStep], None] | None = None,
    caster: Any = None,
    source: str = "the input",
    keep_ranges: bool = True,
    interruptible: bool = False,
    landmarks: LandmarkMap | None = None,
) -> ReplayResult:
    """Localize the robot of a record stream in ``map``.

    Parameters
    ----------
    map : Map
    records : iterable of Odometry, Scan and LandmarkObservation
        In time order (a reader of :mod:`localizer.io`); each scan carries its laser's geometry.
    config : FilterConfig
        Filter parameters; ``update.min_d`` (m) and ``update.min_a`` (rad) gate the updates.
    initial_pose : array_like, shape (3,), optional
        Start from a Gaussian around this pose (``initial_covariance``, or the config's sigmas);
        without it, global localization (uniform over free space).
    tum_path : path, optional
        Write each scan's estimate there as it goes (flushed per line).
    convergence : Convergence
        The test of a converged cloud.
    on_scan : callable, optional
        Called with a :class:`ReplayStep` after every scan (progress bars, animation frames).
    caster : rangelib ray caster, optional
        A caster already built for this map to share with the filter.
    source : str
        What the records are, for the message of a stream without scans (a file name).
    keep_ranges : bool
        Keep every scan's readings in the result (``ranges``); False keeps only the last one, so
        that a long recording is streamed in bounded memory.
    interruptible : bool
        A KeyboardInterrupt (Ctrl-C; SIGTERM under ``localizer``) after the first scan ends the
        replay early with the result so far (``interrupted`` set) instead of propagating.
    landmarks : LandmarkMap, optional
        The known landmarks: landmark observations then update the filter (gated like scans,
        each sensor from its own last update); without it they are counted and skipped.

    Returns
    -------
    ReplayResult

    Raises
    ------
    LocalizerError
        For a stream without scans (nor landmark observations, given ``landmarks``), or one that cannot fit the map (see :class:`FitChecks`);
        and whatever the reader raises.
    """
    start = time.perf_counter()
    checks = FitChecks(map)
    pf: ParticleFilter | None = None
    first: Scan | None = None

    times: list[float] = []
    poses: list[np.ndarray] = []
    updated: list[bool] = []
    spreads: list[tuple[float, float]] = []
    cluster_weights: list[float] = []
    converged: list[bool] = []
    ranges: list[np.ndarray] = []
    stamps_ns: list[int | None] = []
    update_seconds: list[float] = []
    odometry_records = 0
    observations = landmark_updates = 0
    odom_at_update: np.ndarray | None = None  # odometry pose of the last sensor update, of any sensor
    gate_from: dict[type, np.ndarray] = {}  # each sensor's odometry pose at its last update
    estimate: Estimate | None = None

    interrupted = False
    with TumWriter(tum_path) if tum_path is not None else contextlib.nullcontext() as writer:
        try:
            for record in records:
                if isinstance(record, Odometry):
                    checks.odometry(record.pose, record.source)
                    odometry_records += 1
                    continue
                checks.odometry(record.odometry, record.source)
                is_scan = isinstance(record, Scan)
                if is_scan:
                    checks.scan(record)
                else:
                    observations += 1
                    if landmarks is None:  # nothing to weigh them against
                        continue
                if pf is None:
                    pf = ParticleFilter(map, config, range_max=None, caster=caster, landmarks=landmarks)
                    if initial_pose is None:
                        pf.initialize_global()
                    else:
                        pf.initialize_pose(np.asarray(initial_pose, dtype=float), initial_covariance)
                if is_scan and first is None:
                    first = record
                    pf.set_range_max(record.range_max)
                odom = record.odometry
                delta = relative(odom_at_update, odom) if odom_at_update is not None else np.zeros(3)
                last = gate_from.get(type(record))
                gate_open = last is None or config.update.due(relative(last, odom))
                if gate_open:
                    tick = time.perf_counter()
                    # A landmark observation at the pose of a scan just weighed needs no second motion step.
                    if estimate is not None and (is_scan or not np.array_equal(odom, odom_at_update)):
                        pf.predict(delta)
                    if is_scan:
                        pf.update(record.ranges, record.angles, laser_pose=record.laser_pose, range_min=record.range_min)
                    else:
                        pf.update_landmarks(record.ranges, record.bearings, record.ids, sensor_pose=record.sensor_pose)
                        landmark_updates += 1
                    estimate = pf.estimate()
                    update_seconds.append(time.perf_counter() - tick)
                    odom_at_update = gate_from[type(record)] = odom
                    pose = np.asarray(estimate.pose, dtype=float)
                else:
                    pose = compose(estimate.pose, delta)
                if not is_scan and first is not None:
                    continue  # the trajectory is per scan; per landmark observation only until a scan
                index = len(times)
                times.append(record.stamp)
                poses.append(pose)
                updated.append(gate_open)
                spreads.append(convergence.spread(estimate))
                cluster_weights.append(float(estimate.weight))
                converged.append(convergence.holds(estimate))
                stamps_ns.append(record.stamp_ns)
                if writer is not None:
                    writer.write(record.stamp, pose, record.stamp_ns)
                if not is_scan:
                    continue
                if not keep_ranges:
                    ranges.clear()
                ranges.append(record.ranges.astype(np.float32))
                if on_scan is not None:
                    on_scan(ReplayStep(index, record, gate_open, pose, record.angles, pf, estimate))
        except KeyboardInterrupt:
            if not interruptible or len(times) == 0:
                raise
            interrupted = True
            # The interrupt may fall between two appends: keep the scans every list has.
            per_scan: tuple[list, ...] = (times, poses, updated, spreads, cluster_weights, converged, stamps_ns)
            n = min(len(values) for values in per_scan)
            for values in per_scan:
                del values[n:]
            if keep_ranges:
                del ranges[n:]
    if pf is None or estimate is None:
        raise LocalizerError(f"{source}: no laser scans" + (" and no landmark observations" if landmarks is not None else ""))

    settling = settle(np.asarray(converged, dtype=bool), convergence.settle_scans)
    return ReplayResult(
        times=np.asarray(times, dtype=float),
        poses=np.asarray(poses, dtype=float),
        updated=np.asarray(updated, dtype=bool),
        spreads=np.asarray(spreads, dtype=float),
        cluster_weights=np.asarray(cluster_weights, dtype=float),
        ranges=np.asarray(ranges, dtype=np.float32),
        angles=first.angles if first is not None else np.zeros(0),
        laser_offset=np.asarray(first.laser_pose if first is not None else np.zeros(3), dtype=float),
        max_range=float(first.range_max) if first is not None else 0.0,
        update_seconds=np.asarray(update_seconds, dtype=float),
        converged_scan=settling.settled_scan,
        first_converged_scan=settling.first_scan,
        estimate=estimate,
        particles=np.array(pf.particles, copy=True),
        weights=np.array(pf.weights, copy=True),
        odometry_records=odometry_records,
        weight_resets=int(pf.weight_resets),
        landmark_observations=observations,
        landmark_updates=landmark_updates,
        wall_seconds=time.perf_counter() - start,
        stamps_ns=None if None in stamps_ns else np.asarray(stamps_ns, dtype=np.int64),
        losses=settling.losses,
        stable_scan=settling.stable_scan,
        interrupted=interrupted,
        posterior=convergence.posterior(pf.particles, pf.weights, config.estimate.cells),
    )
