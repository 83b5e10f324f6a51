"""``localizer eval``: errors of an estimated trajectory against ground truth (TUM files).

Prints the figures; with ``--out DIR`` also writes ``DIR/eval.json`` and ``DIR/errors.png``
(position and heading error over time).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import sys

from localizer.errors import LocalizerError
from localizer.eval.evaluate import CONVERGENCE_THRESHOLD, MATCH_TOLERANCE, RPE_DISTANCE, evaluate, format_report, write_metrics
from localizer.io.trajectory import read_tum


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "eval",
        help="compare an estimated trajectory with ground truth",
        description="Match the poses of two TUM trajectories by timestamp (no alignment: both are in the "
        "map frame) and report the absolute position and heading errors, the relative error over 1 m "
        "and the time to convergence.",
    )
    parser.add_argument("--gt", required=True, type=Path, help="ground-truth trajectory (TUM)")
    parser.add_argument("--est", required=True, type=Path, help="estimated trajectory (TUM)")
    parser.add_argument("--out", type=Path, help="directory for eval.json and errors.png")
    parser.add_argument("--tolerance", type=float, default=MATCH_TOLERANCE, help="largest timestamp gap of a match, s")
    parser.add_argument("--threshold", type=float, default=CONVERGENCE_THRESHOLD, help="convergence threshold, metres")
    parser.add_argument("--rpe-distance", type=float, default=RPE_DISTANCE, help="path length of the relative error, metres")
    parser.set_defaults(func=run)


#: Below this share of the shorter trajectory matched, the two are not of the same run: refused.
MIN_MATCHED = 0.5
#: Below this share, the figures describe part of the run only: a warning.
WARN_MATCHED = 0.9


def check_matches(matched: int, gt: int, est: int, tolerance: float) -> str | None:
    """A warning when few poses matched, None when enough did.

    Raises
    ------
    LocalizerError
        When under :data:`MIN_MATCHED` of the shorter trajectory matched.
    """
    shorter = max(min(gt, est), 1)
    share = matched / shorter
    text = (f"only {matched} of {shorter} poses match (ground truth {gt}, estimate {est}, within {tolerance} s)")
    if share < MIN_MATCHED:
        raise LocalizerError(f"{text}: not the same run? (a larger --tolerance if the stamps are offset)")
    if share < WARN_MATCHED:
        return f"warning: {text}: the figures cover {share:.0%} of the run"
    return None


def run(args: argparse.Namespace) -> int:
    gt, est = read_tum(args.gt), read_tum(args.est)
    evaluation = evaluate(
        *gt,
        *est,
        tolerance=args.tolerance,
        convergence_threshold=args.threshold,
        rpe_distance=args.rpe_distance,
    )
    warning = check_matches(len(evaluation.times), len(gt[0]), len(est[0]), args.tolerance)
    if warning is not None:
        print(f"localizer eval: {warning}", file=sys.stderr)
    metrics = evaluation.metrics()
    print(format_report(metrics))
    if args.out is not None:
        from localizer.plots import plot_errors

        write_metrics(args.out / "eval.json", metrics)
        plot_errors(args.out / "errors.png", evaluation)
        print(f"wrote eval.json, errors.png in {args.out}")
    return 0
