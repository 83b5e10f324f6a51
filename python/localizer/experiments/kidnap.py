"""Kidnapped-robot recovery against simulated ground truth (augmented MCL, issue 6).

Each run: a simulated drive (:mod:`localizer.simulate`) in which the robot is teleported to a
random free pose at ``--kidnap-at`` seconds while its odometry shows nothing, localized from a
Gaussian around the true start with the table's filter (:data:`sim_table.SIM_FILTER`, recovery
on), and, for contrast, with the recovery rule off. Time to recover is the time from the kidnap to
the first scan after which the position error stays under 0.25 m to the end of the drive.

    python -m localizer.experiments.kidnap [--maps wean basement] [--seeds 0 1 2] [--json kidnap.json] [--jobs 2] [--address auto]

Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from localizer.eval.evaluate import CONVERGENCE_THRESHOLD
from localizer.experiments.executor import Outcome, Shared, Task, add_executor_arguments, executor_from_args, run_in_order
from localizer.experiments.sim_table import MAPS, case_threads, num, report, simulate_and_localize
from localizer.io.maps import load_map
from localizer.core.grid_map import Map
from localizer.replay import ReplayStep
from localizer.sim.simulator import NOISE_LEVELS

#: The recovery rule switched off (the filter otherwise as in the table).
NO_RECOVERY = {"recovery.alpha_slow": 0.0, "recovery.alpha_fast": 0.0}


@dataclass(frozen=True)
class KidnapRow:
    """One kidnapped drive.

    Attributes
    ----------
    error_before_m : float
        Largest position error over the second before the kidnap, metres (tracking held).
    error_after_m : float
        Position error at the first scan after the kidnap, metres (how far the robot was moved).
    recovered : bool
        Whether the error came back under 0.25 m and stayed there to the end.
    recovery_s : float or None
        Seconds from the kidnap to that point (at the 10 Hz scan spacing).
    position_rmse_m : float or None
        Position RMSE from that point on, metres.
    peak_particles : int
        Most particles the filter held (KLD-sampling grows the cloud while it searches).
    injected : int
        Random particles augmented MCL injected over the run.
    """

    map: str
    noise: str
    seed: int
    recovery: bool
    kidnap_at: float
    error_before_m: float
    error_after_m: float
    recovered: bool
    recovery_s: float | None
    position_rmse_m: float | None
    peak_particles: int
    injected: int
    wall_s: float


def run_kidnap(
    map: Map,
    map_name: str,
    noise: str,
    seed: int,
    *,
    recovery: bool,
    kidnap_at: float,
    duration: float,
    filter_overrides: dict[str, Any] | None = None,
    workdir: Path,
) -> KidnapRow:
    """Simulate one kidnapped drive and track it with or without the recovery rule."""
    peak = [0]
    injected = [0]

    def watch(step: ReplayStep) -> None:
        peak[0] = max(peak[0], step.filter.n)
        injected[0] = step.filter.injected

    evaluation, result, _ = simulate_and_localize(
        map, noise, seed, "tracking", duration=duration, kidnap_at=kidnap_at,
        filter_overrides={**(filter_overrides or {}), **({} if recovery else NO_RECOVERY)}, on_scan=watch, workdir=workdir,
    )  # fmt: skip
    t, error = evaluation.times, evaluation.position_error
    before = error[(t >= kidnap_at - 1.0) & (t < kidnap_at)]
    after = np.flatnonzero(t >= kidnap_at)
    # Recovered from the first scan after the kidnap from which the error stays under the threshold.
    above = after[error[after] >= CONVERGENCE_THRESHOLD]
    first = int(above[-1] + 1) if above.size else int(after[0])
    recovered = first < len(t)
    return KidnapRow(
        map=map_name,
        noise=noise,
        seed=seed,
        recovery=recovery,
        kidnap_at=kidnap_at,
        error_before_m=float(before.max()),
        error_after_m=float(error[after[0]]),
        recovered=recovered,
        recovery_s=float(t[first] - kidnap_at) if recovered else None,
        position_rmse_m=float(np.sqrt(np.mean(error[first:] ** 2))) if recovered else None,
        peak_particles=peak[0],
        injected=injected[0],
        wall_s=result.wall_seconds,
    )


def markdown(rows: list[KidnapRow]) -> str:
    """The rows as a Markdown table."""
    lines = [
        (
            "| map | noise | seed | recovery | error before kidnap cm | moved m | recovered | time to recover s "
            "| position RMSE after cm | peak particles | injected | wall s |"
        ),
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.map} | {r.noise} | {r.seed} | {'on' if r.recovery else 'off'} | {num(r.error_before_m, 100)} | "
            f"{r.error_after_m:.1f} | {'yes' if r.recovered else 'NO'} | {num(r.recovery_s)} | "
            f"{num(r.position_rmse_m, 100)} | {r.peak_particles} | {r.injected} | {r.wall_s:.0f} |"
        )
    return "\n".join(lines)


def _row(map: Map, map_name: str, noise: str, seed: int, recovery: bool, kidnap_at: float, duration: float,
         overrides: dict[str, Any]) -> KidnapRow:
    """One run, in a worker (the map is the executor's shared copy)."""
    with tempfile.TemporaryDirectory() as tmp:
        return run_kidnap(map, map_name, noise, seed, recovery=recovery, kidnap_at=kidnap_at, duration=duration,
                          filter_overrides=overrides, workdir=Path(tmp))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m localizer.experiments.kidnap", description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data"), help="the shared data folder")
    parser.add_argument("--maps", nargs="+", default=list(MAPS), choices=list(MAPS))
    parser.add_argument("--noise", default="some", choices=list(NOISE_LEVELS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--kidnap-at", type=float, default=20.0, help="seconds into the drive")
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of each drive")
    parser.add_argument("--without", action="store_true", help="also run each drive with the recovery rule off")
    add_executor_arguments(parser, "CPUs of the local Ray instance or local processes (default: all cores)")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    args = parser.parse_args(argv)
    overrides: dict[str, Any] = {}
    threads = case_threads(overrides)
    tasks = [
        Task(_row, (Shared(map_name), map_name, args.noise, seed, recovery, args.kidnap_at, args.duration, overrides),
             cpus=threads)
        for map_name in args.maps for seed in args.seeds for recovery in ((True, False) if args.without else (True,))
    ]  # fmt: skip

    def save(outcome: Outcome, outcomes: list[Outcome]) -> None:
        report(outcome, len(tasks), len(outcomes))
        if args.json is not None:
            args.json.write_text(json.dumps([asdict(o.value) for o in outcomes if o.ok], indent=1) + "\n")

    with executor_from_args(args, parser.prog) as executor:
        maps = {name: load_map(args.data / MAPS[name]) for name in args.maps}
        outcomes = run_in_order(executor, tasks, maps, save)
    rows = [o.value for o in outcomes if o.ok]
    print(markdown(rows))
    return 0 if len(rows) == len(tasks) and all(r.recovered for r in rows if r.recovery) else 1


if __name__ == "__main__":
    sys.exit(main())
