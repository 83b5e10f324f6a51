"""``localizer refine``: localize, map from the estimates, localize again on the new map; repeat.

Round 0 localizes each log on ``--map``; round ``k >= 1`` builds a map from the scans of every
log at the estimates of round ``k - 1`` (the scans whose estimate passed the convergence test at
that scan: before it, a global localization's estimate is a guess) and localizes the logs on it,
globally, or with ``--track`` from the previous round's first converged estimate on (a map of part
of a building can hold places that look alike which the whole building told apart).
Each round reports the fit of the scans to its map at its estimates: the median reading minus
cast range and the share of beams within 20 cm (:class:`~localizer.eval.scan_fit.ScanFit`).

Writes ``roundK/`` (``map.yaml``, ``map.pgm``, ``occupancy.png`` and the map's ``summary.json``
from round 1 on; ``LOG.tum``, each log's trajectory) and ``refine.json`` (every round's figures).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from localizer.commands.map import add_mapping_flags, mapping_config, parse_extent, write_outputs
from localizer.core.grid_map import Map
from localizer.errors import LocalizerError
from localizer.eval.scan_fit import ScanFit
from localizer.io.cmu_log import read_cmu_log
from localizer.io.maps import load_map
from localizer.io.records import Record, Scan
from localizer.mapping import PosedScans, build_map
from localizer.replay import Convergence, ReplayResult, replay
from localizer.run_config import load_config, profiles

TOLERANCE = 0.2  # metres: a beam fits when its reading is this close to the cast range


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "refine",
        help="rebuild a map from the logs localized on it, and localize them again",
        description="Localize each LOG on MAP, build a map from the scans at the estimates, localize the logs "
        "on the new map, and repeat --rounds times; report each round's scan fit (median reading minus cast, "
        "share of beams within 20 cm).",
    )
    parser.add_argument("--map", required=True, type=Path, help="the starting map: ROS .yaml, CMU .dat[.gz], or an image")
    parser.add_argument("--log", required=True, type=Path, nargs="+", help="CMU log(s) (robotdata*.log[.gz])")
    parser.add_argument("--out", required=True, type=Path, help="output directory (created)")
    parser.add_argument("--rounds", type=int, default=2, help="maps built (default 2)")
    parser.add_argument("--extent", nargs="+", default=["map"], metavar="EXTENT",
                        help="the new maps' rectangle, metres: 'map' (the starting map's, when it is not rotated), "
                        "'auto' (the scans' hits) or four numbers")
    parser.add_argument("--track", action="store_true",
                        help="from round 1 on, track from the previous round's first converged estimate instead of "
                        "localizing globally (the scans before it left out): for maps of part of a building")
    parser.add_argument("--config", type=Path, help="configuration file (see `localizer config`)")
    parser.add_argument("--profile", choices=profiles(), help="start from a shipped profile (see `localizer run --profile`)")
    parser.add_argument("--particles", type=int, help="number of particles")
    parser.add_argument("--seed", type=int, help="random seed")
    add_mapping_flags(parser, resolution_default="the starting map's")
    parser.set_defaults(func=run)


def converged_scans(result: ReplayResult, convergence: Convergence) -> np.ndarray:
    """Which scans' estimates passed the convergence test at that scan, (S,) bool."""
    return ((result.spreads[:, 0] < convergence.position_std) & (result.spreads[:, 1] < convergence.heading_std)
            & (result.cluster_weights >= convergence.min_weight))


def fit_figures(map: Map, result: ReplayResult, mask: np.ndarray, threads: int) -> dict:
    """Scan fit of the masked scans at their estimates: median residual (m), share of beams within 20 cm."""
    if not mask.any():
        return {"scans_measured": 0, "median_residual_m": None, "beam_share_within_20cm": None}
    fit = ScanFit(map, result.max_range, result.laser_offset, tolerance=TOLERANCE, threads=threads)
    ranges = result.ranges[mask].astype(float)
    report = fit.measure(result.poses[mask], ranges, result.angles, search_every=len(ranges) + 1)
    beams = np.sum(np.isfinite(ranges) & (ranges < result.max_range), axis=1)
    share = float(np.sum(report.agreement * beams) / max(int(beams.sum()), 1))
    return {"scans_measured": int(mask.sum()), "median_residual_m": report.median_residual,
            "beam_share_within_20cm": share, "median_scan_agreement": float(np.median(report.agreement))}


def posed_from(result: ReplayResult, records: list[Record], mask: np.ndarray) -> PosedScans:
    """The masked scans of a replay at its estimates."""
    scans = [r for r in records if isinstance(r, Scan)]
    if len(scans) != result.scans:
        raise LocalizerError(f"the replay saw {result.scans} scans, the log holds {len(scans)}")
    return PosedScans([s for s, m in zip(scans, mask) if m], result.poses[mask], len(scans))


def extent_of(values: list[str], map: Map) -> tuple[float, float, float, float] | None:
    """The new maps' rectangle from ``--extent`` (None: automatic)."""
    if values != ["map"]:
        return parse_extent(values)
    x0, y0, yaw = map.origin
    if yaw != 0.0:
        return None
    h, w = map.shape
    return x0, y0, x0 + w * map.resolution, y0 + h * map.resolution


def run(args: argparse.Namespace) -> int:
    if args.rounds < 0:
        raise LocalizerError(f"--rounds must be >= 0, got {args.rounds}")
    flags = {"particles": args.particles, "seed": args.seed, "ray_casting.threads": args.threads}
    config = load_config(args.config, args.profile, flags)
    records = {}
    for log in args.log:
        if not log.is_file():
            raise LocalizerError(f"--log {log}: no such file")
        with read_cmu_log(log, laser=config.laser) as reader:
            records[log] = list(reader)
    map = load_map(args.map)
    mapping = mapping_config(args, resolution=map.resolution)
    extent = extent_of(args.extent, map)
    threads = config.filter.ray_casting.threads
    rounds = []
    starts: dict[Path, tuple[int, np.ndarray]] = {}  # log -> (first record, pose there) of --track
    for k in range(args.rounds + 1):
        out = args.out / f"round{k}"
        out.mkdir(parents=True, exist_ok=True)
        figures, posed = {}, None
        for log, all_records in records.items():
            name = log.name.split(".")[0]
            first, initial = starts.get(log, (0, None))
            stream = all_records[first:]
            result = replay(map, stream, config.filter, initial_pose=initial, tum_path=out / f"{name}.tum",
                            convergence=config.convergence, source=str(log))
            mask = converged_scans(result, config.convergence)
            if args.track and mask.any():
                scan_records = [i for i, r in enumerate(stream) if isinstance(r, Scan)]
                at = int(np.argmax(mask))
                starts[log] = (first + scan_records[at], result.poses[at])
            figures[name] = {"scans": result.scans, "converged_scan": result.converged_scan,
                             **fit_figures(map, result, mask, threads)}
            print(f"round {k} {name}: {_row(figures[name])}", flush=True)
            if mask.any():
                found = posed_from(result, stream, mask)
                posed = found if posed is None else posed + found
        rounds.append({"round": k, "map": str(args.map if k == 0 else out / "map.yaml"), "logs": figures})
        if k == args.rounds:
            break
        if posed is None:
            raise LocalizerError(f"round {k}: no log's estimate converged; no map to build")
        builder = build_map(posed, mapping, extent)
        next_out = args.out / f"round{k + 1}"
        next_out.mkdir(parents=True, exist_ok=True)
        write_outputs(next_out, builder, {"logs": [str(p) for p in args.log], "built_from_round": k,
                                          "scans_used": len(posed), "scans_offered": posed.total})
        map = builder.to_map()  # rays stop at unknown cells, as in every map the filter loads
    (args.out / "refine.json").write_text(json.dumps({"rounds": rounds, "mapping": mapping.to_dict()}, indent=2) + "\n")
    print(f"wrote round0..round{args.rounds} and refine.json in {args.out}")
    return 0


def _row(f: dict) -> str:
    if f["median_residual_m"] is None:
        return f"{f['scans']} scans, none converged"
    return (f"{f['scans_measured']} of {f['scans']} scans converged; median reading - cast "
            f"{100 * f['median_residual_m']:+.1f} cm, {100 * f['beam_share_within_20cm']:.1f}% of beams within 20 cm")
