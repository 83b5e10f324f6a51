"""``localizer demo``: simulate a drive, localize it globally, and check the result.

With no arguments it needs no files: it builds the procedural floor of :mod:`localizer.sim.demo_map`,
simulates a 60 s drive with "some" noise (:mod:`localizer.sim.simulator`), replays the log through the
filter from a uniform initial cloud (:func:`localizer.replay.replay`, the loop of
``localizer run``), evaluates the trajectory against the ground truth (:mod:`localizer.eval.evaluate`)
and writes into ``--out``: the drive (``log.log``, or the bag), ``ground_truth.tum``,
``simulation.json``, ``trajectory.tum``, ``summary.json``, ``eval.json``, ``trajectory.png``,
``errors.png`` and ``report.txt`` (what it printed), replacing an earlier demo's files there.
Exits 1 if the filter does not localize the robot.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from localizer.commands.map_args import add_map_arguments, load_map_of, map_config
from localizer.core.sensors import SENSOR_MODELS

#: Everything the demo may write into --out (an earlier demo's are removed first).
OUTPUTS = ("log.log", "drive.bag", "drive/", "ground_truth.tum", "simulation.json", "trajectory.tum", "summary.json",
           "eval.json", "trajectory.png", "errors.png", "report.txt")
#: The demo's drive.
DURATION = 60.0
NOISE = "some"
#: Filter settings of the demo on top of the run defaults. Global localization on a whole floor
#: needs a dense initial cloud: 5000 particles with a 10x initial cloud that KLD-sampling
#: shrinks once the robot is found (enough on this floor; the Wean logs' defaults use 40x). The
#: giant lookup table (built in a second or two here), few beams and an update every 40 cm (or
#: 0.3 rad) keep it to seconds. The sensor table of one map cell per table cell spanning the 20 m
#: range, sigma_hit (6 cells of the floor's 5 cm) and the squash are pinned: the demo was tuned with
#: them, whatever the run defaults become.
DEMO_FILTER = {
    "particles": 5000,
    "initial_particles_factor": 10.0,
    "ray_casting.method": "glt",
    "scan.beams": 20,
    "update.min_d": 0.4,
    "update.min_a": 0.3,
    "scan.max_range": 20.0,
    "beam.table_width": 401,
    "beam.metres_per_cell": 0.0,
    "beam.sigma_hit": 0.3,
    "beam.squash": 0.1,
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="simulate a drive on a generated floor and localize it globally",
        description="Build a procedural office floor (or load --map), simulate a 60 s drive with 'some' "
        "noise, localize the robot globally with the particle filter and compare with the ground truth. "
        "Exits 1 if the filter fails to localize.",
    )
    parser.add_argument("--map", type=Path, help="use this map instead of the generated floor")
    parser.add_argument("--out", type=Path, default=Path("demo"), help="output directory (default: demo)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the floor, the drive and the filter")
    parser.add_argument("--particles", type=int, help=f"particles (default {DEMO_FILTER['particles']})")
    parser.add_argument("--sensor-model", choices=list(SENSOR_MODELS), help="sensor model (default: the run default, beam)")
    parser.add_argument("--method", help="ray casting: bl, rm, cddt, pcddt or glt (default: the run default)")
    parser.add_argument("--threads", type=int, help="ray-casting threads (0 = all cores)")
    parser.add_argument("--format", choices=["cmu", "ros1", "ros2"], default="cmu",
                        help="record the drive as a CMU log (default), a ROS 1 bag or a ROS 2 bag, and localize from it")
    add_map_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from localizer.eval.evaluate import evaluate, write_metrics
    from localizer.io.cmu_log import read_cmu_log
    from localizer.io.trajectory import read_tum
    from localizer.outputs import OutputDir, partial_path
    from localizer.plots import plot_errors, plot_replay
    from localizer.replay import replay
    from localizer.run_config import RunConfig
    from localizer.sim.demo_map import build_demo_map
    from localizer.sim.simulator import SimulationConfig, simulate

    start = time.perf_counter()
    sim_config = SimulationConfig.with_noise(NOISE, duration=DURATION)
    # The configuration is checked first: a bad flag fails before a minute of simulating.
    overrides = dict(DEMO_FILTER, seed=args.seed)
    flags = {"particles": args.particles, "sensor_model": args.sensor_model, "ray_casting.method": args.method,
             "ray_casting.threads": args.threads}
    overrides.update({k: v for k, v in flags.items() if v is not None})
    config = map_config(args, RunConfig(laser=sim_config.laser)).with_filter(**overrides)
    map = load_map_of(args.map, args, config) if args.map is not None else build_demo_map(args.seed)
    out = OutputDir(args.out, OUTPUTS)
    out.clear()
    report: list[str] = []

    def say(line: str) -> None:
        print(line, flush=True)
        report.append(line)

    where = str(args.map) if args.map is not None else f"generated floor (seed {args.seed})"
    h, w = map.shape
    say(f"map: {where}, {w * map.resolution:.0f} x {h * map.resolution:.0f} m at {map.resolution * 100:.0f} cm")

    sim = simulate(map, sim_config, seed=args.seed)
    log = sim.write(out.path, args.format, map=map)
    for name in (log.name + ("/" if log.is_dir() else ""), "ground_truth.tum", "simulation.json"):
        out.wrote(name)
    say(f"simulated {DURATION:.0f} s drive, noise '{NOISE}', {len(sim.scan_times)} scans")

    if args.format == "cmu":
        records: Any = read_cmu_log(log, laser=config.laser)
    else:
        from localizer.io.ros_bag import BagReader

        records = BagReader(log)
    with records:
        result = replay(map, records, config.filter, tum_path=partial_path(out / "trajectory.tum"),
                        convergence=config.convergence)
    partial_path(out / "trajectory.tum").replace(out / "trajectory.tum")
    out.wrote("trajectory.tum")
    truth = read_tum(out / "ground_truth.tum")
    evaluation = evaluate(*truth, *read_tum(out / "trajectory.tum"))
    metrics = evaluation.metrics()
    write_metrics(out / "eval.json", metrics)
    out.write_text("summary.json", json.dumps({**result.summary(), "parameters": config.to_dict()}, indent=2) + "\n")
    out.wrote("eval.json")
    plot_replay(out / "trajectory.png", map, result, truth=truth[1],
                title=f"demo: global localization, {config.filter.particles} particles")
    plot_errors(out / "errors.png", evaluation, map, title="demo: error against ground truth")
    out.wrote("trajectory.png")
    out.wrote("errors.png")

    conv = metrics["convergence"]
    after = metrics["after_convergence"]
    say(f"localized {result.scans} scans with {config.filter.particles} particles, {config.filter.scan.beams} beams "
        f"in {result.wall_seconds:.1f} s")
    status = 0
    if not conv["converged"]:
        final = float(evaluation.position_error[-1])
        say(f"FAILED: the estimate never stayed within {conv['threshold_m']} m of the truth (final error {final:.2f} m)")
        status = 1
    else:
        # One convergence time, the ground truth's: the first time after which the position
        # error stays under the threshold (summary.json also has the filter's own view).
        say(f"converged after {conv['time_s']:.1f} s of driving (position error under {conv['threshold_m']} m from "
            f"then on); from then on position error rmse {after['ate_position_m']['rmse'] * 100:.1f} cm "
            f"(max {after['ate_position_m']['max'] * 100:.1f} cm), heading rmse {after['ate_heading_deg']['rmse']:.2f} deg")
    out.wrote("report.txt")
    say(f"{out.listing()} (total {time.perf_counter() - start:.1f} s)")
    out.write_text("report.txt", "\n".join(report) + "\n")
    return status
