"""Benchmark of ``localizer calibrate`` on ``localizer simulate`` logs whose noise is known.

Run ``python -m localizer.experiments.calibration_bench --out DIR`` from the project root. For
each setting (a map, a laser, the simulator's range sigma and short / max / random rates) it
simulates a drive, calibrates the beam model at the true poses (``--poses``), at the poses of a
global localization (refined, the default) and at the raw estimates (``--no-refine``), and
prints a Markdown table of the fitted values beside the truth.

The true mixture weights follow from the simulator's rules (:mod:`localizer.sim.noise`) and the
share ``f`` of beams that hit something within the range cap (counted by casting the simulator's
rays from the true poses of the scans calibrated on): ``z_hit = (1 - s - m - r) f``,
``z_short = s f``, ``z_max = m f + (1 - r)(1 - f)``, ``z_rand = r``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
from pathlib import Path

import numpy as np
import rangelib

from localizer.cli import main
from localizer.core.se2 import laser_poses
from localizer.io.map_writer import save_map
from localizer.io.maps import load_map
from localizer.io.trajectory import read_tum
from localizer.sim.demo_map import FloorPlan, build_demo_map

#: name -> map (a path, or "demo" for a procedural floor made here), seconds, laser, noise.
SETTINGS = {
    "floor": {"map": "demo", "duration": 40, "seed": 2, "beams": 180, "fov": float(np.pi), "range_max": 12.0,
              "sigma": 0.05, "short": 0.05, "max": 0.02, "random": 0.04},
    "basement": {"map": "../shared/data/mit-stata/basement_fixed.map.yaml", "duration": 40, "seed": 6, "beams": 90,
                 "fov": 4.7, "range_max": 30.0, "sigma": 0.12, "short": 0.10, "max": 0.04, "random": 0.07},
}  # fmt: skip
RUNS = {"true poses": ["--poses", "{sim}/ground_truth.tum"], "localized, refined": [], "localized, raw": ["--no-refine"]}
NAMES = ("sigma_hit", "z_hit", "z_short", "z_max", "z_rand")


def truth(map_path: Path, sim: Path, setting: dict, scans: list[int]) -> dict[str, float]:
    """The simulator's sigma and mixture weights over the scans calibrated on."""
    _, poses = read_tum(sim / "ground_truth.tum")
    angles = -setting["fov"] / 2 + setting["fov"] / setting["beams"] * np.arange(setting["beams"])
    caster = rangelib.Bresenham(load_map(map_path).grid, setting["range_max"])
    f = float(np.mean(caster.calc_range_repeat_angles(laser_poses(poses[scans], (0.25, 0.0, 0.0)), angles) < setting["range_max"]))
    s, m, r = setting["short"], setting["max"], setting["random"]
    return {"sigma_hit": setting["sigma"], "z_hit": (1 - s - m - r) * f, "z_short": s * f,
            "z_max": m * f + (1 - r) * (1 - f), "z_rand": r}  # fmt: skip


def quiet(argv: list[str]) -> int:
    """``localizer ARGV`` without its report on stdout (the table goes there)."""
    with contextlib.redirect_stdout(io.StringIO()):
        return main(argv)


def run_setting(name: str, setting: dict, out: Path) -> list[str]:
    """Simulate, calibrate three ways; the table rows."""
    out.mkdir(parents=True, exist_ok=True)
    map_path = Path(setting["map"]) if setting["map"] != "demo" else save_map(
        build_demo_map(5, FloorPlan(width=30.0, height=20.0)), out / "floor.yaml")
    sim = out / "sim"
    laser = ["--beams", str(setting["beams"]), "--fov", str(setting["fov"]), "--range-max", str(setting["range_max"])]
    noise = ["--range-sigma", str(setting["sigma"]), "--short-rate", str(setting["short"]),
             "--max-rate", str(setting["max"]), "--random-rate", str(setting["random"])]  # fmt: skip
    assert quiet(["simulate", "--map", str(map_path), "--out", str(sim), "--duration", str(setting["duration"]),
                  "--seed", str(setting["seed"]), *laser, *noise]) == 0  # fmt: skip
    config = out / "laser.yaml"
    config.write_text(f"laser:\n  beams: {setting['beams']}\n  fov: {setting['fov']}\n  max_range: {setting['range_max']}\n")
    rows = []
    for run, flags in RUNS.items():
        cal = out / run.replace(", ", "_").replace(" ", "_")
        args = [flag.format(sim=sim) for flag in flags]
        assert quiet(["calibrate", "--map", str(map_path), "--log", str(sim / "log.log"), "--config", str(config),
                      "--out", str(cal), *args]) == 0  # fmt: skip
        report = json.loads((cal / "calibration.json").read_text())
        true = truth(map_path, sim, setting, report["scan_indices"])
        fitted = report["fitted"]
        cells = [f"{fitted[k]:.4f} ({true[k]:.4f})" for k in NAMES]
        worst = max(abs(fitted[k] - true[k]) for k in NAMES[1:])
        rows.append(f"| {name} | {run} | {report['scans_used']} | {report['beams']} | " + " | ".join(cells)
                    + f" | {100 * (fitted['sigma_hit'] / true['sigma_hit'] - 1):+.1f}% | {worst:.4f} |")
    return rows


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="working directory (logs, calibrations)")
    parser.add_argument("--settings", nargs="+", choices=list(SETTINGS), default=list(SETTINGS))
    return parser.parse_args(argv)


def main_bench(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    print("| log | poses | scans | beams | " + " | ".join(f"{k} (true)" for k in NAMES) + " | sigma error | worst weight error |")
    print("|---" * (6 + len(NAMES)) + "|")
    for name in args.settings:
        for row in run_setting(name, SETTINGS[name], args.out / name):
            print(row, flush=True)


if __name__ == "__main__":
    main_bench()
