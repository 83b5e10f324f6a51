"""Benchmark of the likelihood field kernel beside the beam model's fused GLT kernel (and Beluga's).

Run ``python -m localizer.experiments.likelihood_field_bench`` from the project root (``--help`` for the
flags). On one map (a ROS map_server YAML, read with ``localizer.io.maps.load_map``; the default is
the MIT Stata basement), for each particle cloud -- ``tracking``, Gaussian around a pose in free
space (0.5 m, 0.4 rad, as ``localizer.experiments.bench``), and ``spread``, uniform over free cells with
uniform headings -- it times, in round-robin so that drift hits all alike:

- ``rangelib.LikelihoodField(grid, max_dist).eval_sensor_model`` (sigma_hit 0.1 m, z_hit 0.9,
  z_rand 0.1, max_dist 2 m: the parameters of Beluga's side-by-side harness);
- ``rangelib.GiantLUT(grid, max_range, theta_bins).eval_sensor_model`` with a
  ``rangelib.SensorTable`` made once (a random 201 x 201 table, as ``rangelib.bench``);

at each thread count, both filling one preallocated ``out``, and prints medians (ms, ns per beam, Mbeams/s) and the ratios;
and the likelihood field with no beam (the call's fixed and per-pose costs: the thread pool's
wake-up, the poses' frames) as a share of its full call. With
``--beluga DEST/lf_bench`` (built by ``../shared/tools/beluga/build.sh DEST``) it also times
Beluga's ``LikelihoodFieldModel`` on one thread on the same grid (occupied / free / unknown),
poses (in the grid frame) and scan endpoints, in the same run.

The scan is cast exactly (Bresenham) from the cloud's centre, ``--beams`` beams over 270
degrees; every beam is weighed by every model (range_max is set past the cast's maximum range,
so a beam that hit nothing counts too).
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from typing import Callable, Sequence

import numpy as np

import rangelib

DEFAULT_MAP = "../shared/data/mit-stata/basement_fixed.map.yaml"
DEFAULT_POSE = (-20.0, -0.6, np.pi)  # in basement_fixed's south corridor, as localizer.bench
LF_PARAMS = dict(sigma_hit=0.1, z_hit=0.9, z_rand=0.1)


def clouds(map_, pose: np.ndarray, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The tracking and spread clouds, (n, 3) world poses each."""
    tracking = pose + rng.normal(0.0, 1.0, (n, 3)) * [0.5, 0.5, 0.4]
    rows, cols = np.nonzero(map_.free)
    pick = rng.integers(0, len(rows), n)
    uv = np.c_[cols[pick] + rng.uniform(0, 1, n), rows[pick] + rng.uniform(0, 1, n)]
    spread = np.c_[map_.grid.cell_to_world(uv), rng.uniform(-np.pi, np.pi, n)]
    return {"tracking": tracking, "spread": spread}


def beluga_seconds(bench: str, map_, poses: np.ndarray, angles: np.ndarray, scan: np.ndarray, repeats: int) -> float:
    """Median seconds of Beluga's likelihood field weighting `poses` on one thread (its harness)."""
    occupied = map_.grid.occupied  # the obstacles the other kernels see
    grid = np.where(occupied, 1, np.where(map_.free, 0, 2)).astype(np.uint8)
    h, w = grid.shape
    res = map_.resolution
    uv = map_.grid.world_to_cell(poses[:, :2])  # the harness's grid has its origin at (0, 0, 0)
    grid_poses = np.c_[uv * res, poses[:, 2] - map_.origin[2]]
    with tempfile.TemporaryDirectory() as d:
        grid.tofile(f"{d}/grid.u8")
        grid_poses.astype(np.float64).tofile(f"{d}/poses.f64")
        np.c_[scan * np.cos(angles), scan * np.sin(angles)].astype(np.float64).tofile(f"{d}/pts.f64")
        out = subprocess.run(
            [bench, f"{d}/grid.u8", str(h), str(w), str(res), f"{d}/poses.f64", str(len(poses)), f"{d}/pts.f64",
             str(len(angles)), str(repeats)],
            capture_output=True, text=True, check=True,
        ).stdout.split()
    return float(out[0])


def round_robin(calls: dict[str, Callable[[], object]], runs: int, cpu: set[str] = set()) -> dict[str, float]:
    """Median seconds of each call, timed in turn `runs` times after one warm-up each: by wall
    clock, or for the names in `cpu` by this thread's CPU time."""
    for call in calls.values():
        call()
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(runs):
        for name, call in calls.items():
            clock = time.thread_time if name in cpu else time.perf_counter
            start = clock()
            call()
            times[name].append(clock() - start)
    return {name: float(np.median(t)) for name, t in times.items()}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m localizer.experiments.likelihood_field_bench", description=__doc__.split("\n")[0])
    parser.add_argument("--map", default=DEFAULT_MAP, help=f"ROS map_server YAML (default {DEFAULT_MAP})")
    parser.add_argument("--pose", type=float, nargs=3, default=DEFAULT_POSE, help="cloud centre and scan pose x y theta")
    parser.add_argument("--particles", type=int, default=10_000, help="N (10000)")
    parser.add_argument("--beams", type=int, default=60, help="K (60)")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="thread counts (1 2)")
    parser.add_argument("--max-range", type=float, default=20.0, help="cast and GLT maximum range, m (20)")
    parser.add_argument("--max-dist", type=float, default=2.0, help="likelihood field distance cap, m (2)")
    parser.add_argument("--theta-bins", type=int, default=108, help="GLT heading bins (108)")
    parser.add_argument("--clouds", nargs="+", default=["tracking", "spread"], choices=["tracking", "spread"])
    parser.add_argument("--runs", type=int, default=9, help="timed runs; medians shown (9)")
    parser.add_argument("--beluga", default=None, help="path of Beluga's lf_bench harness (optional)")
    parser.add_argument("--cpu-clock", action="store_true",
                        help="time 1-thread runs by this thread's CPU time (for a shared machine; Beluga's stay wall)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    from localizer.io.maps import load_map

    map_ = load_map(args.map)
    grid = map_.grid
    rng = np.random.default_rng(args.seed)
    pose = np.asarray(args.pose, float)
    angles = np.linspace(-3 * np.pi / 4, 3 * np.pi / 4, args.beams)
    scan = rangelib.Bresenham(grid, args.max_range).calc_range_repeat_angles(
        pose[None], angles, out=np.empty((1, args.beams)))[0]
    start = time.perf_counter()
    lf = rangelib.LikelihoodField(grid, args.max_dist)
    lf_build = time.perf_counter() - start
    start = time.perf_counter()
    glt = rangelib.GiantLUT(grid, args.max_range, args.theta_bins)
    glt_build = time.perf_counter() - start
    table = rangelib.SensorTable(rng.uniform(0.01, 1.0, (201, 201)))
    mpc = args.max_range / 200
    n, k = args.particles, args.beams
    print(f"map {args.map} {grid.shape}, N = {n}, K = {k}, median of {args.runs}; LikelihoodField built in "
          f"{lf_build:.3f} s ({lf.memory_bytes / 2**20:.1f} MiB), GiantLUT({args.theta_bins} bins) in {glt_build:.2f} s"
          + ("; LF and GLT 1-thread rows by CPU time" if args.cpu_clock else ""))
    print("| cloud | kernel | threads | ms | ns/beam | Mbeams/s | LF speed-up |")
    print("|---|---|---|---|---|---|---|")
    for cloud, poses in clouds(map_, pose, n, rng).items():
        if cloud not in args.clouds:
            continue
        calls: dict[str, Callable[[], object]] = {}
        out = np.empty(n)  # both fill one array, as a filter would: the allocator is not timed
        for t in args.threads:
            calls[f"LF {t}"] = lambda t=t: lf.eval_sensor_model(
                poses, angles, scan, **LF_PARAMS, range_max=args.max_range + 1.0, threads=t, out=out)
            calls[f"GLT {t}"] = lambda t=t: glt.eval_sensor_model(
                poses, angles, scan, table, metres_per_cell=mpc, log=True, threads=t, out=out)
            calls[f"LF-0-beams {t}"] = lambda t=t: lf.eval_sensor_model(
                poses, angles[:0], scan[:0], **LF_PARAMS, range_max=args.max_range + 1.0, threads=t, out=out)
        one_thread = {name for name in calls if name.endswith(" 1")} if args.cpu_clock else set()
        seconds = round_robin(calls, args.runs, one_thread)
        if args.beluga:
            seconds["Beluga 1"] = beluga_seconds(args.beluga, map_, poses, angles, scan, args.runs)
        for name, s in seconds.items():
            kernel, t = name.split()
            lf_s = seconds[f"LF {t}"] if f"LF {t}" in seconds else seconds["LF 1"]
            if kernel == "LF-0-beams":
                print(f"| {cloud} | {kernel} | {t} | {s * 1e3:.3f} | - | - | {s / lf_s:.0%} of LF's call |")
                continue
            ratio = "" if kernel == "LF" else f"{s / lf_s:.2f}x"
            print(f"| {cloud} | {kernel} | {t} | {s * 1e3:.3f} | {s / (n * k) * 1e9:.2f} | {n * k / s / 1e6:.0f} | {ratio} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
