"""``localizer run``: replay a CMU log or a ROS bag through the particle filter in a map.

A CMU log is read with the configuration's ``laser`` (CMU logs do not say which laser took
them); a ROS 1 or ROS 2 bag (``--bag``, :mod:`localizer.commands.bag_run`) says it itself, and
is streamed (only the last scan is kept), its stamps kept to the nanosecond.

Writes to the output directory: ``trajectory.tum`` (one estimate per scan, flushed as it goes),
``summary.json``, ``trajectory.png`` and, with ``--animate``, ``replay.mp4`` (or ``.gif``); with
``--bag --out-bag`` also ``result.bag`` (ROS 1) or the ROS 2 bag ``result/``. With
``--landmarks FILE`` the log's landmark observations (``LM`` lines) update the filter too.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from localizer.commands import bag_run
from localizer.errors import LocalizerError
from localizer.io.cmu_log import count_scans, read_cmu_log
from localizer.io.maps import load_map
from localizer.replay import ReplayResult, ReplayStep, replay
from localizer.run_config import RunConfig, load_config


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run",
        help="localize the robot of a recorded log in a map",
        description="Replay a CMU robot log (plain or .gz) or a ROS 1 / ROS 2 bag through the particle filter "
        "in MAP. Without --initial-pose the robot is localized globally (particles uniform over free space).",
    )
    parser.add_argument("--map", type=Path, help="map: ROS .yaml, CMU .dat[.gz], or an image (or --map-topic)")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--log", type=Path, help="CMU log (robotdata*.log[.gz])")
    source.add_argument("--bag", type=Path, help="ROS 1 .bag file or ROS 2 bag directory (sqlite3 or MCAP)")
    parser.add_argument("--out", type=Path, help="output directory (created)")
    parser.add_argument("--config", type=Path, help="configuration file (see `localizer config`)")
    parser.add_argument("--particles", type=int, help="number of particles")
    parser.add_argument("--beams", type=int, help="beams per scan used by the sensor model (0 = all)")
    parser.add_argument("--method", help="ray casting: bl, rm, cddt, pcddt or glt")
    parser.add_argument("--seed", type=int, help="random seed")
    parser.add_argument("--initial-pose", type=float, nargs=3, metavar=("X", "Y", "THETA"),
                        help="start tracking around this map pose (metres, radians) instead of global localization")
    parser.add_argument("--threads", type=int, help="ray-casting threads (0 = all cores)")
    parser.add_argument("--animate", action="store_true", help="also write replay.mp4 (replay.gif without ffmpeg)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no report")
    parser.add_argument("--landmarks", type=Path, metavar="FILE",
                        help="landmark map (YAML list of id, x, y): the log's LM lines update the filter")
    parser.add_argument("--skip-bad-lines", action="store_true", help="skip malformed log lines instead of stopping")
    bag_run.add_arguments(parser)
    parser.set_defaults(func=run)


def build_config(args: argparse.Namespace) -> RunConfig:
    """The configuration: defaults, then the ``--config`` file, then the flags."""
    config = load_config(args.config) if args.config is not None else RunConfig()
    flags = {
        "particles": args.particles,
        "seed": args.seed,
        "scan.beams": args.beams,
        "ray_casting.method": args.method,
        "ray_casting.threads": args.threads,
    }
    return config.with_filter(**{k: v for k, v in flags.items() if v is not None})


def _output_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise LocalizerError(f"--out {path}: exists and is not a directory") from None
    except OSError as error:
        raise LocalizerError(f"--out {path}: cannot create: {error.strerror or error}") from None
    return path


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
    path.write_text(json.dumps(summary, indent=2) + "\n")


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
        map = load_map(args.map)
    else:
        from localizer.io.ros_bag import read_map_topic

        map = read_map_topic(args.bag, args.map_topic)
    out = _output_dir(args.out)
    reader = bag_run.open_reader(args) if args.bag is not None else read_cmu_log(
        args.log, laser=config.laser, skip_bad_lines=args.skip_bad_lines)

    callbacks = []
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
    result_bag = bag_run.ResultRecorder(out, reader) if args.bag is not None and args.out_bag else None
    if result_bag is not None:
        callbacks.append(result_bag)

    def on_scan(step: ReplayStep) -> None:
        for callback in callbacks:
            callback(step)

    try:
        with reader:
            result = replay(
                map,
                reader,
                config.filter,
                initial_pose=np.array(args.initial_pose) if args.initial_pose else None,
                tum_path=out / "trajectory.tum",
                convergence=config.convergence,
                on_scan=on_scan if callbacks else None,
                source=str(args.log if args.bag is None else args.bag),
                keep_ranges=args.bag is None,
                landmarks=landmarks,
            )
    finally:
        if bar is not None:
            bar.close()
        if result_bag is not None:
            result_bag.close()
    bad_lines = getattr(reader, "bad_lines", [])
    bag = bag_run.summary(reader) if args.bag is not None else None

    write_summary(out / "summary.json", args, config, result, bad_lines, bag)
    from localizer.plots import plot_replay

    name = (args.log if args.bag is None else args.bag).name
    plot_replay(out / "trajectory.png", map, result,
                title=f"{name}: {result.scans} scans, {config.filter.particles} particles")
    video = recorder.save(out / "replay.mp4", map) if recorder is not None else None

    if bag is not None and sum(bag["scans_dropped"].values()):
        dropped = bag["scans_dropped"]
        print(f"localizer run: dropped {dropped['before']} scan(s) before the odometry starts and {dropped['after']} "
              "after it ends", file=sys.stderr)
    if bad_lines:
        print(f"localizer run: skipped {len(bad_lines)} malformed line(s), first at line {bad_lines[0]}", file=sys.stderr)
    if not result.converged:
        print("localizer run: warning: the estimate did not converge (see summary.json)", file=sys.stderr)
    if not args.quiet:
        x, y, theta = result.estimate.pose
        converged = f"converged at scan {result.converged_scan}" if result.converged else "did not converge"
        print(f"{result.scans} scans in {result.wall_seconds:.1f} s ({result.scans / result.wall_seconds:.0f} scans/s), "
              f"{converged}; final pose x={x:.2f} m y={y:.2f} m theta={np.degrees(theta):.1f} deg")
        outputs = ["trajectory.tum", "summary.json", "trajectory.png"] + ([video.name] if video else [])
        outputs += [result_bag.path.name + ("" if result_bag.path.suffix else "/")] if result_bag is not None else []
        print(f"wrote {', '.join(outputs)} in {out}")
    return 0
