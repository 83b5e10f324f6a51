"""Time one full filter step (predict + update + resample) by particle count, method and threads.

``python -m localizer.bench [--map MAP] [--particles 1000 10000 100000] [--beams 60]
[--methods rm cddt] [--threads 1 2] [--repeats 7]`` prints a table of medians. The scan is
cast exactly (Bresenham) from a pose in the map; the particles are a tracking cloud around it
(``--init pose``, the filter's default Gaussian) or uniform over free space (``--init global``).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from typing import Any

import numpy as np
import rangelib

from localizer.casters import METHODS, make_caster
from localizer.filter import FilterConfig, ParticleFilter
from localizer.maps import Map, load_map
from localizer.motion_model import compose

DEFAULT_MAP = "../shared/data/mit-stata/basement_fixed.map.yaml"
DEFAULT_POSE = (-20.0, -0.6, np.pi)  # in basement_fixed's south corridor
SCAN_ANGLES = np.linspace(-3 * np.pi / 4, 3 * np.pi / 4, 181)  # a 270-degree laser, as the RACECAR's


def median_time(fn, repeats: int) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls after one warm-up, seconds."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def bench_step(map_: Map, config: FilterConfig, caster: Any, pose: np.ndarray, init: str, repeats: int) -> dict[str, float]:
    """Median seconds of a full step, of the sensor kernel alone, and of ``estimate()``."""
    pf = ParticleFilter(map_, replace(config, resample_threshold=1.0), caster=caster)  # resample on every step
    scan = rangelib.Bresenham(map_.grid, config.max_range).calc_range_repeat_angles(
        compose(pose, np.array(config.laser_offset))[None], SCAN_ANGLES
    )[0]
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
        pf.update(scan, SCAN_ANGLES)

    step_s = median_time(step, repeats)
    kernel_s = median_time(lambda: pf.sensor_model.weights(start, scan, SCAN_ANGLES), repeats)
    estimate_s = median_time(pf.estimate, repeats)
    copy_s = median_time(lambda: start.copy(), repeats)
    return {"step": step_s - copy_s, "kernel": kernel_s, "estimate": estimate_s}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m localizer.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--map", default=DEFAULT_MAP, help=f"map file (default {DEFAULT_MAP}, from the project root)")
    parser.add_argument("--pose", type=float, nargs=3, default=DEFAULT_POSE, help="true pose x y theta (m, rad)")
    parser.add_argument("--particles", type=int, nargs="+", default=[1000, 10000, 100000])
    parser.add_argument("--beams", type=int, default=60)
    parser.add_argument("--methods", nargs="+", default=None, help="default: rm and every other method rangelib has")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--max-range", type=float, default=20.0)
    parser.add_argument("--init", choices=("pose", "global"), default="pose")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)

    map_ = load_map(args.map)
    methods = args.methods or [m for m, (cls, _) in METHODS.items() if m != "bl" and hasattr(rangelib, cls)]
    pose = np.array(args.pose)
    print(f"map {args.map} {map_.shape}, K = {args.beams} beams, init {args.init}, max range {args.max_range} m, "
          f"median of {args.repeats}")
    for method in methods:
        start = time.perf_counter()
        caster = make_caster(map_.grid, method, args.max_range)
        print(f"{method}: built in {time.perf_counter() - start:.2f} s")
        print(f"{'method':>7} {'threads':>7} {'N':>8} {'step ms':>9} {'Hz':>8} {'kernel ms':>10} {'Mrays/s':>8} {'estimate ms':>12}")
        for threads in args.threads:
            for n in args.particles:
                config = FilterConfig(particles=n, beams=args.beams, method=method, threads=threads, max_range=args.max_range)
                t = bench_step(map_, config, caster, pose, args.init, args.repeats)
                print(f"{method:>7} {threads:>7} {n:>8} {1e3 * t['step']:>9.2f} {1 / t['step']:>8.1f} "
                      f"{1e3 * t['kernel']:>10.2f} {n * args.beams / t['kernel'] / 1e6:>8.2f} {1e3 * t['estimate']:>12.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
