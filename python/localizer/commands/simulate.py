"""``localizer simulate``: a simulated drive with ground truth, written as a CMU log or a ROS bag.

Writes ``DIR/log.log`` (odometry and laser lines, replayable by ``localizer run``), or with
``--format ros1`` / ``ros2`` the bag ``DIR/drive.bag`` / ``DIR/drive/`` (``/scan``, ``/odom``,
``/tf``, ``/tf_static``, ``/map``; epoch stamps), and ``DIR/ground_truth.tum`` (the true
robot-centre pose at each scan) and ``DIR/simulation.json``. With ``--landmarks FILE`` (a
landmark map, :mod:`localizer.io.landmarks`) each scan is followed by an ``LM`` line of the
landmarks within ``--landmark-range`` (CMU logs only), and the map is copied to
``DIR/landmarks.yaml``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from localizer.errors import LocalizerError
from localizer.io.bag_writer import STORAGES
from localizer.io.cmu_log import CMU_LASER
from localizer.io.records import LaserLayout
from localizer.sim.landmarks import LandmarkSensor
from localizer.sim.simulator import FORMATS, NOISE_LEVELS, SimulationConfig, simulate


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="simulate a drive through a map: CMU log or ROS bag + ground truth",
        description="Drive a smooth collision-free path through MAP's free space and write the odometry "
        "and laser scans as a CMU log (DIR/log.log) or a ROS bag (DIR/drive.bag, DIR/drive/) and the true "
        "poses (DIR/ground_truth.tum). Noise levels are documented in localizer.sim.simulator.",
    )
    parser.add_argument("--map", required=True, type=Path, help="map: ROS .yaml, CMU .dat[.gz], or an image")
    parser.add_argument("--out", required=True, type=Path, help="output directory (created)")
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of driving (default 60)")
    parser.add_argument("--speed", type=float, default=1.0, help="top speed, m/s (default 1)")
    parser.add_argument("--noise", choices=list(NOISE_LEVELS), default="some", help="odometry and scan noise level")
    parser.add_argument("--seed", type=int, default=0, help="random seed (path, noise)")
    parser.add_argument("--beams", type=int, default=CMU_LASER.beams, help="laser beams per scan (default 180)")
    parser.add_argument("--fov", type=float, default=CMU_LASER.fov, help="laser field of view, radians (default pi)")
    parser.add_argument("--range-max", type=float, default=CMU_LASER.max_range, help="laser range max, metres (default 81.83)")
    parser.add_argument("--laser-pose", type=float, nargs=3, metavar=("X", "Y", "YAW"), default=CMU_LASER.offset,
                        help="laser mount on the robot, metres and radians (default 0.25 0 0)")
    parser.add_argument("--laser-upside-down", action="store_true", help="bags: the laser is mounted upside down (roll = pi)")
    parser.add_argument("--format", choices=list(FORMATS), default="cmu",
                        help="cmu: a CMU log; ros1: a ROS 1 .bag; ros2: a ROS 2 bag directory")
    parser.add_argument("--storage", choices=list(STORAGES), default="sqlite3", help="ROS 2 bag storage (default sqlite3)")
    parser.add_argument("--kidnap-at", type=float, metavar="T", help="teleport the robot to a random free pose at T s")
    parser.add_argument("--obstacles", type=int, default=0, metavar="N",
                        help="N boxes near the path that the scans see but the map does not have")
    parser.add_argument("--odometry-rate", type=float, default=40.0, help="odometry readings per second")
    parser.add_argument("--scan-rate", type=float, default=10.0, help="scans per second")
    parser.add_argument("--range-sigma", type=float, help="override the level's Gaussian range noise, metres")
    parser.add_argument("--short-rate", type=float, help="override the level's share of short readings")
    parser.add_argument("--max-rate", type=float, help="override the level's share of max-range dropouts")
    parser.add_argument("--random-rate", type=float, help="override the level's share of uniform random readings")
    sensor = LandmarkSensor()
    parser.add_argument("--landmarks", type=Path, metavar="FILE", help="landmark map (YAML list of id, x, y): LM lines of those in range at each scan")
    parser.add_argument("--landmark-range", type=float, default=sensor.max_range, help=f"landmarks seen within, metres (default {sensor.max_range:g})")
    parser.add_argument("--landmark-sigma-r", type=float, default=sensor.sigma_r, help=f"landmark range noise, metres (default {sensor.sigma_r:g})")
    parser.add_argument("--landmark-sigma-phi", type=float, default=sensor.sigma_phi, help=f"landmark bearing noise, radians (default {sensor.sigma_phi:g})")
    parser.set_defaults(func=run)


def config_from_args(args: argparse.Namespace) -> SimulationConfig:
    """The simulation configuration the flags describe."""
    if args.beams < 1 or not args.fov > 0 or not args.range_max > 0:
        raise LocalizerError("--beams must be >= 1, --fov and --range-max > 0")
    config = SimulationConfig.with_noise(
        args.noise,
        duration=args.duration,
        speed=args.speed,
        odometry_rate=args.odometry_rate,
        scan_rate=args.scan_rate,
        laser=LaserLayout(args.beams, args.fov, tuple(float(v) for v in args.laser_pose), args.range_max),
        kidnap_at=args.kidnap_at,
        landmark_sensor=LandmarkSensor(args.landmark_range, args.landmark_sigma_r, args.landmark_sigma_phi),
        obstacles=args.obstacles,
    )
    overrides = {
        "sigma": args.range_sigma,
        "short_rate": args.short_rate,
        "max_rate": args.max_rate,
        "random_rate": args.random_rate,
    }
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if overrides:
        config = dataclasses.replace(config, scan_noise=dataclasses.replace(config.scan_noise, **overrides))
    return config


def run(args: argparse.Namespace) -> int:
    from localizer.io.landmarks import read_landmarks, write_landmarks
    from localizer.io.maps import load_map

    config = config_from_args(args)
    landmarks = read_landmarks(args.landmarks) if args.landmarks is not None else None
    map = load_map(args.map)
    sim = simulate(map, config, seed=args.seed, landmarks=landmarks)
    log = sim.write(args.out, args.format, map=map, storage=args.storage, upside_down=args.laser_upside_down)
    if landmarks is not None:
        write_landmarks(args.out / "landmarks.yaml", landmarks)
    distance = float(np.linalg.norm(np.diff(sim.truth[:, :2], axis=0), axis=1).sum())
    name = log.name + ("/" if log.is_dir() else "")
    print(
        f"simulated {config.duration:.0f} s, {distance:.1f} m driven, {len(sim.scan_times)} scans of "
        f"{config.laser.beams} beams, noise {args.noise}"
        + (f", {sum(len(ids) for ids, _, _ in sim.landmarks)} landmark observations" if sim.landmarks is not None else "")
        + f"; wrote {name}, ground_truth.tum, simulation.json in {args.out}"
    )
    return 0
