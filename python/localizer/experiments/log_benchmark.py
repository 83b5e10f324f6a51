"""Replay recorded logs over many seeds and measure success and scan fit: the defaults' check.

For each (log, seed): a global-localization replay with the default configuration (or a
profile's, ``--profile``; another sensor model, ``--sensor-model``; seed changed), then :class:`~localizer.eval.scan_fit.ScanFit` over the scans after convergence. A run
succeeds when it converges, at least ``min_agreement`` of the beams agree in at least
``min_scan_share`` of those scans, and the local search's median best offset is under
``max_offset_m`` and ``max_offset_deg``.

Run as a script it prints a Markdown table::

    python -m localizer.experiments.log_benchmark --map ../shared/data/cmu-wean/wean.dat.gz \\
        --log ../shared/data/cmu-wean/robotdata1.log.gz --log ../shared/data/cmu-wean/robotdata2.log.gz --seeds 10 \\
        [--profile cmu-wean] [--sensor-model likelihood_field] [--set tempering.enabled=false]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from localizer.core.grid_map import Map
from localizer.eval.scan_fit import FitReport, ScanFit
from localizer.io.cmu_log import read_cmu_log
from localizer.io.maps import load_map
from localizer.replay import replay
from localizer.core.sensors import SENSOR_MODELS
from localizer.run_config import RunConfig, load_config, profiles

# What a successful run of the defaults shows.
MIN_AGREEMENT = 0.7  # share of a scan's beams within the tolerance
MIN_SCAN_SHARE = 0.95  # share of scans after convergence meeting MIN_AGREEMENT
MAX_OFFSET_M = 0.05  # median distance of the best nearby pose
MAX_OFFSET_DEG = 1.0  # median heading difference of the best nearby pose


@dataclass(frozen=True)
class LogRun:
    """One replay and its fit."""

    log: str
    seed: int
    scans: int
    converged_scan: int | None
    wall_seconds: float
    final_pose: tuple[float, float, float]
    fit: FitReport | None
    posterior: str = "-"

    @property
    def scan_share(self) -> float:
        return self.fit.share_of_scans(MIN_AGREEMENT) if self.fit is not None else 0.0

    @property
    def succeeded(self) -> bool:
        return (
            self.fit is not None
            and self.scan_share >= MIN_SCAN_SHARE
            and self.fit.median_offset_xy < MAX_OFFSET_M
            and np.degrees(self.fit.median_offset_theta) < MAX_OFFSET_DEG
        )

    def row(self) -> str:
        """A Markdown table row (see :data:`HEADER`)."""
        x, y, theta = self.final_pose
        final = f"({x:.1f}, {y:.1f}, {np.degrees(theta):.0f} deg)"
        if self.fit is None:
            return f"| {self.log} | {self.seed} | {self.wall_seconds:.1f} | no | - | - | - | - | - | - | - | {final} | {self.posterior} | no |"
        return (
            f"| {self.log} | {self.seed} | {self.wall_seconds:.1f} | {self.converged_scan} of {self.scans} "
            f"| {np.median(self.fit.agreement):.2f} | {self.scan_share:.3f} "
            f"| {np.median(self.fit.corrected_agreement):.2f} ({self.fit.median_residual * 100:+.0f} cm) "
            f"| {self.fit.median_offset_xy * 100:.1f} | {np.degrees(self.fit.median_offset_theta):.2f} "
            f"| {self.fit.corrected_median_offset_xy * 100:.1f} | {np.degrees(self.fit.corrected_median_offset_theta):.2f} "
            f"| {final} | {self.posterior} | {'yes' if self.succeeded else 'no'} |"
        )


HEADER = (
    "| log | seed | replay s | converged at scan | median beam agreement (20 cm) | scans with >= 70% agreement "
    "| median agreement without the median residual | local search median offset cm | deg "
    "| same, readings without the residual, cm | deg | final pose | final posterior (modes' weights) | success |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def run_log(map: Map, log: str | Path, seed: int, config: RunConfig | None = None, search_every: int = 10,
            threads: int | None = None) -> LogRun:
    """Replay ``log`` in ``map`` by global localization with ``seed`` and measure the fit.

    Parameters
    ----------
    map : Map
    log : path
    seed : int
    config : RunConfig, optional
        Defaults to the default configuration.
    search_every : int
        The local search runs on every this-many-th scan after convergence.
    threads : int, optional
        Override the configuration's ray-casting threads (replay and fit).
    """
    config = config if config is not None else RunConfig()
    changes = {"seed": seed} if threads is None else {"seed": seed, "ray_casting.threads": threads}
    config = config.with_filter(**changes)
    with read_cmu_log(log, laser=config.laser) as records:
        result = replay(map, records, config.filter, convergence=config.convergence)
    fit = None
    if result.converged:
        scan_fit = ScanFit(map, result.max_range, result.laser_offset, threads=config.filter.ray_casting.threads)
        fit = scan_fit.measure(result.poses, result.ranges, result.angles, first=result.converged_scan,
                               search_every=search_every)
    final = tuple(float(v) for v in result.estimate.pose)
    posterior = "-" if result.posterior is None else (
        f"{result.posterior.state} {' / '.join(f'{m.weight:.2f}' for m in result.posterior.modes[:4])}")
    return LogRun(Path(log).name, seed, result.scans, result.converged_scan, result.wall_seconds, final, fit, posterior)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Success and scan fit of the default filter (or a profile's) on logs, over seeds.")
    parser.add_argument("--map", required=True, type=Path)
    parser.add_argument("--log", required=True, type=Path, action="append", help="a log (repeat for several)")
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1")
    parser.add_argument("--search-every", type=int, default=10)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--profile", choices=profiles(), help="start from this shipped profile instead of the defaults")
    parser.add_argument("--sensor-model", choices=list(SENSOR_MODELS), help="the sensor model (default: the configuration's)")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="filter parameters for every run (section.key=JSON, e.g. tempering.enabled=true)")
    args = parser.parse_args(argv)
    config = load_config(None, args.profile)
    if args.sensor_model is not None:
        config = config.with_filter(sensor_model=args.sensor_model)
    if args.set:
        config = config.with_filter(**{key: json.loads(value) for key, _, value in (item.partition("=") for item in args.set)})
    start = time.perf_counter()
    map = load_map(args.map)
    print(f"map loaded in {time.perf_counter() - start:.1f} s\n\n{HEADER}", flush=True)
    runs = []
    for log in args.log:
        for seed in range(args.seeds):
            runs.append(run_log(map, log, seed, config, search_every=args.search_every, threads=args.threads))
            print(runs[-1].row(), flush=True)
    for log in args.log:
        mine = [r for r in runs if r.log == log.name]
        times = [r.wall_seconds for r in mine]
        print(f"\n{log.name}: {sum(r.succeeded for r in mine)}/{len(mine)} succeeded, "
              f"{sum(r.converged_scan is not None for r in mine)}/{len(mine)} converged; replay time median "
              f"{np.median(times):.1f} s, max {max(times):.1f} s")
    return 0 if all(r.succeeded for r in runs) else 1


if __name__ == "__main__":
    raise SystemExit(main())
