"""A sweep's outputs: ``results.csv`` (and ``results.parquet``), ``summary.png``, ``best.yaml``.

One row per finished case: its key and status, input, seed, start, the swept values, the
figures (against ground truth: position / heading RMSE after convergence, time to convergence,
whole-run ATE; otherwise the scan fit: median beam agreement, share of scans agreeing, median
range residual), ``scans``, ``wall_s``, ``worker``, ``error`` (its last line; the traceback is in
``cases/KEY.json``), then every configuration value (``config.SECTION.NAME``).

The best parameters are those of the swept combination (grid point or draw, and start) whose
cases have the best mean figure of merit over inputs and seeds (fewest cases without the figure
first: failed or never converged); ``best.yaml`` is their configuration, for
``localizer run --config``.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from localizer.experiments.sweep_spec import Case, Spec
from localizer.run_config import RunConfig, config_text

#: The figures and bookkeeping, in column order, after a case's leading columns.
FIGURE_COLUMNS = (
    "converged", "convergence_s", "position_rmse_m", "heading_rmse_deg", "ate_position_rmse_m", "ate_heading_rmse_deg",
    "converged_scan", "median_agreement", "share_agreeing", "median_residual_m", "scans", "wall_s", "worker", "error",
)  # fmt: skip


def flatten(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested mapping as dotted keys (``{"beam": {"sigma_hit": 8}}`` -> ``{"beam.sigma_hit": 8}``)."""
    flat: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, dict):
            flat.update(flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = json.dumps(value) if isinstance(value, list) else value
    return flat


def table(cases: Sequence[Case], rows: dict[str, dict[str, Any]]) -> tuple[list[str], list[dict[str, Any]]]:
    """The columns and rows of ``results.csv``: finished cases, in case order."""
    ordered = []
    for case in cases:
        if case.key in rows:
            ordered.append({**rows[case.key], **{f"config.{k}": v for k, v in flatten(case.config.to_dict()).items()}})
    leading: dict[str, None] = {}
    for row in ordered:
        leading.update({k: None for k in row if k not in FIGURE_COLUMNS and not k.startswith("config.")})
    present = {k for row in ordered for k in row}
    columns = [*leading, *(c for c in FIGURE_COLUMNS if c in present or c in ("wall_s", "error"))]
    columns += [k for k in (ordered[0] if ordered else {}) if k.startswith("config.")]
    return columns, ordered


def _cell(value: Any) -> Any:
    return "" if value is None else value


def write_csv(path: Path, columns: list[str], rows: list[dict[str, Any]]) -> None:
    """``rows`` to ``path`` (replaced atomically: a reader never sees half a file)."""
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows({k: _cell(row.get(k)) for k in columns} for row in rows)
    os.replace(tmp, path)


def write_parquet(path: Path, columns: list[str], rows: list[dict[str, Any]]) -> bool:
    """``rows`` as Parquet when pyarrow is installed (columns of mixed types as text); whether written."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    data = {}
    for column in columns:
        values = [row.get(column) for row in rows]
        kinds = {type(v) for v in values if v is not None}
        if len(kinds - {int, float}) > 1 or (kinds & {int, float} and kinds - {int, float}):
            values = [None if v is None else str(v) for v in values]
        data[column] = values
    pq.write_table(pa.table(data), path)
    return True


def _metric(row: dict[str, Any], metric: str) -> float | None:
    value = row.get(metric) if row.get("status") == "ok" else None
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else float(value)


def _combination(case: Case, spec: Spec) -> str:
    return json.dumps({**{k: case.params.get(k) for k in spec.swept}, "initial": case.initial}, sort_keys=True, default=str)


def best_case(spec: Spec, cases: Sequence[Case], rows: dict[str, dict[str, Any]]) -> tuple[Case, float, int] | None:
    """The best combination's first case, its mean figure of merit and its case count (None if
    no case has the figure)."""
    groups: dict[str, list[Case]] = {}
    for case in cases:
        groups.setdefault(_combination(case, spec), []).append(case)
    ranked = []
    for members in groups.values():
        values = [v for c in members if c.key in rows and (v := _metric(rows[c.key], spec.metric)) is not None]
        if values:
            mean = float(np.mean(values))
            ranked.append((len(members) - len(values), mean if spec.mode == "min" else -mean, members[0].index, members, mean))
    if not ranked:
        return None
    _, _, _, members, mean = min(ranked, key=lambda r: r[:3])
    return members[0], mean, len(members)


def write_best(path: Path, spec: Spec, cases: Sequence[Case], rows: dict[str, dict[str, Any]]) -> Case | None:
    """``best.yaml``: the best combination's configuration (seed and threads as in the spec's base)."""
    best = best_case(spec, cases, rows)
    if best is None:
        return None
    case, mean, count = best
    config: RunConfig = case.config.with_filter(seed=spec.base.filter.seed,
                                                **{"ray_casting.threads": spec.base.filter.ray_casting.threads})
    swept = ", ".join(f"{k}={case.params.get(k)!r}" for k in spec.swept) or "(nothing swept)"
    header = [
        f"# Best of the sweep by {spec.metric} ({spec.mode}): mean {mean:.6g} over {count} case(s).",
        f"# Swept values: {swept}; start: {case.initial}.",
        "",
    ]
    path.write_text("\n".join(header) + config_text(config))
    return case


def plot_summary(path: Path, spec: Spec, cases: Sequence[Case], rows: dict[str, dict[str, Any]]) -> None:
    """``summary.png``: the figure of merit of every case against each swept value (means joined)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    keys = spec.swept or ["input"]
    figure = Figure(figsize=(4.5 * min(len(keys), 3), 3.6 * math.ceil(len(keys) / 3)), layout="constrained")
    FigureCanvasAgg(figure)
    best = best_case(spec, cases, rows)
    for n, key in enumerate(keys):
        axes = figure.add_subplot(math.ceil(len(keys) / 3), min(len(keys), 3), n + 1)
        points = [(case.params.get(key, case.input.label), v)
                  for case in cases if case.key in rows and (v := _metric(rows[case.key], spec.metric)) is not None]
        numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x, _ in points)
        # Numbers on their own axis; anything else (names, grouped values) one tick per value, as met.
        labels = sorted({x for x, _ in points}) if numeric else list(dict.fromkeys(str(x) for x, _ in points))
        where = {label: (label if numeric else i) for i, label in enumerate(labels)}
        place = (lambda x: where.get(x, np.nan)) if numeric else (lambda x: where.get(str(x), np.nan))
        axes.scatter([place(x) for x, _ in points], [v for _, v in points], s=14, alpha=0.6, color="tab:blue",
                     label="cases")
        if key in spec.grid or not numeric:
            means = [np.mean([v for x, v in points if place(x) == where[label]]) for label in labels]
            axes.plot([where[label] for label in labels], means, "-o", color="tab:orange", ms=4, label="mean")
        if best is not None and points:
            axes.axvline(place(best[0].params.get(key, best[0].input.label)), color="tab:green", lw=1, ls="--",
                         label="best")
        if not numeric:
            axes.set_xticks(range(len(labels)), labels, rotation=20, fontsize=8)
        axes.set_xlabel(key)
        axes.set_ylabel(f"{spec.metric} ({spec.mode})")
        axes.grid(alpha=0.3)
    figure.axes[0].legend(fontsize=7)
    failed = sum(1 for row in rows.values() if row.get("status") == "failed")
    figure.suptitle(f"{len(rows)} of {len(cases)} cases finished, {failed} failed")
    figure.savefig(path, dpi=110)


def write_outputs(out: Path, spec: Spec, cases: Sequence[Case], rows: dict[str, dict[str, Any]], *, final: bool) -> None:
    """``results.csv`` (always); with ``final`` also Parquet, ``summary.png`` and ``best.yaml``."""
    columns, ordered = table(cases, rows)
    write_csv(out / "results.csv", columns, ordered)
    if final and ordered:
        write_parquet(out / "results.parquet", columns, ordered)
        plot_summary(out / "summary.png", spec, cases, rows)
        write_best(out / "best.yaml", spec, cases, rows)
