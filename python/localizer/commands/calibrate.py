"""``localizer calibrate``: learn a sensor model's intrinsic parameters from a log (Probabilistic Robotics Table 6.2).

The log is localized with the filter (the configuration as ``localizer run`` reads it, with its
own sensor model whichever model is fitted); the scans from convergence on, outside any stretch
where it was lost, are taken at their estimated poses, each refined under a beam mixture fitted
at them (:mod:`localizer.eval.pose_refinement`); or, with ``--poses TRAJ.tum``, every scan at
its pose in that trajectory, matched as ``localizer map`` matches them (ground truth, or a run's
trajectory from its convergence on). At those poses the map predicts each beam (the beam model:
the range cast by exact ray marching; the likelihood field: the endpoint's distance to the
nearest obstacle) and EM fits the model's mixture to the readings
(:mod:`localizer.eval.calibration`).

Writes to ``--out``: ``calibrated.yaml`` (the configuration with the fitted values, in its own
units, metres: the beam model's ``sigma_hit`` with its table's rounding added, the table's
``metres_per_cell`` and ``table_width`` pinned), ``calibration.json``
(the fitted values in metres, iterations, log-likelihood, counts, the scans used) and
``residuals.png`` (the fitted mixture over the histogram of the residuals).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from localizer.calibration_plot import plot_residuals
from localizer.commands.map import converged_time
from localizer.commands.map_args import add_map_arguments, load_map_of, map_config
from localizer.core.grid_map import Map
from localizer.core.se2 import wrap_angle
from localizer.core.sensors.likelihood_field import LikelihoodFieldModel
from localizer.errors import LocalizerError
from localizer.eval.calibration import BeamMixture, Fit, fit_beam, fit_likelihood_field
from localizer.eval.calibration_samples import METHOD, beam_samples, endpoint_distances
from localizer.eval.pose_refinement import refine_poses
from localizer.io.cmu_log import read_cmu_log
from localizer.io.records import Scan
from localizer.io.trajectory import read_tum
from localizer.mapping.poses import match_scans
from localizer.outputs import OutputDir
from localizer.replay import ReplayResult, replay
from localizer.run_config import RunConfig, config_text, load_config, profiles
from localizer.version import code_version

OUTPUTS = ("calibrated.yaml", "calibration.json", "residuals.png")
MODELS = ("beam", "likelihood_field")
#: Rounds of (fit the beam mixture, refine the poses under it) at most, and the relative change
#: of sigma_hit between rounds below which they stop.
REFINE_ROUNDS, REFINE_SETTLED = 6, 0.01


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "calibrate",
        help="learn the sensor model's parameters from a log (EM at the poses of a localized run)",
        description="Localize LOG in MAP, then fit the sensor model's mixture (beam: z_hit, z_short, z_max, z_rand, "
        "sigma_hit, lambda_short; likelihood field: z_hit, z_rand, sigma_hit) to the scans at the estimated poses by "
        "EM (Probabilistic Robotics Table 6.2). Writes DIR/calibrated.yaml for `localizer run --config`, "
        "DIR/calibration.json and DIR/residuals.png.",
    )
    parser.add_argument("--map", required=True, type=Path, help="map: ROS .yaml, CMU .dat[.gz], or an image with --resolution")
    parser.add_argument("--log", required=True, type=Path, help="CMU log (robotdata*.log[.gz])")
    parser.add_argument("--out", required=True, type=Path, help="output directory (created; an earlier calibration's outputs in it are replaced)")
    parser.add_argument("--config", type=Path, help="configuration to localize with and to calibrate (see `localizer config`)")
    parser.add_argument("--profile", choices=profiles(), help="start from a shipped profile (see `localizer run --profile`)")
    parser.add_argument("--sensor-model", choices=MODELS,
                        help="the model to fit, and select in calibrated.yaml (default: the configuration's); the log is "
                        "localized with the configuration's model either way")
    parser.add_argument("--poses", type=Path, metavar="TRAJ.tum",
                        help="known robot poses (TUM: ground truth, or a run's trajectory.tum, from its convergence on): "
                        "calibrate at them instead of localizing")
    parser.add_argument("--refine", action=argparse.BooleanOptionalAction,
                        help="refine each scan's pose under a fitted beam mixture first (default: when localizing, "
                        "not at --poses; --no-refine: at the filter's estimates as they are)")
    parser.add_argument("--particles", type=int, help="particles of the localization (default: the configuration's)")
    parser.add_argument("--seed", type=int, help="random seed of the localization (default: the configuration's)")
    parser.add_argument("--threads", type=int, help="ray-casting threads, 0 = all cores (default: the configuration's)")
    parser.add_argument("--initial-pose", type=float, nargs=3, metavar=("X", "Y", "THETA"),
                        help="localize by tracking from this map pose (metres, radians) instead of globally")
    parser.add_argument("--skip-bad-lines", action="store_true", help="skip malformed log lines instead of stopping")
    add_map_arguments(parser)
    parser.set_defaults(func=run)


def build_config(args: argparse.Namespace) -> tuple[RunConfig, str]:
    """The configuration (defaults or ``--profile``, then ``--config``, then the flags) and the model to fit."""
    flags = {"particles": args.particles, "seed": args.seed, "ray_casting.threads": args.threads}
    config = map_config(args, load_config(args.config, args.profile, flags))
    model = args.sensor_model or config.filter.sensor_model
    if model not in MODELS:
        raise LocalizerError(f"calibrate fits the {' or '.join(MODELS)} model, not {model!r}: give --sensor-model")
    return config, model


def known_poses(path: Path, scans: list[Scan]) -> tuple[np.ndarray, np.ndarray]:
    """The scans that have a pose in the TUM file (at their stamp, or interpolated between poses
    at most 0.5 s apart; from convergence on when the run's ``summary.json`` sits beside it):
    (indices (S,), poses (S, 3))."""
    times, poses = read_tum(path)
    posed = match_scans(scans, times, poses, start=converged_time(path, times), min_share=0.0, source=str(path))
    number = {id(scan): i for i, scan in enumerate(scans)}
    return np.array([number[id(scan)] for scan in posed.scans], dtype=np.intp), posed.poses


def localized_poses(result: ReplayResult) -> np.ndarray:
    """Indices of the scans to calibrate on: from convergence on, outside the stretches where it was lost."""
    if not result.converged:
        raise LocalizerError("the localization did not converge: no scans to calibrate on "
                             "(try --initial-pose, more --particles, or known poses with --poses)")  # fmt: skip
    keep = np.zeros(result.scans, dtype=bool)
    keep[result.converged_scan:] = True
    for lost, back in result.losses:
        keep[lost: back if back is not None else result.scans] = False
    return np.flatnonzero(keep)


def refined(map: Map, poses: np.ndarray, ranges: np.ndarray, scan: Scan, max_range: float, short_model: str) -> tuple[np.ndarray, list[float]]:
    """The poses refined under a beam mixture fitted at them, in rounds until its sigma_hit settles;
    and the sigma_hit (m) of each round's fit."""
    sigmas: list[float] = []
    for _ in range(REFINE_ROUNDS):
        fit = fit_beam(*beam_samples(map, poses, ranges, scan.angles, scan.laser_pose, max_range, scan.range_min), max_range, short_model)
        assert isinstance(fit.mixture, BeamMixture)
        sigmas.append(fit.mixture.sigma_hit)
        if len(sigmas) > 1 and abs(sigmas[-1] - sigmas[-2]) < REFINE_SETTLED * sigmas[-2]:
            break
        poses = refine_poses(map, poses, ranges, scan.angles, scan.laser_pose, fit.mixture, scan.range_min)
    return poses, sigmas


def calibrated_config(config: RunConfig, model: str, fit: Fit, map: Map, max_range: float) -> tuple[RunConfig, dict[str, Any]]:
    """The configuration with ``model`` selected and its fitted values in the configuration's units; and those values."""
    mixture = fit.mixture
    if isinstance(mixture, BeamMixture):
        metres_per_cell = config.filter.beam.resolved(map.resolution, max_range)[0]
        values: dict[str, Any] = {
            "alpha_hit": mixture.z_hit, "alpha_short": mixture.z_short, "alpha_max": mixture.z_max,
            "alpha_rand": mixture.z_rand,
            # The fit compares exact ranges; the table rounds the reading and the cast range to its
            # cells besides (c^2 / 12 each, the derived rule's term), so the file's hit width has it too.
            "sigma_hit": float(np.hypot(mixture.sigma_hit, metres_per_cell / np.sqrt(6.0))),
            "metres_per_cell": metres_per_cell,
            # Max readings must land in the table's last cell, z_max.
            "table_width": int(round(max_range / metres_per_cell)) + 1,
        }  # fmt: skip
        if mixture.short_model == "exponential":
            values["lambda_short"] = mixture.lambda_short
    else:
        values = {"z_hit": mixture.z_hit, "z_rand": mixture.z_rand, "sigma_hit": mixture.sigma_hit}
    return config.with_filter(sensor_model=model, **{f"{model}.{k}": v for k, v in values.items()}), values


def write_outputs(out: OutputDir, args: argparse.Namespace, config: RunConfig, model: str, fit: Fit,
                  data: tuple[np.ndarray, ...], map: Map, max_range: float, provenance: dict[str, Any]) -> RunConfig:  # fmt: skip
    """calibrated.yaml, calibration.json and residuals.png; returns the calibrated configuration."""
    calibrated, values = calibrated_config(config, model, fit, map, max_range)
    header = (f"# `localizer calibrate` of {args.log} in {args.map} ({fit.beams} beams, code {code_version()}):\n"
              f"# sensor_model and its {model} section are fitted; the rest is the configuration it localized with.\n")  # fmt: skip
    out.write_text("calibrated.yaml", header + config_text(calibrated))
    mixture = dataclasses.asdict(fit.mixture)
    if mixture.get("short_model") == "linear":
        mixture.pop("lambda_short")
    report = {
        "map": str(args.map), "log": str(args.log), "sensor_model": model, "code_version": code_version(),
        **provenance, "max_range": max_range,
        "fitted": mixture, "config_values": {f"{model}.{k}": v for k, v in values.items()},
        "iterations": fit.iterations, "converged": fit.converged, "beams": fit.beams,
        "log_likelihood": fit.log_likelihood, "log_likelihood_per_beam": fit.log_likelihood / fit.beams,
        "log_likelihoods": fit.log_likelihoods.tolist(), "counts": fit.counts,
    }  # fmt: skip
    out.write_text("calibration.json", json.dumps(report, indent=2) + "\n")
    title = f"{args.log.name}: {model} model fitted to {fit.beams} beams of {provenance['scans_used']} scans"
    out.wrote(plot_residuals(out / "residuals.png", fit, data, title=title).name)
    return calibrated


def run(args: argparse.Namespace) -> int:
    if not args.log.is_file():
        raise LocalizerError(f"--log {args.log}: no such file")
    config, model = build_config(args)
    map = load_map_of(args.map, args, config)
    with read_cmu_log(args.log, laser=config.laser, skip_bad_lines=args.skip_bad_lines) as reader:
        records = list(reader)
    scans = [r for r in records if isinstance(r, Scan)]
    if not scans:
        raise LocalizerError(f"{args.log}: no laser scans")
    out = OutputDir(args.out, OUTPUTS)
    out.clear()

    provenance: dict[str, Any] = {"poses": str(args.poses) if args.poses else "localized"}
    if args.poses is not None:
        index, poses = known_poses(args.poses, scans)
    else:
        result = replay(map, records, config.filter, initial_pose=np.array(args.initial_pose) if args.initial_pose else None,
                        convergence=config.convergence, source=str(args.log))  # fmt: skip
        index = localized_poses(result)
        poses = result.poses[index]
        provenance.update(localized_with=config.filter.sensor_model, converged_scan=result.converged_scan,
                          convergence_losses=len(result.losses))  # fmt: skip
    first = scans[0]
    ranges = np.array([scans[i].ranges for i in index], dtype=float)
    max_range = config.filter.scan.range_cap(first.range_max)
    provenance.update(scans=len(scans), scans_used=len(index), scan_indices=[int(i) for i in index])
    if args.refine or (args.refine is None and args.poses is None):
        start = poses
        poses, sigmas = refined(map, poses, ranges, first, max_range, config.filter.beam.short_model)
        provenance["refinement"] = {
            "sigma_hit_per_round": sigmas,
            "median_shift_m": float(np.median(np.hypot(*(poses - start)[:, :2].T))),
            "median_turn_deg": float(np.degrees(np.median(np.abs(wrap_angle(poses[:, 2] - start[:, 2]))))),
        }
    if model == "beam":
        measured, expected = beam_samples(map, poses, ranges, first.angles, first.laser_pose, max_range, first.range_min)
        data: tuple[np.ndarray, ...] = (measured, expected)
        fit = fit_beam(measured, expected, max_range, short_model=config.filter.beam.short_model)
        provenance["ray_casting"] = METHOD
    else:
        field = LikelihoodFieldModel(map, config.filter.likelihood_field, max_range=max_range, ray_casting=config.filter.ray_casting)
        data = (endpoint_distances(field, poses, ranges, first.angles, first.laser_pose, first.range_min),)
        fit = fit_likelihood_field(data[0], max_range)
    calibrated = write_outputs(out, args, config, model, fit, data, map, max_range, provenance)

    if not fit.converged:
        print(f"localizer calibrate: warning: EM stopped after {fit.iterations} iterations before settling", file=sys.stderr)
    section = calibrated.filter.sensor
    print(f"fitted the {model} model to {fit.beams} beams of {len(index)} scans in {fit.iterations} "
          f"EM iterations: " + ", ".join(f"{k}={v:.4g}" for k, v in section.to_dict().items() if isinstance(v, float)))  # fmt: skip
    print(out.listing())
    return 0
