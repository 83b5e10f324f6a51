"""Run a sweep: each case one replay in its own task, every result kept, a rerun skipping finished ones.

The driver reads the spec (:mod:`localizer.experiments.sweep_spec`), loads the maps and reads
the logs once, checks every case's configuration, then hands the executor
(:mod:`localizer.experiments.executor`) one task per case that is not finished yet; the maps
and log files are its shared inputs (on Ray: in the object store once, fetched once per node).
A case (:func:`run_case`, in a worker) simulates its drive or replays its log and measures it:
against the ground truth when there is one (:mod:`localizer.eval.evaluate`), else by the scans'
fit to the map (:mod:`localizer.eval.scan_fit`).

Results: ``DIR/cases/KEY.json`` per finished case (KEY: :func:`sweep_spec.case_key`), written
as each one finishes, and from them ``DIR/results.csv`` (rewritten after each case, so Ctrl-C
keeps every finished row), ``results.parquet`` (with pyarrow), ``summary.png`` and ``best.yaml``
(:mod:`localizer.experiments.sweep_results`). A rerun into the same DIR skips every case whose
KEY has an ``ok`` result; failed cases run again.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

import numpy as np

from localizer.core.grid_map import Map
from localizer.errors import LocalizerError
from localizer.eval.evaluate import evaluate
from localizer.eval.scan_fit import ScanFit
from localizer.experiments.executor import Executor, Outcome, Shared, Task
from localizer.experiments.sim_table import localize_drive, simulate_drive
from localizer.experiments.sweep_results import write_outputs
from localizer.experiments.sweep_inputs import BagInput, LogInput, SimInput
from localizer.experiments.sweep_spec import Case, Spec, expand
from localizer.io.cmu_log import read_cmu_log
from localizer.io.maps import load_map
from localizer.io.ros_bag import BagReader, read_map_topic
from localizer.io.trajectory import read_tum
from localizer.replay import ReplayResult, replay
from localizer.version import code_version

#: Share of a scan's beams that must agree for the scan to count in ``share_agreeing``.
MIN_AGREEMENT = 0.7


def _truth_figures(metrics: dict[str, Any]) -> dict[str, Any]:
    after = metrics["after_convergence"]
    return {
        "converged": metrics["convergence"]["converged"],
        "convergence_s": metrics["convergence"]["time_s"],
        "position_rmse_m": after["ate_position_m"]["rmse"],
        "heading_rmse_deg": after["ate_heading_deg"]["rmse"],
        "ate_position_rmse_m": metrics["ate_position_m"]["rmse"],
        "ate_heading_rmse_deg": metrics["ate_heading_deg"]["rmse"],
    }


def _fit_figures(map: Map, result: ReplayResult, threads: int) -> dict[str, Any]:
    figures: dict[str, Any] = {"converged": result.converged, "converged_scan": result.converged_scan,
                               "median_agreement": None, "share_agreeing": None, "median_residual_m": None}
    if result.converged:
        fit = ScanFit(map, result.max_range, result.laser_offset, threads=threads).measure(
            result.poses, result.ranges, result.angles, first=result.converged_scan)
        figures.update(median_agreement=float(np.median(fit.agreement)), share_agreeing=fit.share_of_scans(MIN_AGREEMENT),
                       median_residual_m=fit.median_residual)
    return figures


#: A file as the driver ships it: its bytes, or a directory's (a ROS 2 bag) by relative path.
FileData = Union[bytes, dict[str, bytes]]


def read_input_file(path: str) -> FileData:
    """A log, bag or ground truth file's contents (a directory: each file's, by relative path).

    Raises
    ------
    LocalizerError
        When it cannot be read.
    """
    try:
        root = Path(path)
        if root.is_dir():
            return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}
        return root.read_bytes()
    except OSError as error:
        raise LocalizerError(f"{path}: cannot read: {error.strerror or error}") from None


def write_input_file(data: FileData, path: Path) -> Path:
    """``data`` (:func:`read_input_file`) written back at ``path``, in a worker's scratch directory."""
    if isinstance(data, bytes):
        path.write_bytes(data)
        return path
    for name, content in data.items():
        (path / name).parent.mkdir(parents=True, exist_ok=True)
        (path / name).write_bytes(content)
    return path


def run_case(map: Map, log: FileData | None, truth: bytes | None, case: Case) -> dict[str, Any]:
    """One case, in a worker: its figures (``scans``, ``code_version`` and those of its input kind).

    Parameters
    ----------
    map : Map
    log, truth : bytes or None
        A log or bag input's file (a ROS 2 bag: its directory's files) and ground truth (TUM),
        as read by the driver.
    case : Case
    """
    config = case.config
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        if isinstance(case.input, SimInput):
            sim = simulate_drive(map, case.input.noise, case.drive_seed or 0, duration=case.input.duration,
                                 kidnap_at=case.input.kidnap_at, workdir=workdir)
            evaluation, result = localize_drive(map, sim, config.filter, case.initial, workdir=workdir,
                                                convergence=config.convergence)
            return {**_truth_figures(evaluation.metrics()), "scans": result.scans, "code_version": code_version()}
        assert log is not None
        source = case.input.log if isinstance(case.input, LogInput) else case.input.bag
        path = write_input_file(log, workdir / Path(source).name)  # the name keeps a .gz or .bag suffix
        initial = None
        if truth is not None:
            (workdir / "truth.tum").write_bytes(truth)
            gt_times, gt_poses = read_tum(workdir / "truth.tum")
        if case.initial == "tracking":
            init = config.filter.initialization
            sigma = np.array([init.sigma_xy, init.sigma_xy, init.sigma_theta])
            initial = gt_poses[0] + np.random.default_rng(case.seed).normal(0.0, sigma)
        if isinstance(case.input, BagInput):
            records: Any = BagReader(path, **case.input.reader_options())
        else:
            records = read_cmu_log(path, laser=config.laser, skip_bad_lines=case.input.skip_bad_lines)
        with records as stream:
            result = replay(map, stream, config.filter, initial_pose=initial, tum_path=workdir / "est.tum",
                            convergence=config.convergence, source=source)
        if truth is not None:
            figures = _truth_figures(evaluate(gt_times, gt_poses, *read_tum(workdir / "est.tum")).metrics())
        else:
            figures = _fit_figures(map, result, case.cpus)
    return {**figures, "scans": result.scans, "code_version": code_version()}


def _digest(data: FileData) -> str:
    h = hashlib.sha256()
    if isinstance(data, bytes):
        h.update(data)
    else:  # names and contents, in order
        for name, content in data.items():
            h.update(f"{name}\0{len(content)}\0".encode())
            h.update(content)
    return h.hexdigest()[:16]


def map_digest(map: Map) -> str:
    """A map's content hash: its masks, resolution, origin (whatever file it came from)."""
    h = hashlib.sha256()
    for mask in (map.occupied, map.free, map.unknown):
        h.update(np.packbits(mask).tobytes())
    h.update(json.dumps([map.shape, map.resolution, map.origin, map.unknown_blocks]).encode())
    return h.hexdigest()[:16]


@dataclass
class Inputs:
    """The maps and files a sweep reads, loaded once by the driver, by their path in the spec."""

    maps: dict[str, Map] = field(default_factory=dict)
    files: dict[str, FileData] = field(default_factory=dict)
    digests: dict[str, str] = field(default_factory=dict)

    @classmethod
    def load(cls, spec: Spec) -> "Inputs":
        """Read every map and file of ``spec``.

        Raises
        ------
        LocalizerError
            For a map or file that cannot be read.
        """
        inputs = cls()
        for input in spec.inputs:
            if input.map not in inputs.maps:
                if isinstance(input, BagInput) and input.map_topic is not None:
                    inputs.maps[input.map] = read_map_topic(input.bag, input.map_topic)
                else:
                    inputs.maps[input.map] = load_map(input.map)
                inputs.digests[input.map] = map_digest(inputs.maps[input.map])
            if isinstance(input, (LogInput, BagInput)):
                source = input.log if isinstance(input, LogInput) else input.bag
                for path in filter(None, (source, input.ground_truth)):
                    if path not in inputs.files:
                        inputs.files[path] = read_input_file(path)
                        inputs.digests[path] = _digest(inputs.files[path])
        return inputs

    def shared(self) -> dict[str, Any]:
        """The executor's shared inputs: ``map:PATH`` and ``file:PATH``."""
        return {**{f"map:{p}": m for p, m in self.maps.items()}, **{f"file:{p}": b for p, b in self.files.items()}}

    @staticmethod
    def task(case: Case) -> Task:
        """The task of a case: :func:`run_case` on the case's shared map and files."""
        log = truth = None
        if isinstance(case.input, (LogInput, BagInput)):
            log = Shared(f"file:{case.input.log if isinstance(case.input, LogInput) else case.input.bag}")
            truth = None if case.input.ground_truth is None else Shared(f"file:{case.input.ground_truth}")
        return Task(run_case, (Shared(f"map:{case.input.map}"), log, truth, case), cpus=case.cpus)


def case_columns(case: Case) -> dict[str, Any]:
    """A case's leading columns: key, input, map, its input's settings, seed, start, the swept values."""
    columns: dict[str, Any] = {"key": case.key, "status": None, "input": case.input.label, "map": case.input.map}
    if isinstance(case.input, SimInput):
        columns.update(noise=case.input.noise, duration_s=case.input.duration, drive_seed=case.drive_seed)
    elif isinstance(case.input, BagInput):
        columns.update(bag=case.input.bag, ground_truth=case.input.ground_truth)
    else:
        columns.update(log=case.input.log, ground_truth=case.input.ground_truth)
    return {**columns, "seed": case.seed, "initial": case.initial, **case.params}


def result_row(case: Case, outcome: Outcome) -> dict[str, Any]:
    """The row of a finished case (its error text, if it failed)."""
    row = case_columns(case)
    figures = dict(outcome.value or {})
    worker_version = figures.pop("code_version", code_version())
    error = outcome.error
    if error is None and worker_version != code_version():
        error = f"the worker runs localizer {worker_version}, this driver {code_version()}: install the same on every node"
        figures = {}
    row.update(figures)
    row.update(status="ok" if error is None else "failed", wall_s=round(outcome.wall_s, 3), worker=outcome.worker,
               error=None if error is None else error.strip().splitlines()[-1])
    return row


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1, default=str) + "\n")
    os.replace(tmp, path)


@dataclass
class SweepReport:
    """What a sweep did: its cases, their rows (those finished), and how many ran, failed, were skipped."""

    cases: list[Case]
    rows: dict[str, dict[str, Any]]
    ran: int = 0
    failed: int = 0
    skipped: int = 0
    interrupted: bool = False


def plan(spec: Spec, out: Path) -> tuple[list[Case], Inputs, dict[str, dict[str, Any]]]:
    """The cases of ``spec``, its inputs, and the rows already finished in ``out`` (by key).

    Raises
    ------
    LocalizerError
        Before any case runs: unreadable inputs, refused configurations.
    """
    inputs = Inputs.load(spec)
    cases = expand(spec, inputs.digests.__getitem__)
    finished: dict[str, dict[str, Any]] = {}
    for case in cases:
        path = out / "cases" / f"{case.key}.json"
        if path.is_file():
            try:
                stored = json.loads(path.read_text())
            except (OSError, ValueError):
                continue  # unreadable: the case runs again
            if stored.get("row", {}).get("status") == "ok":
                finished[case.key] = {**stored["row"], **case_columns(case), "status": "ok"}
    return cases, inputs, finished


def run_sweep(spec: Spec, out: str | Path, executor: Executor,
              on_row: Callable[[dict[str, Any], SweepReport], None] | None = None,
              planned: tuple[list[Case], Inputs, dict[str, dict[str, Any]]] | None = None) -> SweepReport:
    """Run every case of ``spec`` not finished in ``out`` and write the results there.

    Parameters
    ----------
    spec : Spec
    out : path
        The sweep's directory (created).
    executor : Executor
    on_row : callable, optional
        Sees each finished row and the report so far (the progress bar); an exception it raises
        (KeyboardInterrupt) stops the sweep, keeping every finished row.

    Returns
    -------
    SweepReport
    """
    out = Path(out)
    (out / "cases").mkdir(parents=True, exist_ok=True)
    cases, inputs, finished = planned if planned is not None else plan(spec, out)
    report = SweepReport(cases, dict(finished), skipped=len(finished))
    todo = [c for c in cases if c.key not in finished]
    try:
        for outcome in executor.run([Inputs.task(c) for c in todo], inputs.shared()):
            case = todo[outcome.index]
            row = result_row(case, outcome)
            _write_json(out / "cases" / f"{case.key}.json",
                        {"row": row, "config": case.config.to_dict(), "traceback": outcome.error})
            report.rows[case.key] = row
            report.ran += 1
            report.failed += row["status"] == "failed"
            write_outputs(out, spec, report.cases, report.rows, final=False)
            if on_row is not None:
                on_row(row, report)
    except KeyboardInterrupt:
        report.interrupted = True
        raise
    finally:
        write_outputs(out, spec, report.cases, report.rows, final=True)
    return report

