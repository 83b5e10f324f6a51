"""``localizer run``: replay a CMU log or a ROS bag through the particle filter in a map.

A CMU log is read with the configuration's ``laser`` (CMU logs do not say which laser took
them); a ROS 1 or ROS 2 bag (``--bag``, :mod:`localizer.commands.bag_run`) says it itself, and
is streamed (only the last scan is kept), its stamps kept to the nanosecond.

Writes to the output directory: ``trajectory.tum`` (one estimate per scan, flushed as it goes),
``summary.json``, ``trajectory.png`` and, with ``--animate``, ``replay.mp4`` (or ``.gif``); with
``--bag --out-bag`` also ``result.bag`` (ROS 1) or the ROS 2 bag ``result/``. Once the inputs are
read, the files an earlier run left there are removed (:mod:`localizer.outputs`), and each file
is renamed into place only when complete. Ctrl-C or SIGTERM stops the replay and still writes the
outputs of the scans so far, ``summary.json`` saying ``"status": "interrupted"``. With
``--landmarks FILE`` the log's landmark observations (``LM`` lines) update the filter too.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from localizer.commands import bag_run
from localizer.commands.map_args import add_map_arguments, load_map_of, map_config
from localizer.core.casters import METHODS
from localizer.core.config import FilterConfig
from localizer.core.grid_map import Map
from localizer.core.sensors import SENSOR_MODELS
from localizer.errors import LocalizerError
from localizer.io.cmu_log import count_scans, read_cmu_log
from localizer.outputs import OutputDir, partial_path, write_text_atomic
from localizer.replay import ReplayResult, ReplayStep, replay
from localizer.run_config import RunConfig, load_config, profiles

#: Everything a run may write into --out (an earlier run's are removed first).
OUTPUTS = ("trajectory.tum", "summary.json", "trajectory.png", "replay.mp4", "replay.gif", "result.bag", "result/")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run",
        help="localize the robot of a recorded log in a map",
        description="Replay a CMU robot log (plain or .gz) or a ROS 1 / ROS 2 bag through the particle filter "
        "in MAP. Without --initial-pose the robot is localized globally (particles uniform over free space).",
    )
    defaults = FilterConfig()
    parser.add_argument("--map", type=Path, help="map: ROS .yaml, CMU .dat[.gz], or an image with --resolution (or --map-topic)")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--log", type=Path, help="CMU log (robotdata*.log[.gz])")
    source.add_argument("--bag", type=Path, help="ROS 1 .bag file or ROS 2 bag directory (sqlite3 or MCAP)")
    parser.add_argument("--out", type=Path, help="output directory (created; an earlier run's outputs in it are replaced)")
    parser.add_argument("--config", type=Path, help="configuration file (see `localizer config`); flags override it")
    parser.add_argument("--profile", choices=profiles(),
                        help="start from a shipped profile (the configuration file and the flags override it); "
                        "cmu-wean: the wide hit model the CMU Wean map needs")
    parser.add_argument("--particles", type=int, help=f"number of particles (default {defaults.particles})")
    parser.add_argument("--beams", type=int,
                        help=f"beams per scan used by the sensor model, 0 = all (default {defaults.scan.beams})")
    parser.add_argument("--sensor-model", choices=list(SENSOR_MODELS),
                        help=f"sensor model, its parameters in the configuration's section of that name (default {defaults.sensor_model})")
    parser.add_argument("--method", help=f"ray casting: {', '.join(METHODS)}, any case (default {defaults.ray_casting.method})")
    parser.add_argument("--seed", type=int, help=f"random seed (default {defaults.seed})")
    parser.add_argument("--initial-pose", type=float, nargs=3, metavar=("X", "Y", "THETA"),
                        help="start tracking around this map pose (metres, radians) instead of global localization (default)")
    parser.add_argument("--threads", type=int, help=f"ray-casting threads, 0 = all cores (default {defaults.ray_casting.threads})")
    parser.add_argument("--animate", action="store_true", help="also write replay.mp4 (ffmpeg from imageio-ffmpeg)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no report")
    parser.add_argument("--landmarks", type=Path, metavar="FILE",
                        help="landmark map (YAML list of id, x, y): the log's LM lines update the filter")
    parser.add_argument("--skip-bad-lines", action="store_true", help="skip malformed log lines instead of stopping")
    parser.add_argument("--gt", type=Path, metavar="TUM",
                        help="ground truth to draw in trajectory.png (default: ground_truth.tum beside the log, if any)")
    add_map_arguments(parser)
    bag_run.add_arguments(parser)
    parser.set_defaults(func=run)


def build_config(args: argparse.Namespace) -> RunConfig:
    """The configuration: defaults (or the ``--profile``), then the ``--config`` file, then the flags."""
    flags = {
        "particles": args.particles,
        "seed": args.seed,
        "sensor_model": args.sensor_model,
        "scan.beams": args.beams,
        "ray_casting.method": args.method,
        "ray_casting.threads": args.threads,
    }
    return map_config(args, load_config(args.config, args.profile, flags))


def check_initial_pose(map: Map, pose: list[float] | None) -> None:
    """Refuse an ``--initial-pose`` outside the map's grid; warn for one on a cell that is not free."""
    if pose is None:
        return
    point = np.asarray(pose[:2], dtype=float).reshape(1, 2)
    rows, cols, inside = map.cell_index(point)
    if not inside[0]:
        h, w = map.shape
        raise LocalizerError(
            f"--initial-pose {pose[0]:g} {pose[1]:g}: outside the map ({w} x {h} cells of {map.resolution:g} m, "
            f"origin {tuple(round(v, 3) for v in map.origin)}); the pose is in map metres"
        )
    if not map.free[rows[0], cols[0]]:
        print(f"localizer run: warning: --initial-pose {pose[0]:g} {pose[1]:g} is on an occupied or unknown cell",
              file=sys.stderr)


def check_beams(requested: int | None, step: ReplayStep) -> None:
    """Refuse ``--beams`` above the scans' beam count (the first scan's)."""
    if requested is not None and step.index == 0 and requested > len(step.scan.ranges):
        raise LocalizerError(
            f"--beams {requested}: the scans have only {len(step.scan.ranges)} beams ({step.scan.source}); "
            "use at most that, or 0 for all"
        )


def write_summary(path: Path, args: argparse.Namespace, config: RunConfig, result: ReplayResult, bad_lines: list[int],
                  bag: dict | None = None) -> None:  # fmt: skip
    """summary.json: inputs, parameters and the run's figures (and ``bag``: how a bag was read)."""
    inputs = {"map": str(args.map), "log": str(args.log), "landmarks": str(args.landmarks) if getattr(args, "landmarks", None) else None} if bag is None else {
        "map": str(args.map) if args.map is not None else f"{args.bag}:{args.map_topic}", **bag}
    summary = {
        **inputs,
        "sensor_model": config.filter.sensor_model,
        "method": config.filter.ray_casting.method,
        "particles": config.filter.particles,
        "beams": config.filter.scan.beams,
        "initial_pose": list(args.initial_pose) if args.initial_pose else None,
        **result.summary(),
        "bad_lines_skipped": len(bad_lines),
        "parameters": config.to_dict(),
    }
    write_text_atomic(path, json.dumps(summary, indent=2) + "\n")


def run(args: argparse.Namespace) -> int:
    bag_run.check_arguments(args)
    if args.bag is not None and args.list:
        from localizer.commands.bag_info import print_info

        return print_info(args.bag, args)
    if args.log is not None:
        if args.map is None or args.out is None:
            raise LocalizerError("a log run needs --map FILE and --out DIR")
        if not args.log.is_file():
            raise LocalizerError(f"--log {args.log}: no such file")
    config = build_config(args)
    landmarks = None
    if args.landmarks is not None:
        from localizer.io.landmarks import read_landmarks

        landmarks = read_landmarks(args.landmarks)
    if args.map is not None:
        map = load_map_of(args.map, args, config)
    else:
        from localizer.io.ros_bag import read_map_topic

        map = read_map_topic(args.bag, args.map_topic)
    check_initial_pose(map, args.initial_pose)
    out = OutputDir(args.out, OUTPUTS)
    reader = bag_run.open_reader(args) if args.bag is not None else read_cmu_log(
        args.log, laser=config.laser, skip_bad_lines=args.skip_bad_lines)
    out.clear()  # the inputs are good: an earlier run's outputs go now, not after a typo

    callbacks = [lambda step: check_beams(args.beams, step)]
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        total = count_scans(args.log) if args.bag is None else bag_run.scan_count(reader)
        bar = tqdm(total=total, unit="scan", desc="localizing", dynamic_ncols=True)
        callbacks.append(lambda step: bar.update(1))
    recorder = None
    if args.animate:
        from localizer.animation import ReplayRecorder

        recorder = ReplayRecorder(seed=config.filter.seed)
        callbacks.append(recorder)
    result_bag = bag_run.ResultRecorder(out.path, reader) if args.bag is not None and args.out_bag else None
    if result_bag is not None:
        callbacks.append(result_bag)

    def on_scan(step: ReplayStep) -> None:
        for callback in callbacks:
            callback(step)

    tum = out / "trajectory.tum"
    try:
        with reader:
            result = replay(
                map,
                reader,
                config.filter,
                initial_pose=np.array(args.initial_pose) if args.initial_pose else None,
                tum_path=partial_path(tum),
                convergence=config.convergence,
                on_scan=on_scan,
                source=str(args.log if args.bag is None else args.bag),
                keep_ranges=args.bag is None,
                landmarks=landmarks,
                interruptible=True,
            )
    finally:
        if bar is not None:
            bar.close()
        if result_bag is not None:
            result_bag.close()
    partial_path(tum).replace(tum)
    out.wrote(tum.name)
    if result.interrupted:
        print(f"localizer run: interrupted after {result.scans} scans: writing the outputs so far", file=sys.stderr)
    bad_lines = getattr(reader, "bad_lines", [])
    bag = bag_run.summary(reader) if args.bag is not None else None

    write_summary(out / "summary.json", args, config, result, bad_lines, bag)
    out.wrote("summary.json")
    from localizer.plots import plot_replay

    name = (args.log if args.bag is None else args.bag).name
    plot_replay(out / "trajectory.png", map, result, truth=ground_truth(args),
                title=f"{name}: {result.scans} scans, {config.filter.particles} particles"
                + (" (interrupted)" if result.interrupted else ""))
    out.wrote("trajectory.png")
    if recorder is not None:
        out.wrote(recorder.save(out / "replay.mp4", map, progress=not args.quiet).name)
    if result_bag is not None:
        out.wrote(result_bag.path.name + ("" if result_bag.path.suffix else "/"))

    if bag is not None and sum(bag["scans_dropped"].values()):
        dropped = bag["scans_dropped"]
        print(f"localizer run: dropped {dropped['before']} scan(s) before the odometry starts and {dropped['after']} "
              "after it ends", file=sys.stderr)
    if bad_lines:
        print(f"localizer run: skipped {len(bad_lines)} malformed line(s), first at line {bad_lines[0]}", file=sys.stderr)
    if result.posterior is not None and result.posterior.state == "ambiguous":
        print(f"localizer run: warning: the posterior is {result.posterior.text()} (see summary.json)", file=sys.stderr)
    if not result.converged:
        print("localizer run: warning: the estimate did not converge (see summary.json)", file=sys.stderr)
    elif result.stable_scan is None:
        print(f"localizer run: warning: the estimate lost convergence at scan {result.losses[-1][0]} and did not "
              "regain it (see summary.json)", file=sys.stderr)
    if not args.quiet:
        x, y, theta = result.estimate.pose
        print(f"{result.scans} scans in {result.wall_seconds:.1f} s ({result.scans / result.wall_seconds:.0f} scans/s), "
              f"{convergence_text(result)}; final pose x={x:.2f} m y={y:.2f} m theta={np.degrees(theta):.1f} deg"
              + ("" if result.posterior is None else f"; at the end: {result.posterior.text()}"))
        print(out.listing())
    return 130 if result.interrupted else 0


def ground_truth(args: argparse.Namespace) -> np.ndarray | None:
    """The poses (G, 3) of ``--gt``, or of a ``ground_truth.tum`` beside the input (a simulated drive)."""
    from localizer.io.trajectory import read_tum

    path = args.gt
    if path is None:
        beside = (args.log if args.bag is None else args.bag).parent / "ground_truth.tum"
        path = beside if beside.is_file() else None
    return None if path is None else read_tum(path)[1]


def convergence_text(result: ReplayResult) -> str:
    """"converged at scan 56 (t = 12.3 s); lost at scans 300-320, 650-" or "did not converge"."""
    if not result.converged:
        return "did not converge"
    scan = result.converged_scan
    text = f"converged at scan {scan} (t = {result.times[scan] - result.times[0]:.1f} s)"
    if result.losses:
        spans = [f"{lost}-{'' if back is None else back}" for lost, back in result.losses]
        text += f"; lost at scans {', '.join(spans)}" + ("" if result.losses[-1][1] is None else " (regained)")
    return text
