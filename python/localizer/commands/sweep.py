"""``localizer sweep``: many replays (parameters x inputs x seeds) on Ray or in local processes.

    localizer sweep SPEC.yaml --out DIR [--address auto|ray://HOST:PORT] [--jobs N] [--local]

The spec is described in :mod:`localizer.experiments.sweep_spec`; how cases run, are kept and
resumed in :mod:`localizer.experiments.sweep`. Without ``--address`` a local Ray instance runs
the cases on this machine's cores (``--jobs`` of them); with it they run on that cluster. Without
Ray installed, or with ``--local``, they run in local processes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from localizer.errors import LocalizerError
from localizer.experiments.executor import LocalExecutor, add_executor_arguments, executor_from_args
from localizer.experiments.sweep import SweepReport, plan, run_sweep
from localizer.experiments.sweep_spec import load_spec


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sweep",
        help="run many replays (parameters x inputs x seeds) on Ray or local processes",
        description="Run every case of a sweep spec (a map, CMU logs, ROS bags or simulated drives, seeds, a parameter "
        "grid and random draws) as its own task: on a local Ray instance by default, on a Ray cluster with "
        "--address. Results go to DIR/results.csv, summary.png and best.yaml; a rerun into the same DIR "
        "skips the cases already finished.",
    )
    parser.add_argument("spec", help="the sweep spec (YAML)")
    parser.add_argument("--out", required=True, help="the sweep's directory (created; reused to resume)")
    add_executor_arguments(parser, "local Ray CPUs or local processes (default: all cores); on a cluster, most cases at once")
    parser.add_argument("--dry-run", action="store_true", help="check the spec and list the cases to run, run nothing")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


class Progress:
    """Cases done / failed / running and the best figure so far: a bar on a terminal, else a line per case."""

    def __init__(self, total: int, slots: int, metric: str, mode: str, bar: bool, quiet: bool) -> None:
        self.total, self.slots, self.metric, self.mode, self.quiet = total, slots, metric, mode, quiet
        self.best: float | None = None
        self.bar = None
        if bar and not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="case", desc="sweep", dynamic_ncols=True)
            self.bar.set_postfix_str(self._postfix(0, 0))

    def _postfix(self, done: int, failed: int) -> str:
        running = min(self.slots, self.total - done)
        best = "-" if self.best is None else f"{self.best:.4g}"
        return f"done={done - failed} failed={failed} running={running} best {self.metric}={best}"

    def __call__(self, row: dict[str, Any], report: SweepReport) -> None:
        value = row.get(self.metric) if row.get("status") == "ok" else None
        if value is not None and (self.best is None or (value < self.best if self.mode == "min" else value > self.best)):
            self.best = float(value)
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(self._postfix(report.ran, report.failed))
        elif not self.quiet:
            shown = row["error"] if row["status"] == "failed" else f"{self.metric}={value}"
            print(f"[{report.ran}/{self.total}] {row['status']} {row['key']} {row['input']} seed {row['seed']}: {shown} "
                  f"({row['wall_s']:.1f} s); {self._postfix(report.ran, report.failed)}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run(args: argparse.Namespace) -> int:
    spec = load_spec(args.spec)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise LocalizerError(f"--out {out}: exists and is not a directory")
    planned = plan(spec, out)
    cases, _, finished = planned  # every case checked before anything starts
    todo = len(cases) - len(finished)
    print(f"localizer sweep: {len(cases)} case(s), {len(finished)} already finished in {out}, {todo} to run",
          file=sys.stderr)
    if args.dry_run:
        for case in cases:
            state = "finished" if case.key in finished else "to run"
            params = ", ".join(f"{k}={v!r}" for k, v in case.params.items())
            print(f"{case.key}  {state:8}  {case.input.label}  seed={case.seed}  initial={case.initial}  {params}")
        return 0
    # Nothing to run: no Ray instance to start (the outputs are still rewritten).
    executor = executor_from_args(args, "localizer sweep") if todo else LocalExecutor(1)
    with executor:
        slots = executor.slots(max((c.cpus for c in cases), default=1))
        if todo:
            print(f"localizer sweep: running on {executor.describe()}", file=sys.stderr)
        progress = Progress(todo, slots, spec.metric, spec.mode, bar=sys.stderr.isatty(), quiet=args.quiet)
        try:
            report = run_sweep(spec, out, executor, on_row=progress, planned=planned)
        finally:
            progress.close()
    failed = f", {report.failed} failed (see the error column)" if report.failed else ""
    print(f"localizer sweep: ran {report.ran} case(s){failed}, skipped {report.skipped} finished; "
          f"wrote results.csv, summary.png, best.yaml in {out}", file=sys.stderr)
    return 1 if report.failed else 0
