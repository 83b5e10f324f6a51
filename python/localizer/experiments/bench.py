"""Time one full filter step (predict + update + resample) by particle count, method and threads.

``python -m localizer.experiments.bench [--map MAP] [--particles 1000 10000 100000] [--beams 60]
[--methods rm cddt] [--threads 1 2] [--repeats 7] [--theta-bins B] [--cpu-clock] [--peer DEST]``
prints a table of medians: the step, its sensor kernel alone, their ratio, the estimate, the
prediction alone (so that the step less its kernel and its prediction is the update's core call:
weighing, KLD-sampling's count and the resampling), and with ``--peer`` the range_libc peer's
step timed right after each of ours. The scan is
cast exactly (Bresenham) from a pose in the map; the particles are a tracking cloud around it
(``--init pose``, the filter's default Gaussian) or uniform over free space (``--init global``).
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import time
from typing import Any, Callable

import numpy as np
import rangelib

from localizer.core.casters import METHODS, make_caster
from localizer.core.config import FilterConfig
from localizer.core.filter import ParticleFilter
from localizer.core.sensors import SENSOR_MODELS
from localizer.core.grid_map import Map
from localizer.core.se2 import compose
from localizer.io.maps import load_map

DEFAULT_MAP = "../shared/data/mit-stata/basement_fixed.map.yaml"
DEFAULT_POSE = (-20.0, -0.6, np.pi)  # in basement_fixed's south corridor
SCAN_ANGLES = np.linspace(-3 * np.pi / 4, 3 * np.pi / 4, 181)  # a 270-degree laser, as the RACECAR's
LASER_POSE = np.array([0.25, 0.0, 0.0])  # its mount on the robot, metres and radians
PEER_SCRIPT = "../shared/tools/range_libc/peer_step.py"


def median_time(fn: Callable[[], Any], repeats: int, clock: Callable[[], float], setup: Callable[[], Any] | None = None) -> float:
    """Median ``clock`` time of ``fn()`` over ``repeats`` calls after one warm-up, seconds;
    ``setup()`` runs untimed before each call."""
    times = []
    for i in range(repeats + 1):
        if setup is not None:
            setup()
        start = clock()
        fn()
        if i:
            times.append(clock() - start)
    return float(np.median(times))


def bench_step(
    map_: Map, config: FilterConfig, caster: Any, max_range: float, pose: np.ndarray, init: str, repeats: int,
    clock: Callable[[], float] = time.perf_counter,
) -> dict[str, float]:
    """Median seconds of a full step (predict, update, resample), of its sensor kernel alone
    (on the same particles, into the same scratch), of its prediction alone, and of
    ``estimate()``."""
    config = config.updated({"resampling.threshold": 1.0})  # resample on every step
    pf = ParticleFilter(map_, config, range_max=max_range, caster=caster)
    scan = rangelib.Bresenham(map_.grid, max_range).calc_range_repeat_angles(compose(pose, LASER_POSE)[None], SCAN_ANGLES)[0]
    delta = np.array([0.05, 0.0, 0.01])
    if init == "global":
        pf.initialize_global()
    else:
        pf.initialize_pose(pose)
    # Each step starts from the cloud a resampling leaves (copies side by side), of N particles.
    pf.update(scan, SCAN_ANGLES, laser_pose=LASER_POSE)
    pf.core.resample(config.resampler, config.particles, threads=config.ray_casting.threads)
    start = np.array(pf.particles)

    def reset() -> None:  # every step from the same cloud (KLD-sampling would shrink it)
        pf.particles = start

    def step() -> None:
        pf.predict(delta)
        pf.update(scan, SCAN_ANGLES, laser_pose=LASER_POSE)

    observed, angles = config.scan.select(scan, SCAN_ANGLES, 0.0, max_range)

    def kernel() -> None:  # into the core's scratch, as the step's
        pf.sensor_model.log_weights(pf.particles, observed, angles, LASER_POSE, out=pf.core.log_likelihoods())

    def predict() -> None:
        pf.predict(delta)

    # The step and its parts alone in turns, so that all see the same machine (its load, what a
    # process run between rows left in the caches); after one warm-up round, medians.
    times: dict[str, list[float]] = {"kernel": [], "step": [], "predict": []}
    for i in range(repeats + 1):
        for name, fn in (("kernel", kernel), ("step", step), ("predict", predict)):
            reset()
            start_time = clock()
            fn()
            if i:
                times[name].append(clock() - start_time)
    reset()
    return {**{name: float(np.median(t)) for name, t in times.items()}, "estimate": median_time(pf.estimate, repeats, clock)}


def peer_step(rangelibc: str, map_png: str, particles: int, beams: int, bins: int, max_range_px: int, repeats: int) -> float:
    """Median seconds of the range_libc peer's step (``../shared/tools/range_libc/peer_step.py``,
    run by the interpreter of its build ``rangelibc``), GLT at ``bins``."""
    out = subprocess.run(
        [f"{rangelibc}/venv/bin/python", PEER_SCRIPT, "--rangelibc", rangelibc, "--map", map_png, "--method", "glt",
         "--particles", str(particles), "--beams", str(beams), "--bins", str(bins), "--max-range-px", str(max_range_px),
         "--repeats", str(repeats)],
        check=True, capture_output=True, text=True,
    )
    return float(out.stdout.split()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m localizer.experiments.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--map", default=DEFAULT_MAP, help=f"map file (default {DEFAULT_MAP}, from the project root)")
    parser.add_argument("--pose", type=float, nargs=3, default=DEFAULT_POSE, help="true pose x y theta (m, rad)")
    parser.add_argument("--particles", type=int, nargs="+", default=[1000, 10000, 100000])
    parser.add_argument("--beams", type=int, default=60)
    parser.add_argument("--methods", nargs="+", default=[m for m in METHODS if m != "bl"], choices=list(METHODS),
                        help="default: every method but bl")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--max-range", type=float, default=20.0)
    parser.add_argument("--sensor-model", choices=list(SENSOR_MODELS), default="beam",
                        help="sensor model; --methods are the beam model's ray casters (default beam)")
    parser.add_argument("--init", choices=("pose", "global"), default="pose")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--theta-bins", type=int, default=0, help="heading bins of cddt / glt (default: rangelib's)")
    parser.add_argument("--cpu-clock", action="store_true", help="time by process CPU time (all threads' CPU summed)")
    parser.add_argument("--peer", metavar="DEST", help="also time the range_libc peer step built in DEST (GLT at "
                        "--theta-bins or 108, on --peer-map, max range --max-range in its pixels), after each of ours")
    parser.add_argument("--peer-map", default="../shared/data/mit-stata/basement_fixed.png", help="the peer's map image")
    args = parser.parse_args(argv)

    map_ = load_map(args.map)
    pose = np.array(args.pose)
    clock = time.process_time if args.cpu_clock else time.perf_counter
    print(f"map {args.map} {map_.shape}, K = {args.beams} beams, init {args.init}, max range {args.max_range} m, "
          f"median of {args.repeats}, {'CPU' if args.cpu_clock else 'wall'} clock")
    # The beam model once per ray-casting method (its caster built once); another model casts no rays.
    methods = args.methods if args.sensor_model == "beam" else [None]
    for method in methods:
        start = time.perf_counter()
        caster = make_caster(map_.grid, method, args.max_range, args.theta_bins) if method is not None else None
        label = method or args.sensor_model
        print(f"{label}: built in {time.perf_counter() - start:.2f} s")
        print(f"{'method':>16} {'threads':>7} {'N':>8} {'step ms':>9} {'Hz':>8} {'kernel ms':>10} {'step/kernel':>11} "
              f"{'estimate ms':>12} {'predict ms':>11}" + (f" {'peer ms':>8} {'vs peer':>8}" if args.peer else ""))
        for threads in args.threads:
            for n in args.particles:
                config = FilterConfig(particles=n, sensor_model=args.sensor_model).updated(
                    {"scan.beams": args.beams, "ray_casting.method": method or "cddt", "ray_casting.threads": threads,
                     "ray_casting.theta_bins": args.theta_bins}
                )
                t = bench_step(map_, config, caster, args.max_range, pose, args.init, args.repeats, clock)
                line = (f"{label:>16} {threads:>7} {n:>8} {1e3 * t['step']:>9.2f} {1 / t['step']:>8.1f} "
                        f"{1e3 * t['kernel']:>10.2f} {t['step'] / t['kernel']:>11.2f} {1e3 * t['estimate']:>12.2f} "
                        f"{1e3 * t['predict']:>11.3f}")
                if args.peer:
                    peer = peer_step(args.peer, args.peer_map, n, args.beams, args.theta_bins or 108,
                                     int(round(args.max_range / map_.resolution)), max(args.repeats, 7))
                    line += f" {1e3 * peer:>8.2f} {peer / t['step']:>7.2f}x"
                print(line, flush=True)
    print(f"peak memory (maxrss) {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
