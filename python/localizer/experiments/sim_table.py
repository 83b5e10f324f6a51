"""Accuracy of the filter against simulated ground truth: the simulation table.

For each map, noise level and seed: simulate a drive (:mod:`localizer.sim.simulator`), replay it
through the filter (:func:`localizer.replay.replay`, the loop of ``localizer run``) once
tracking from a Gaussian initial pose and once globally from a uniform cloud, and evaluate the
trajectory (:mod:`localizer.eval.evaluate`): time to convergence, position and heading RMSE after it.

    python -m localizer.experiments.sim_table [--maps basement wean] [--seeds 0 1 2] [--json rows.json] [--jobs 2]

Prints a Markdown table; each row says whether it meets :data:`THRESHOLDS`.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from localizer.core.config import FilterConfig
from localizer.core.grid_map import Map
from localizer.eval.evaluate import Evaluation, evaluate
from localizer.experiments.parallel import cached_map, run_cases
from localizer.io.cmu_log import read_cmu_log
from localizer.io.records import LaserLayout
from localizer.io.trajectory import read_tum
from localizer.replay import ReplayResult, ReplayStep, replay
from localizer.sim.simulator import NOISE_LEVELS, SimulationConfig, simulate

#: The maps of the table, inside the shared data folder (``--data``; by default where it lies
#: beside the project, seen from the project root).
MAPS = {
    "basement": Path("mit-stata") / "basement_fixed.map.yaml",
    "wean": Path("cmu-wean") / "wean.dat.gz",
}
#: Noise level -> (position RMSE m, heading RMSE deg) after convergence that a run must beat.
THRESHOLDS = {"none": (0.05, 1.0), "some": (0.05, 1.0), "more": (0.10, 2.0)}
MODES = ("tracking", "global")
#: Filter settings on top of the run defaults for every run, pinned so that the table can be
#: reproduced whatever the defaults become: the sensor model, gates and motion noise the table
#: was measured with; 5000 particles, KLD-sampling up to 10 times as many; augmented MCL's
#: recovery on; no clusters kept alive (``keep_modes`` came later, chosen on the Wean logs). The
#: ray-casting range is the simulated laser's, and the beam-model table spans it
#: (:func:`laser_range_filter`).
SIM_FILTER: dict[str, Any] = {
    "ray_casting.method": "rm",
    "particles": 5000,
    "initial_particles_factor": 10.0,
    "scan.beams": 60,
    "beam.sigma_hit": 8.0,
    "beam.squash": 1 / 2.2,
    "update.min_d": 0.05,
    "update.min_a": 0.05,
    "beam.metres_per_cell": 0.05,
    "odometry.alpha1": 0.05,
    "odometry.alpha2": 0.05,
    "odometry.alpha3": 0.05,
    "odometry.alpha4": 0.01,
    "recovery.alpha_slow": 0.001,
    "recovery.alpha_fast": 0.1,
    "resampling.keep_modes": 0,
}
#: ... and per mode. After a global initialization the cloud collapses onto the descendants of
#: the few initial particles nearest the truth, and its offset from the truth (10-20 cm along a
#: corridor) fades only as fast as the motion noise diffuses it (5-7 s at 5 cm gates): the
#: denser the initial cloud, the smaller that offset. KLD-sampling shrinks it to 5000 at the
#: first resampling, so the density costs one update.
MODE_FILTER: dict[str, dict[str, Any]] = {"tracking": {}, "global": {"initial_particles_factor": 40.0}}


def laser_range_filter(laser: LaserLayout, metres_per_cell: float) -> dict[str, Any]:
    """Filter settings that see as far as ``laser``: a beam-model table of ``metres_per_cell``
    cells that spans its saturation range (``z_max >= max_range``); the range cap is the laser's.

    A shorter cap throws away what the far end of a corridor says about the position along it:
    with 20 m on the basement's longer corridors the estimate slipped along them by decimetres
    under "more" odometry noise.
    """
    return {"beam.table_width": int(np.ceil(laser.max_range / metres_per_cell)) + 1}


@dataclass(frozen=True)
class Row:
    map: str
    noise: str
    seed: int
    mode: str
    particles: int
    converged: bool
    convergence_s: float | None
    position_rmse_m: float | None
    heading_rmse_deg: float | None
    injected: int
    wall_s: float

    @property
    def passes(self) -> bool:
        position, heading = THRESHOLDS[self.noise]
        return (
            self.converged
            and self.position_rmse_m is not None
            and self.position_rmse_m < position
            and self.heading_rmse_deg < heading
        )


def simulate_and_localize(
    map: Map,
    noise: str,
    seed: int,
    mode: str,
    *,
    duration: float = 60.0,
    kidnap_at: float | None = None,
    obstacles: int = 0,
    filter_overrides: dict[str, Any] | None = None,
    on_scan: Callable[[ReplayStep], None] | None = None,
    workdir: Path,
) -> tuple[Evaluation, ReplayResult, FilterConfig]:
    """Simulate one drive (teleported at ``kidnap_at`` s, if given; with ``obstacles`` unmapped
    boxes), localize it in one mode (``on_scan`` sees every step), and evaluate the trajectory
    against the ground truth."""
    sim_config = SimulationConfig.with_noise(noise, duration=duration, kidnap_at=kidnap_at, obstacles=obstacles)
    sim = simulate(map, sim_config, seed=seed)
    sim.write(workdir)
    overrides = {**SIM_FILTER, **MODE_FILTER[mode], **(filter_overrides or {})}
    laser_range = laser_range_filter(sim_config.laser, overrides["beam.metres_per_cell"])
    config = FilterConfig().updated({**laser_range, **overrides, "seed": seed})
    initial = None
    if mode == "tracking":
        # Start from a pose drawn from the filter's own initial Gaussian around the truth.
        init = config.initialization
        sigma = np.array([init.sigma_xy, init.sigma_xy, init.sigma_theta])
        initial = sim.scan_truth[0] + np.random.default_rng(seed).normal(0.0, sigma)
    tum = workdir / f"{mode}.tum"
    with read_cmu_log(workdir / "log.log", laser=sim_config.laser) as records:
        result = replay(map, records, config, initial_pose=initial, tum_path=tum, on_scan=on_scan)
    return evaluate(*read_tum(workdir / "ground_truth.tum"), *read_tum(tum)), result, config


def run_case(
    map: Map,
    map_name: str,
    noise: str,
    seed: int,
    mode: str,
    *,
    duration: float = 60.0,
    filter_overrides: dict[str, Any] | None = None,
    workdir: Path,
) -> Row:
    """One row of the table: a drive localized in one mode."""
    injected = [0]

    def watch(step: ReplayStep) -> None:
        injected[0] = step.filter.injected

    evaluation, result, config = simulate_and_localize(
        map, noise, seed, mode, duration=duration, filter_overrides=filter_overrides, on_scan=watch, workdir=workdir
    )
    metrics = evaluation.metrics()
    after = metrics["after_convergence"]
    return Row(
        map=map_name,
        noise=noise,
        seed=seed,
        mode=mode,
        particles=config.particles,
        converged=metrics["convergence"]["converged"],
        convergence_s=metrics["convergence"]["time_s"],
        position_rmse_m=after["ate_position_m"]["rmse"],
        heading_rmse_deg=after["ate_heading_deg"]["rmse"],
        injected=injected[0],
        wall_s=result.wall_seconds,
    )


def num(value: float | None, scale: float = 1.0, digits: int = 1) -> str:
    """A table cell: ``value * scale`` to ``digits`` decimals, "-" for None."""
    return "-" if value is None else f"{value * scale:.{digits}f}"


def markdown(rows: list[Row]) -> str:
    """The rows as a Markdown table."""
    lines = [
        "| map | noise | seed | mode | particles | converged after s | position RMSE cm | heading RMSE deg | injected | wall s | meets target |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.map} | {r.noise} | {r.seed} | {r.mode} | {r.particles} | {num(r.convergence_s)} | "
            f"{num(r.position_rmse_m, 100)} | {num(r.heading_rmse_deg, digits=2)} | {r.injected} | {r.wall_s:.0f} | "
            f"{'yes' if r.passes else 'NO'} |"
        )
    return "\n".join(lines)


def _row(data: Path, map_name: str, noise: str, seed: int, mode: str, duration: float, overrides: dict[str, Any]) -> Row:
    """One row, in a worker process."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        row = run_case(cached_map(data / MAPS[map_name]), map_name, noise, seed, mode, duration=duration,
                       filter_overrides=overrides, workdir=Path(tmp))
    print(f"{row} {'ok' if row.passes else 'FAIL'} ({time.perf_counter() - start:.0f} s)", file=sys.stderr, flush=True)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m localizer.experiments.sim_table", description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data"), help="the shared data folder")
    parser.add_argument("--maps", nargs="+", default=list(MAPS), choices=list(MAPS))
    parser.add_argument("--noise", nargs="+", default=list(NOISE_LEVELS), choices=list(NOISE_LEVELS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of each drive")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="filter parameters for every run (section.key=JSON, e.g. beam.sigma_hit=6)")
    parser.add_argument("--jobs", type=int, default=1, help="rows run in this many processes (each ray casts on one thread)")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    args = parser.parse_args(argv)
    overrides: dict[str, Any] = {"ray_casting.threads": 1} if args.jobs > 1 else {}
    for item in args.set:
        key, _, value = item.partition("=")
        overrides[key] = json.loads(value)
    cases = [
        (args.data, map_name, noise, seed, mode, args.duration, overrides)
        for map_name in args.maps for noise in args.noise for seed in args.seeds for mode in args.modes
    ]  # fmt: skip

    def save(rows: list[Row]) -> None:
        if args.json is not None:
            args.json.write_text(json.dumps([r.__dict__ | {"passes": r.passes} for r in rows], indent=1) + "\n")

    ordered = run_cases(_row, cases, args.jobs, save)
    print(markdown(ordered))
    return 0 if all(r.passes for r in ordered) else 1


if __name__ == "__main__":
    sys.exit(main())
