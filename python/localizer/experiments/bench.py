"""Time one full filter step (predict + update + resample) by particle count, method and threads.

``python -m localizer.experiments.bench [--map MAP] [--particles 1000 10000 100000] [--beams 60]
[--methods rm cddt] [--threads 1 2] [--repeats 7]`` prints a table of medians. The scan is
cast exactly (Bresenham) from a pose in the map; the particles are a tracking cloud around it
(``--init pose``, the filter's default Gaussian) or uniform over free space (``--init global``).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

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


def median_time(fn, repeats: int) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls after one warm-up, seconds."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def bench_step(
    map_: Map, config: FilterConfig, caster: Any, max_range: float, pose: np.ndarray, init: str, repeats: int
) -> dict[str, float]:
    """Median seconds of a full step, of the sensor kernel alone, and of ``estimate()``."""
    config = config.updated({"resampling.threshold": 1.0})  # resample on every step
    pf = ParticleFilter(map_, config, range_max=max_range, caster=caster)
    scan = rangelib.Bresenham(map_.grid, max_range).calc_range_repeat_angles(compose(pose, LASER_POSE)[None], SCAN_ANGLES)[0]
    delta = np.array([0.05, 0.0, 0.01])

    def reset() -> None:
        if init == "global":
            pf.initialize_global()
        else:
            pf.initialize_pose(pose)

    reset()
    start = pf.particles.copy()

    def step() -> None:
        pf.particles = start.copy()
        pf.weights = np.full(pf.n, 1.0 / pf.n)
        pf.predict(delta)
        pf.update(scan, SCAN_ANGLES, laser_pose=LASER_POSE)

    observed, angles = config.scan.select(scan, SCAN_ANGLES, 0.0, max_range)
    step_s = median_time(step, repeats)
    kernel_s = median_time(lambda: pf.sensor_model.log_weights(start, observed, angles, LASER_POSE), repeats)
    estimate_s = median_time(pf.estimate, repeats)
    copy_s = median_time(lambda: start.copy(), repeats)
    return {"step": step_s - copy_s, "kernel": kernel_s, "estimate": estimate_s}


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
    args = parser.parse_args(argv)

    map_ = load_map(args.map)
    pose = np.array(args.pose)
    print(f"map {args.map} {map_.shape}, K = {args.beams} beams, init {args.init}, max range {args.max_range} m, "
          f"median of {args.repeats}")
    # The beam model once per ray-casting method (its caster built once); another model casts no rays.
    methods = args.methods if args.sensor_model == "beam" else [None]
    for method in methods:
        start = time.perf_counter()
        caster = make_caster(map_.grid, method, args.max_range) if method is not None else None
        label = method or args.sensor_model
        print(f"{label}: built in {time.perf_counter() - start:.2f} s")
        print(f"{'method':>7} {'threads':>7} {'N':>8} {'step ms':>9} {'Hz':>8} {'kernel ms':>10} {'Mrays/s':>8} {'estimate ms':>12}")
        for threads in args.threads:
            for n in args.particles:
                config = FilterConfig(particles=n, sensor_model=args.sensor_model).updated(
                    {"scan.beams": args.beams, "ray_casting.method": method or "cddt", "ray_casting.threads": threads}
                )
                t = bench_step(map_, config, caster, args.max_range, pose, args.init, args.repeats)
                print(f"{label:>7} {threads:>7} {n:>8} {1e3 * t['step']:>9.2f} {1 / t['step']:>8.1f} "
                      f"{1e3 * t['kernel']:>10.2f} {n * args.beams / t['kernel'] / 1e6:>8.2f} {1e3 * t['estimate']:>12.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
