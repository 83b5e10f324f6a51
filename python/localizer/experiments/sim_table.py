"""Accuracy of the filter against simulated ground truth: the simulation table.

For each map, noise level and seed: simulate a drive (:mod:`localizer.sim.simulator`), replay it
through the filter (:func:`localizer.replay.replay`, the loop of ``localizer run``) once
tracking from a Gaussian initial pose and once globally from a uniform cloud, and evaluate the
trajectory (:mod:`localizer.eval.evaluate`): time to convergence, position and heading RMSE after it.

    python -m localizer.experiments.sim_table [--maps basement wean] [--seeds 0 1 2] [--json rows.json] [--jobs 2] [--address auto]

Prints a Markdown table; each row says whether it meets :data:`THRESHOLDS`.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from localizer.core.config import FilterConfig
from localizer.core.grid_map import Map
from localizer.eval.evaluate import Evaluation, evaluate
from localizer.errors import LocalizerError
from localizer.experiments.executor import (
    Outcome, Shared, Task, add_executor_arguments, executor_from_args, run_in_order,
)  # fmt: skip
from localizer.io.cmu_log import read_cmu_log
from localizer.io.maps import load_map
from localizer.io.trajectory import read_tum
from localizer.replay import Convergence, ReplayResult, ReplayStep, replay
from localizer.sim.simulator import NOISE_LEVELS, Simulation, SimulationConfig, simulate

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
#: reproduced whatever the defaults become: the gates and motion noise the table was measured
#: with; 5000 particles, KLD-sampling up to 10 times as many; augmented MCL's recovery on; no
#: clusters kept alive (``keep_modes`` came later, chosen on the Wean logs). The sensor models
#: take their defaults, which follow from the map and the simulated laser (the range cap is its
#: saturation range, and the beam model's derived table spans it).
SIM_FILTER: dict[str, Any] = {
    "ray_casting.method": "rm",
    "particles": 5000,
    "initial_particles_factor": 10.0,
    "scan.beams": 60,
    "update.min_d": 0.05,
    "update.min_a": 0.05,
    "odometry.alpha1": 0.05,
    "odometry.alpha2": 0.05,
    "odometry.alpha3": 0.05,
    "odometry.alpha4": 0.01,
    "recovery.alpha_slow": 0.001,
    "recovery.alpha_fast": 0.1,
    "resampling.keep_modes": 0,
}
#: ... and per mode. After a global initialization the cloud commits to the descendants of the
#: initial particles nearest the truth, and its offset from the truth (about 10 cm with tempering
#: on the basement's corridors, 15-26 cm without) fades only as fast as the motion noise diffuses
#: it (about 2 s at 5 cm gates): the denser the initial cloud, the smaller that offset.
#: KLD-sampling shrinks it to 5000 within the first resamplings, so the density costs little.
MODE_FILTER: dict[str, dict[str, Any]] = {"tracking": {}, "global": {"initial_particles_factor": 40.0}}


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


def simulate_drive(map: Map, noise: str, seed: int, *, duration: float = 60.0, kidnap_at: float | None = None,
                   obstacles: int = 0, workdir: Path) -> Simulation:
    """Simulate one drive (teleported at ``kidnap_at`` s, if given; with ``obstacles`` unmapped
    boxes) and write it into ``workdir`` (``log.log``, ``ground_truth.tum``, :meth:`Simulation.write`)."""
    config = SimulationConfig.with_noise(noise, duration=duration, kidnap_at=kidnap_at, obstacles=obstacles)
    sim = simulate(map, config, seed=seed)
    sim.write(workdir)
    return sim


def table_config(sim: Simulation, mode: str, seed: int, filter_overrides: dict[str, Any] | None = None) -> FilterConfig:
    """The table's filter for a drive: :data:`SIM_FILTER`, :data:`MODE_FILTER`, ``seed``."""
    return FilterConfig().updated({**SIM_FILTER, **MODE_FILTER[mode], **(filter_overrides or {}), "seed": seed})


def tracking_start(sim: Simulation, config: FilterConfig) -> np.ndarray:
    """A start pose drawn from the filter's own initial Gaussian around the true first pose
    (generator seeded with the filter's seed)."""
    init = config.initialization
    sigma = np.array([init.sigma_xy, init.sigma_xy, init.sigma_theta])
    return sim.scan_truth[0] + np.random.default_rng(config.seed).normal(0.0, sigma)


def localize_drive(
    map: Map,
    sim: Simulation,
    config: FilterConfig,
    mode: str,
    *,
    workdir: Path,
    convergence: Convergence = Convergence(),
    on_scan: Callable[[ReplayStep], None] | None = None,
) -> tuple[Evaluation, ReplayResult]:
    """Localize a drive written by :func:`simulate_drive` in one mode ("tracking": from
    :func:`tracking_start`; "global": from a uniform cloud) and evaluate it against the truth."""
    initial = tracking_start(sim, config) if mode == "tracking" else None
    tum = workdir / f"{mode}.tum"
    with read_cmu_log(workdir / "log.log", laser=sim.config.laser) as records:
        result = replay(map, records, config, initial_pose=initial, tum_path=tum, convergence=convergence,
                        on_scan=on_scan)
    return evaluate(*read_tum(workdir / "ground_truth.tum"), *read_tum(tum)), result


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
    boxes), localize it in one mode with the table's filter (``on_scan`` sees every step), and
    evaluate the trajectory against the ground truth."""
    sim = simulate_drive(map, noise, seed, duration=duration, kidnap_at=kidnap_at, obstacles=obstacles, workdir=workdir)
    config = table_config(sim, mode, seed, filter_overrides)
    evaluation, result = localize_drive(map, sim, config, mode, workdir=workdir, on_scan=on_scan)
    return evaluation, result, config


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


def _row(map: Map, map_name: str, noise: str, seed: int, mode: str, duration: float, overrides: dict[str, Any]) -> Row:
    """One row, in a worker (the map is the executor's shared copy)."""
    with tempfile.TemporaryDirectory() as tmp:
        return run_case(map, map_name, noise, seed, mode, duration=duration, filter_overrides=overrides, workdir=Path(tmp))


def case_threads(overrides: dict[str, Any]) -> int:
    """The ray-casting threads of an experiment's cases (its tasks' CPUs): 1 unless ``--set`` says.

    Raises
    ------
    LocalizerError
        For 0 ("all cores" cannot be a task's CPU request).
    """
    threads = int(overrides.setdefault("ray_casting.threads", 1))
    if threads < 1:
        raise LocalizerError("ray_casting.threads must be >= 1 here: it is each case's CPU request")
    return threads


def report(outcome: Outcome, total: int, done: int) -> None:
    """One line on stderr per finished case."""
    text = f"{outcome.value} ({outcome.wall_s:.0f} s)" if outcome.ok else f"FAILED: {outcome.error}"
    print(f"[{done}/{total}] {text}", file=sys.stderr, flush=True)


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
    add_executor_arguments(parser, "CPUs of the local Ray instance or local processes (default: all cores)")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    args = parser.parse_args(argv)
    overrides: dict[str, Any] = {}
    for item in args.set:
        key, _, value = item.partition("=")
        overrides[key] = json.loads(value)
    threads = case_threads(overrides)
    tasks = [
        Task(_row, (Shared(map_name), map_name, noise, seed, mode, args.duration, overrides), cpus=threads)
        for map_name in args.maps for noise in args.noise for seed in args.seeds for mode in args.modes
    ]  # fmt: skip

    def save(outcome: Outcome, outcomes: list[Outcome]) -> None:
        report(outcome, len(tasks), len(outcomes))
        if args.json is not None:
            rows = [o.value for o in outcomes if o.ok]
            args.json.write_text(json.dumps([r.__dict__ | {"passes": r.passes} for r in rows], indent=1) + "\n")

    with executor_from_args(args, parser.prog) as executor:
        maps = {name: load_map(args.data / MAPS[name]) for name in args.maps}
        outcomes = run_in_order(executor, tasks, maps, save)
    rows = [o.value for o in outcomes if o.ok]
    print(markdown(rows))
    return 0 if len(rows) == len(tasks) and all(r.passes for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
