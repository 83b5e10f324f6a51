"""Benchmark of the ray casters on one map: build time, memory, throughput and accuracy.

Run ``python -m rangelib.bench --map PATH.png`` (``--help`` for the flags). It prints one table
with, per method: build seconds, structure memory, Mrays/s of ``calc_range_many`` (random
queries), ``calc_range_repeat_angles`` (1000 poses x 100 beams) and ``eval_sensor_model``
(1000 x 100, a 201 x 201 table, prepared once as a ``SensorTable`` unless ``--sensor-table
array``) at 1 and 2 threads (medians of ``--runs`` runs), and accuracy
against an exact caster (Bresenham, or with ``--exact numpy`` the numpy reference
``rangelib.reference``, which BL and RM are then measured against too): the share of rays
within 0.5 / 1 / 2 cells and the mean absolute error in cells.

With ``--range-libc DEST`` (a range_libc build, /work/shared/tools/range_libc/build.sh) it also
builds range_libc's method of the same name on the same map, max range and theta bins, times its
three calls on the same queries (``rangelib.range_libc_peer`` runs ``range_libc_worker`` in
range_libc's venv; each round calls ours at 1 thread, then theirs), and prints our 1-thread
Mrays/s beside range_libc's with the ratio, and both libraries' accuracy against the same exact
ranges. The map must be square (range_libc fails on others).

Queries are uniform over the map rectangle with uniform headings in [-pi, pi), from a seeded
generator; the beam fans span [-pi/2, pi/2]. Dark pixels (< 128) of the image are occupied,
everything else (including grey "unknown") free.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from PIL import Image

import rangelib
from rangelib.range_libc_peer import RangeLibc
from rangelib.reference import reference_ranges

METHODS = ("bl", "rm", "cddt", "pcddt", "glt")


def load_image_grid(
    path: str | Path, resolution: float, origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> rangelib.OccupancyGrid:
    """Grid of a benchmark image: pixels darker than 128 are occupied; the top row is largest y.

    Parameters
    ----------
    path : str or Path
        PNG (or any image PIL reads; colour is converted to grey).
    resolution : float
        Metres per pixel.
    origin : (float, float, float)
        World pose of the lower-left corner, metres and radians.
    """
    Image.MAX_IMAGE_PIXELS = None  # the scale-test maps have 120 M pixels
    with Image.open(path) as image:
        grey = np.asarray(image.convert("L"))
    return rangelib.OccupancyGrid(np.flipud(grey < 128), resolution, origin)


def random_poses(grid: rangelib.OccupancyGrid, n: int, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
    """Poses uniform over the grid's world rectangle, headings uniform in [-pi, pi).

    Parameters
    ----------
    margin : float
        Grow the rectangle by this fraction of its size on each side (queries from outside).

    Returns
    -------
    ndarray, shape (n, 3)
        ``(x, y, theta)``, metres and radians, world frame.
    """
    h, w = grid.shape
    uv = np.c_[rng.uniform(-margin * w, (1 + margin) * w, n), rng.uniform(-margin * h, (1 + margin) * h, n)]
    return np.c_[grid.cell_to_world(uv), rng.uniform(-np.pi, np.pi, n)]


def build_method(name: str, grid: rangelib.OccupancyGrid, max_range: float, theta_bins: int):
    """The method ``name`` (one of METHODS) for ``grid``; max_range in metres."""
    if name == "bl":
        return rangelib.Bresenham(grid, max_range)
    if name == "rm":
        return rangelib.RayMarching(grid, max_range)
    if name in ("cddt", "pcddt"):
        return rangelib.CDDT(grid, max_range, theta_bins, prune=name == "pcddt")
    if name == "glt":
        return rangelib.GiantLUT(grid, max_range, theta_bins)
    raise ValueError(f"unknown method {name!r}; choose from {', '.join(METHODS)}")


def timer(call: Callable[[], object], cpu: bool) -> Callable[[], float]:
    """A function that runs ``call`` once and returns its wall-clock (or this thread's CPU) seconds."""
    clock = time.thread_time if cpu else time.perf_counter

    def run() -> float:
        start = clock()
        call()
        return clock() - start

    return run


def round_robin(timers: Sequence[Callable[[], float]], runs: int) -> list[float]:
    """Median seconds of each timer over ``runs`` rounds, each round calling every timer in turn.

    Each timer is called once first to warm caches and pages. Alternating the calls exposes
    them to the same load on a shared machine.
    """
    for run in timers:
        run()
    rounds = [[run() for run in timers] for _ in range(runs)]
    return [float(np.median(column)) for column in zip(*rounds)]


def median_seconds(call: Callable[[], object], runs: int, cpu: bool) -> float:
    """Median over ``runs`` calls of the wall-clock (or this thread's CPU) seconds of ``call``."""
    return round_robin([timer(call, cpu)], runs)[0]


@dataclass
class PeerRow:
    """range_libc's figures for one method, measured in the same run: build CPU seconds, Mrays/s
    keyed by call (1 thread), accuracy against the same exact caster."""

    build_s: float
    rates: dict[str, float]
    within: tuple[float, float, float]
    mean_error: float


@dataclass
class Row:
    """One method's line of the table; rates in Mrays/s keyed by (call, threads)."""

    method: str
    build_s: float
    memory_mib: float
    rates: dict[tuple[str, int], float]
    within: tuple[float, float, float] | None  # shares within 0.5, 1, 2 cells
    mean_error: float | None  # cells
    peer: PeerRow | None = None  # range_libc's, with --range-libc


def accuracy(ranges_cells: np.ndarray, exact_cells: np.ndarray) -> tuple[tuple[float, float, float], float]:
    """Shares of rays within 0.5 / 1 / 2 cells of the exact ranges, and the mean absolute error (cells)."""
    error = np.abs(ranges_cells - exact_cells)
    shares = [float(np.mean(error <= e)) for e in (0.5, 1.0, 2.0)]
    return (shares[0], shares[1], shares[2]), float(np.mean(error))


def measure(
    grid: rangelib.OccupancyGrid,
    methods: Sequence[str],
    max_range_cells: float,
    theta_bins: int,
    queries: int,
    runs: int,
    seed: int,
    cpu_clock: bool,
    exact_caster: str = "bl",
    sensor_table: str = "prepared",
    peer: RangeLibc | None = None,
    peer_dir: Path | None = None,
) -> list[Row]:
    """Builds and times each method; see the module docstring for what is measured.

    ``sensor_table`` is what ``eval_sensor_model`` is given: a ``rangelib.SensorTable`` made once
    ("prepared", as the localizer does) or the array itself ("array": its rows' logs on each call).
    With ``peer`` (and ``peer_dir``, a folder for the files it is handed), range_libc's method of
    the same name is built on the same map and timed on the same queries, its calls alternating
    with our 1-thread calls in each round.
    """
    rng = np.random.default_rng(seed)
    res = grid.resolution
    max_range = max_range_cells * res
    poses = random_poses(grid, queries, rng)
    fan_poses = random_poses(grid, 1000, rng)
    angles = np.linspace(-np.pi / 2, np.pi / 2, 100)
    observed = rng.uniform(0, max_range, 100)
    table_array = rng.uniform(0.01, 1.0, (201, 201))
    table = rangelib.SensorTable(table_array) if sensor_table == "prepared" else table_array
    if exact_caster == "numpy":
        exact = reference_ranges(grid, max_range, poses)
    else:
        exact = rangelib.Bresenham(grid, max_range).calc_range_many(poses, out=np.empty(queries))
    if peer is not None:
        if peer_dir is None:
            raise ValueError("peer_dir is needed with peer")
        peer.load(grid, peer_dir, poses, fan_poses, angles, observed, table_array)
    rows = []
    for name in methods:
        start = time.perf_counter()
        method = build_method(name, grid, max_range, theta_bins)
        build_s = time.perf_counter() - start
        memory = method.memory_bytes
        many = np.empty(queries, np.float32)
        fan = np.empty((1000, 100), np.float32)
        calls = {
            "many": (queries, lambda t: method.calc_range_many(poses, out=many, threads=t)),
            "repeat": (100_000, lambda t: method.calc_range_repeat_angles(fan_poses, angles, out=fan, threads=t)),
            "sensor": (100_000, lambda t: method.eval_sensor_model(fan_poses, angles, observed, table, threads=t)),
        }
        peer_build = peer.build(name, max_range_cells, theta_bins) if peer is not None else 0.0
        rates, peer_rates = {}, {}
        for call, (rays, run) in calls.items():
            for threads in (1, 2):
                timers = [timer(lambda: run(threads), cpu_clock and threads == 1)]
                if peer is not None and threads == 1:
                    timers.append(lambda: peer.time(call, cpu_clock))
                seconds = round_robin(timers, runs)
                rates[call, threads] = rays / seconds[0] / 1e6
                if len(seconds) == 2:
                    peer_rates[call] = rays / seconds[1] / 1e6
        within, mean_error = None, None
        if name != "bl" or exact_caster == "numpy":
            within, mean_error = accuracy(method.calc_range_many(poses, out=np.empty(queries)) / res, exact / res)
        row = Row(name.upper(), build_s, memory / 2**20, rates, within, mean_error)
        if peer is not None:
            row.peer = PeerRow(peer_build, peer_rates, *accuracy(peer.ranges(), exact / res))
        rows.append(row)
    return rows


def accuracy_cells(within: tuple[float, float, float] | None, mean_error: float | None) -> str:
    """The accuracy columns of a row: the three shares and the mean error; "exact" without them."""
    if within is None or mean_error is None:
        return "exact | exact | exact | 0"
    return " | ".join(f"{100 * w:.1f}%" for w in within) + f" | {mean_error:.3f}"


def format_table(rows: Sequence[Row]) -> str:
    """The rows as a Markdown table."""
    head = (
        "| method | build s | memory MiB | many 1t | many 2t | repeat 1t | repeat 2t | sensor 1t | sensor 2t "
        "| <= 0.5 cell | <= 1 cell | <= 2 cells | mean err cells |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        rates = " | ".join(f"{r.rates[c, t]:.2f}" for c in ("many", "repeat", "sensor") for t in (1, 2))
        accuracy = accuracy_cells(r.within, r.mean_error)
        lines.append(f"| {r.method} | {r.build_s:.3f} | {r.memory_mib:.1f} | {rates} | {accuracy} |")
    return "\n".join(lines)


def format_peer_tables(rows: Sequence[Row]) -> str:
    """Our 1-thread rates against range_libc's (same run) and both accuracies, as Markdown tables."""
    lines = ["| method | call | ours Mrays/s | range_libc Mrays/s | ratio |", "|---|---|---|---|---|"]
    for r in rows:
        assert r.peer is not None
        for call in ("many", "repeat", "sensor"):
            ours, theirs = r.rates[call, 1], r.peer.rates[call]
            lines.append(f"| {r.method} | {call} | {ours:.2f} | {theirs:.2f} | {ours / theirs:.2f}x |")
    lines += [
        "",
        "| method | library | build s | <= 0.5 cell | <= 1 cell | <= 2 cells | mean err cells |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        assert r.peer is not None
        sides = (("rangelib", r.build_s, r.within, r.mean_error),
                 ("range_libc", r.peer.build_s, r.peer.within, r.peer.mean_error))
        for library, build_s, within, error in sides:
            lines.append(f"| {r.method} | {library} | {build_s:.3f} | {accuracy_cells(within, error)} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rangelib.bench", description=__doc__.split("\n")[0])
    parser.add_argument("--map", required=True, help="benchmark image (dark pixels occupied)")
    parser.add_argument("--resolution", type=float, default=0.05, help="metres per pixel (0.05)")
    parser.add_argument("--max-range-cells", type=float, default=500.0, help="maximum range in cells (500)")
    parser.add_argument("--theta-bins", type=int, default=108, help="heading bins of CDDT / GLT (108)")
    parser.add_argument("--queries", type=int, default=1_000_000, help="random queries (1000000)")
    parser.add_argument("--methods", default=",".join(METHODS), help="comma-separated subset of " + ",".join(METHODS))
    parser.add_argument("--runs", type=int, default=5, help="timed runs per figure; the median is shown (5)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--exact", choices=("bl", "numpy"), default="bl",
        help="exact caster for accuracy: Bresenham (bl), or the slow numpy reference (numpy) to check BL and RM too",
    )
    parser.add_argument(
        "--sensor-table", choices=("prepared", "array"), default="prepared",
        help="eval_sensor_model's table: a SensorTable made once (prepared), or the array on each call (array)",
    )
    parser.add_argument(
        "--cpu-clock", action="store_true", help="time 1-thread runs by this thread's CPU time (for a shared machine)"
    )
    parser.add_argument(
        "--range-libc", metavar="DEST", type=Path,
        help="a range_libc build (its build.sh DEST): time its calls on the same queries, alternating with ours",
    )
    args = parser.parse_args(argv)
    methods = [m.strip().lower() for m in args.methods.split(",") if m.strip()]
    for m in methods:
        if m not in METHODS:
            parser.error(f"unknown method {m!r}; choose from {', '.join(METHODS)}")
    grid = load_image_grid(args.map, args.resolution)
    with ExitStack() as stack:
        peer, peer_dir = None, None
        if args.range_libc is not None:
            peer = stack.enter_context(RangeLibc(args.range_libc))
            peer_dir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="range_libc_")))
        rows = measure(
            grid, methods, args.max_range_cells, args.theta_bins, args.queries, args.runs, args.seed, args.cpu_clock,
            args.exact, args.sensor_table, peer, peer_dir,
        )
    h, w = grid.shape
    print(
        f"{Path(args.map).name} ({h} x {w}), max range {args.max_range_cells:g} cells, theta_bins {args.theta_bins}, "
        f"{args.queries} random queries, medians of {args.runs} runs, Mrays/s, accuracy against {args.exact}, "
        f"{args.sensor_table} sensor table"
        + (" (1-thread columns by CPU time)" if args.cpu_clock else "")
    )
    print(format_table(rows))
    if args.range_libc is not None:
        print(
            f"\nAgainst range_libc ({args.range_libc}), same map, queries, max range and theta_bins, 1 thread, "
            "its calls alternating with ours in each run; ratio = ours / range_libc; its sensor call is "
            "calc_range_repeat_angles_eval_sensor_model on the array table; build s: ours wall, range_libc "
            "CPU; accuracy against " + args.exact
        )
        print(format_peer_tables(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
