"""``localizer map``: an occupancy-grid map from a log's scans at known poses.

The poses come from a TUM trajectory in the map frame (a localized run's ``trajectory.tum``, a
simulator's ``ground_truth.tum``), matched to the scans by stamp. Writes to the output directory
``map.yaml`` + ``map.pgm`` (map_server's trinary image: occupied, free, unknown), ``occupancy.png``
(the cells' probabilities, black occupied) and ``summary.json``.

The scans come from CMU logs (``--log``) or ROS bags (``--bag``, read as ``localizer run
--bag`` reads them), through :func:`open_records`, the one place that knows the input formats.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from localizer.errors import LocalizerError
from localizer.io.cmu_log import read_cmu_log
from localizer.io.map_writer import save_map, save_occupancy_image
from localizer.io.records import LaserLayout, Record
from localizer.io.trajectory import read_tum
from localizer.mapping import MapBuilder, MappingConfig, PosedScans, build_map, match_scans
from localizer.run_config import RunConfig, load_config


def add_mapping_flags(parser: argparse.ArgumentParser, resolution_default: str | None = None) -> None:
    """The flags of the mapping parameters (shared with ``localizer refine``)."""
    defaults = MappingConfig()
    parser.add_argument("--resolution", type=float,
                        help=f"cell size, metres (default {resolution_default or defaults.resolution})")
    parser.add_argument("--alpha", type=float, help="thickness past a reading marked occupied, metres (default 0: the hit cell)")
    parser.add_argument("--clear-range", type=float,
                        help="a beam that hits nothing clears this far, metres (default 0: not at all)")
    parser.add_argument("--l-occ", type=float, help=f"log-odds of a hit cell (default {defaults.l_occ:.3f}: p 0.7)")
    parser.add_argument("--l-free", type=float, help=f"log-odds of a cell passed (default {defaults.l_free:.3f}: p 0.4)")
    parser.add_argument("--threads", type=int, help="threads (0 = all cores)")


def mapping_config(args: argparse.Namespace, resolution: float | None = None) -> MappingConfig:
    """The mapping parameters from the flags (``resolution`` when ``--resolution`` is not given)."""
    flags = {"resolution": args.resolution if args.resolution is not None else resolution, "alpha": args.alpha,
             "clear_range": args.clear_range, "l_occ": args.l_occ, "l_free": args.l_free, "threads": args.threads}
    return MappingConfig.from_dict({k: v for k, v in flags.items() if v is not None}, "flags")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "map",
        help="build an occupancy-grid map from scans at known poses",
        description="Integrate the scans of LOG at the map-frame poses of TRAJECTORY (matched by stamp) into a "
        "log-odds occupancy grid and write it as a map_server map. Several logs, each with its trajectory, "
        "build one map.",
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--log", type=Path, nargs="+", help="CMU log(s) (robotdata*.log[.gz])")
    source.add_argument("--bag", type=Path, nargs="+", help="ROS 1 .bag file(s) or ROS 2 bag directories")
    parser.add_argument("--trajectory", required=True, type=Path, nargs="+",
                        help="TUM trajectory of each log, map frame (trajectory.tum of a run, ground_truth.tum of a simulation)")
    parser.add_argument("--out", required=True, type=Path, help="output directory (created)")
    parser.add_argument("--extent", nargs="+", default=["auto"], metavar="EXTENT",
                        help="the map's rectangle, metres: 'auto' (the scans' hits and a margin) or four numbers")
    parser.add_argument("--start", type=float, nargs="+",
                        help="per log: leave out the scans before this stamp, seconds (default: when the run first "
                        "converged, if its summary.json sits beside the trajectory)")
    parser.add_argument("--all-scans", action="store_true", help="use every scan, converged or not")
    parser.add_argument("--config", type=Path, help="configuration file: its laser section describes the CMU laser")
    add_mapping_flags(parser)
    bags = parser.add_argument_group("ROS bags (--bag), as localizer run reads them")
    bags.add_argument("--scan-topic", metavar="TOPIC", help="sensor_msgs/LaserScan topic (default: the bag's only one)")
    bags.add_argument("--odom-topic", metavar="TOPIC", help="odometry from this nav_msgs/Odometry topic instead of /tf")
    bags.add_argument("--odom-frame", default="odom", help="odometry frame of the /tf chain (default odom)")
    bags.add_argument("--base-frame", help="robot frame (default base_link, or the odometry messages' child_frame_id)")
    bags.add_argument("--laser-pose", type=float, nargs=3, metavar=("X", "Y", "YAW"),
                      help="the laser's mount on the robot (metres, radians), instead of the bag's /tf_static")
    parser.set_defaults(func=run)


def parse_extent(values: list[str]) -> tuple[float, float, float, float] | None:
    """``['auto']`` -> None; four numbers -> ``(x0, y0, x1, y1)``."""
    if values == ["auto"]:
        return None
    try:
        numbers = [float(v) for v in values]
    except ValueError:
        numbers = []
    if len(numbers) != 4:
        raise LocalizerError(f"--extent takes 'auto' or four numbers X0 Y0 X1 Y1, got {' '.join(values)}")
    x0, y0, x1, y1 = numbers
    return x0, y0, x1, y1


@contextlib.contextmanager
def open_records(path: Path, args: argparse.Namespace, laser: LaserLayout) -> Iterator[Iterable[Record]]:
    """The records of an input: a CMU log (``--log``, of ``laser``) or a ROS bag (``--bag``)."""
    if args.bag is not None:
        from localizer.io.ros_bag import BagReader

        with BagReader(path, scan_topic=args.scan_topic, odom_topic=args.odom_topic, odom_frame=args.odom_frame,
                       base_frame=args.base_frame, laser_pose=args.laser_pose) as bag:
            yield bag
        return
    if not path.is_file():
        raise LocalizerError(f"--log {path}: no such file")
    with read_cmu_log(path, laser=laser) as reader:
        yield reader


def converged_time(trajectory: Path, times: np.ndarray) -> float | None:
    """When the run whose ``summary.json`` sits beside ``trajectory`` first converged, if it says.

    Its ``first_converged_scan`` is a line of the trajectory (one per scan); before it, a global
    localization's estimates are guesses. A summary of another shape gives its ``converged_time``.
    """
    try:
        summary = json.loads((trajectory.parent / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict):
        return None
    first = summary.get("first_converged_scan")
    if isinstance(first, int) and summary.get("scans") == len(times) and 0 <= first < len(times):
        return float(times[first])
    value = summary.get("converged_time")
    return float(value) if isinstance(value, (int, float)) else None


def posed_scans(args: argparse.Namespace, laser: LaserLayout) -> PosedScans:
    """The scans of every log (or bag) at their trajectory's poses."""
    inputs = args.log if args.log is not None else args.bag
    if len(args.trajectory) != len(inputs):
        raise LocalizerError(f"give one --trajectory per input: {len(inputs)} log(s), {len(args.trajectory)} trajectories")
    starts = args.start or [None] * len(inputs)
    if len(starts) != len(inputs):
        raise LocalizerError(f"give one --start per input: {len(inputs)} log(s), {len(starts)} stamps")
    posed = None
    for log, trajectory, start in zip(inputs, args.trajectory, starts):
        times, poses = read_tum(trajectory)
        if start is None and not args.all_scans:
            start = converged_time(trajectory, times)
        with open_records(log, args, laser) as records:
            found = match_scans(records, times, poses, start=start, source=str(trajectory))
        posed = found if posed is None else posed + found
    assert posed is not None
    return posed


def write_outputs(out: Path, builder: MapBuilder, summary: dict) -> list[str]:
    """map.yaml, map.pgm, occupancy.png and summary.json in ``out``; the names written."""
    map = builder.to_map()
    save_map(map, out / "map.yaml")
    save_occupancy_image(out / "occupancy.png", builder.occupancy())
    seen = builder.seen()
    summary = {
        **summary,
        "shape": list(map.shape),
        "resolution": map.resolution,
        "origin": list(map.origin),
        "cells_seen": int(seen.sum()),
        "cells_occupied": int(map.occupied.sum()),
        "cells_free": int(map.free.sum()),
        "parameters": builder.config.to_dict(),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return ["map.yaml", "map.pgm", "occupancy.png", "summary.json"]


def run(args: argparse.Namespace) -> int:
    config = mapping_config(args)
    extent = parse_extent(args.extent)
    laser = (load_config(args.config) if args.config is not None else RunConfig()).laser
    posed = posed_scans(args, laser)
    started = time.perf_counter()
    builder = build_map(posed, config, extent)
    seconds = time.perf_counter() - started
    beams = sum(len(s.ranges) for s in posed.scans)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise LocalizerError(f"--out {args.out}: cannot create: {error.strerror or error}") from None
    written = write_outputs(args.out, builder, {
        "inputs": [str(p) for p in (args.log if args.log is not None else args.bag)],
        "trajectories": [str(p) for p in args.trajectory],
        "scans_used": len(posed),
        "scans_offered": posed.total,
        "mapping_seconds": seconds,
    })
    h, w = builder.logodds.shape
    print(f"mapped {len(posed)} of {posed.total} scans ({beams} beams, {beams / max(seconds, 1e-9) / 1e6:.1f} M beams/s) "
          f"into {h} x {w} cells of {config.resolution:g} m; wrote {', '.join(written)} in {args.out}", file=sys.stdout)
    if len(posed) < posed.total:
        print(f"localizer map: {posed.total - len(posed)} scan(s) without a pose (or before --start) left out", file=sys.stderr)
    return 0

