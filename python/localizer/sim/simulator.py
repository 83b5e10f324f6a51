"""A simulated robot with ground truth: a drive through a map, wheel odometry, laser scans.

Real logs have no ground truth; this gives it. The robot drives a smooth path through the map's
free space (waypoints joined by shortest paths that keep clear of walls, smoothed, followed with
bounded speed and turn rate), its odometry drifts like wheel odometry, and its laser readings are
the exact ray-cast ranges (Bresenham, which is exact) with the beam model's own mixture of noise.
The result is written as a CMU log that ``localizer run`` replays unchanged, or as a ROS 1 or
ROS 2 bag (stamps in epoch time from :data:`BAG_START_NS`), plus the true poses in the TUM format.

Noise levels: :mod:`localizer.sim.noise`.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import rangelib

from localizer.core.grid_map import Map
from localizer.core.landmarks import LandmarkMap
from localizer.core.se2 import compose, relative, wrap_angle
from localizer.errors import LocalizerError
from localizer.io.cmu_log import CMU_LASER, write_cmu_log
from localizer.io.records import LandmarkObservation, LaserLayout, Odometry, Record
from localizer.io.trajectory import write_tum
from localizer.sim.landmarks import LandmarkSensor
from localizer.sim.noise import NOISE_LEVELS, OdometryNoise, ScanNoise
from localizer.sim.obstacles import place_boxes
from localizer.sim.path import Roadmap, drive, sample_path

#: Formats :meth:`Simulation.write` writes; the bags' file (ROS 1) or directory (ROS 2) name.
FORMATS = ("cmu", "ros1", "ros2")
BAG_NAMES = {"ros1": "drive.bag", "ros2": "drive"}
#: Epoch time of a simulated bag's t = 0, integer nanoseconds (a 2024 date; odd digits to the
#: nanosecond, so that a reader that rounds stamps through float seconds is caught).
BAG_START_NS = 1_712_345_678_123_456_789


@dataclass(frozen=True)
class SimulationConfig:
    """What to simulate.

    Attributes
    ----------
    duration : float
        Seconds of driving.
    speed : float
        Top speed, m/s (the robot slows down in turns to keep ``max_turn_rate``).
    max_turn_rate : float
        rad/s.
    clearance : float
        Least distance from the robot centre to any non-free cell along the path, metres.
    odometry_rate, scan_rate : float
        Hz. Scans fall halfway between odometry readings.
    laser : LaserLayout
        Beams, field of view, offset in the robot frame, max range (default: the CMU robot's).
    odometry_noise : OdometryNoise
    scan_noise : ScanNoise
    kidnap_at : float or None
        Time (s) at which the robot is teleported to a random free pose, unseen by the odometry.
    landmark_sensor : LandmarkSensor
        The landmark sensor, observing at every scan when :func:`simulate` is given landmarks.
    obstacles : int
        Boxes of ``obstacle_size`` metres placed near the path, in the world the scans are cast
        in but not in the map (:func:`localizer.sim.obstacles.place_boxes`); 0 = none.
    """

    duration: float = 60.0
    speed: float = 1.0
    max_turn_rate: float = 1.0
    clearance: float = 0.4
    odometry_rate: float = 40.0
    scan_rate: float = 10.0
    laser: LaserLayout = CMU_LASER
    odometry_noise: OdometryNoise = field(default_factory=lambda: NOISE_LEVELS["some"][0])
    scan_noise: ScanNoise = field(default_factory=lambda: NOISE_LEVELS["some"][1])
    kidnap_at: float | None = None
    landmark_sensor: LandmarkSensor = LandmarkSensor()
    obstacles: int = 0
    obstacle_size: float = 0.6

    @classmethod
    def with_noise(cls, level: str, **kwargs: object) -> SimulationConfig:
        """Config with the odometry and scan noise of a named level ("none", "some", "more")."""
        if level not in NOISE_LEVELS:
            raise LocalizerError(f"unknown noise level {level!r}; choose one of {', '.join(NOISE_LEVELS)}")
        odometry_noise, scan_noise = NOISE_LEVELS[level]
        return cls(odometry_noise=odometry_noise, scan_noise=scan_noise, **kwargs)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Simulation:
    """A simulated run; events (odometry readings and scans) in time order.

    Attributes
    ----------
    times : ndarray, shape (M,)
        Event times, seconds.
    is_scan : ndarray, shape (M,), bool
        Whether each event is a scan (else an odometry reading).
    truth : ndarray, shape (M, 3)
        True robot-centre pose at each event, map frame.
    odometry : ndarray, shape (M, 3)
        Odometry pose at each event, odometry frame (starts at (0, 0, 0)).
    ranges : ndarray, shape (S, K)
        Readings of the scans (S = is_scan.sum()), metres.
    config : SimulationConfig
    landmarks : list of (ids (M,), ranges (M,) m, bearings (M,) rad), or None
        The landmark observations at each scan (:meth:`LandmarkSensor.observe`), if simulated.
    """

    times: np.ndarray
    is_scan: np.ndarray
    truth: np.ndarray
    odometry: np.ndarray
    ranges: np.ndarray
    config: SimulationConfig
    landmarks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None

    @property
    def scan_times(self) -> np.ndarray:
        """(S,) seconds."""
        return self.times[self.is_scan]

    @property
    def scan_truth(self) -> np.ndarray:
        """(S, 3) true robot-centre poses at the scans."""
        return self.truth[self.is_scan]

    def records(self) -> Iterator[Record]:
        """The run as records: an ``Odometry`` or ``Scan`` per event, each scan followed by its
        ``LandmarkObservation`` when landmarks were simulated."""
        laser = self.config.laser
        scan = 0
        for t, is_scan, pose in zip(self.times, self.is_scan, self.odometry):
            if is_scan:
                yield laser.scan(float(t), self.ranges[scan], pose)
                if self.landmarks is not None:
                    yield LandmarkObservation(float(t), pose, *self.landmarks[scan])
                scan += 1
            else:
                yield Odometry(float(t), pose)

    def write(
        self,
        out_dir: str | Path,
        format: str = "cmu",
        *,
        map: Map | None = None,
        storage: str = "sqlite3",
        upside_down: bool = False,
        start_ns: int = BAG_START_NS,
    ) -> Path:
        """Write the run and its ground truth into ``out_dir``.

        Parameters
        ----------
        out_dir : path
            Created. Gets ``ground_truth.tum`` (the true pose at each scan time),
            ``simulation.json`` (the configuration, with the laser layout) and the log.
        format : {"cmu", "ros1", "ros2"}
            ``log.log`` (CMU, times from 0 s); or ``drive.bag`` (ROS 1) / the ROS 2 bag directory
            ``drive/`` (:func:`localizer.io.bag_writer.write_drive_bag`: /scan, /odom, /tf,
            /tf_static, /map), stamped in epoch time from ``start_ns`` (integer ns), which the
            ground truth then keeps to the nanosecond.
        map : Map, optional
            The map, written on the bag's ``/map``.
        storage : {"sqlite3", "mcap"}
            ROS 2 storage.
        upside_down : bool
            Bags: the laser is mounted upside down (roll = pi).

        Returns
        -------
        Path
            The log: the CMU file, the ROS 1 bag file or the ROS 2 bag directory.
        """
        if format not in FORMATS:
            raise LocalizerError(f"unknown log format {format!r}; choose one of {', '.join(FORMATS)}")
        if self.landmarks is not None and format != "cmu":
            raise LocalizerError("landmark observations are written to CMU logs only (LM lines): --format cmu")
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        info = asdict(self.config)
        if format == "cmu":
            if upside_down:
                raise LocalizerError("an upside-down laser needs a bag (--format ros1 or ros2): CMU logs cannot say so")
            log = out / "log.log"
            write_cmu_log(log, self.records())
            write_tum(out / "ground_truth.tum", self.scan_times, self.scan_truth)
        else:
            from localizer.io.bag_writer import write_drive_bag

            log = out / BAG_NAMES[format]
            stamps = int(start_ns) + np.round(self.times * 1e9).astype(np.int64)
            laser = self.config.laser
            write_drive_bag(
                log, 1 if format == "ros1" else 2, stamps_ns=stamps, is_scan=self.is_scan, odometry=self.odometry,
                ranges=self.ranges, angle_min=float(laser.angles()[0]), angle_increment=laser.fov / laser.beams,
                range_max=laser.max_range, laser_pose=np.asarray(laser.offset, dtype=float), upside_down=upside_down,
                map=map, storage=storage, scan_rate=self.config.scan_rate,
            )  # fmt: skip
            write_tum(out / "ground_truth.tum", stamps[self.is_scan] / 1e9, self.scan_truth, stamps_ns=stamps[self.is_scan])
            info.update(format=format, storage=storage if format == "ros2" else None, upside_down=upside_down, start_ns=int(start_ns))
        (out / "simulation.json").write_text(json.dumps(info, indent=2) + "\n")
        return log


def simulate(map: Map, config: SimulationConfig = SimulationConfig(), seed: int = 0, landmarks: LandmarkMap | None = None) -> Simulation:
    """Simulate a drive through ``map``.

    Parameters
    ----------
    map : Map
    config : SimulationConfig
    seed : int
        Seeds the path, the noise and the kidnapping; the same seed gives the same run.
    landmarks : LandmarkMap, optional
        Landmarks that ``config.landmark_sensor`` observes at every scan (the rest of the run is
        the same with or without them).

    Returns
    -------
    Simulation
    """
    if config.duration <= 0 or config.speed <= 0 or config.max_turn_rate <= 0:
        raise LocalizerError("duration, speed and max turn rate must be positive")
    if config.odometry_rate <= 0 or config.scan_rate <= 0:
        raise LocalizerError("odometry and scan rates must be positive")
    if config.obstacles < 0 or not config.obstacle_size > 0:
        raise LocalizerError(f"obstacles must be >= 0 and obstacle_size > 0 metres, got {config.obstacles}, {config.obstacle_size}")
    rng = np.random.default_rng(seed)
    roadmap = Roadmap.build(map, config.clearance)
    odometry_times = np.arange(0.0, config.duration, 1.0 / config.odometry_rate)
    scan_times = np.arange(0.5 / config.odometry_rate, config.duration, 1.0 / config.scan_rate)
    times = np.concatenate([odometry_times, scan_times])
    order = np.argsort(times, kind="stable")
    times = times[order]
    is_scan = order >= len(odometry_times)

    kidnap = config.kidnap_at
    if kidnap is not None and not 0 < kidnap < config.duration:
        raise LocalizerError(f"kidnap time {kidnap} s is not within the drive (0, {config.duration}) s")
    first = config.duration if kidnap is None else kidnap
    path_t, path_poses = drive(roadmap, roadmap.random_node(rng), config.speed, config.max_turn_rate, config.clearance, first, rng)
    truth = sample_path(path_t, path_poses, times)
    teleported = np.zeros(len(times), dtype=bool)
    if kidnap is not None:
        after = times >= kidnap
        path_t, path_poses = drive(
            roadmap, roadmap.random_node(rng), config.speed, config.max_turn_rate, config.clearance, config.duration - kidnap, rng
        )
        truth[after] = sample_path(path_t + kidnap, path_poses, times[after])
        teleported[np.argmax(after)] = True

    deltas = relative(truth[:-1], truth[1:])
    deltas[teleported[1:]] = 0.0  # the odometry does not see the teleport
    reported = config.odometry_noise.apply(deltas, rng)
    odometry = _accumulate(reported)

    laser = config.laser
    world = map.grid
    if config.obstacles > 0:  # their own generator: the drive and the noise stay the same
        boxes = place_boxes(map, truth[:, :2], config.obstacles, config.obstacle_size, np.random.default_rng([seed, 1]))
        world = rangelib.OccupancyGrid(boxes, map.resolution, map.origin)
    caster = rangelib.Bresenham(world, laser.max_range)
    exact = caster.calc_range_repeat_angles(compose(truth[is_scan], np.asarray(laser.offset, float)), laser.angles()).astype(float)
    ranges = config.scan_noise.apply(exact, laser.max_range, rng)
    seen = config.landmark_sensor.observe(truth[is_scan], landmarks, rng) if landmarks is not None else None
    return Simulation(times, is_scan, truth, odometry, ranges, config, seen)


def _accumulate(deltas: np.ndarray) -> np.ndarray:
    """Poses from (0, 0, 0) by composing increments (M-1, 3) one after the other -> (M, 3)."""
    heading = np.concatenate([[0.0], np.cumsum(deltas[:, 2])])
    # Each increment rotated into the odometry frame by the heading before it.
    steps = compose(np.column_stack([np.zeros((len(deltas), 2)), heading[:-1]]), deltas)
    xy = np.vstack([[0.0, 0.0], np.cumsum(steps[:, :2], axis=0)])
    return np.column_stack([xy, wrap_angle(heading)])
