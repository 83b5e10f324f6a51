"""Does beam skipping help with unmapped obstacles? beam vs likelihood_field vs likelihood_field_prob.

Simulated drives (:func:`localizer.experiments.sim_table.simulate_and_localize`) with
``obstacles`` boxes near the path that the scans see and the map does not have, localized by
each sensor model with the simulation table's settings; prints the position RMSE over the whole
drive (a stretch spent lost counts) and how many runs converged.

    python -m localizer.experiments.beam_skip [--map basement] [--obstacles 0 8 16] [--seeds 0 1 2] [--mode tracking]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from localizer.io.maps import load_map
from localizer.experiments.sim_table import MAPS, simulate_and_localize

MODELS = ("beam", "likelihood_field", "likelihood_field_prob")


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and print a Markdown table (one row per obstacle count and model)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", choices=list(MAPS), default="basement")
    parser.add_argument("--data", type=Path, default=Path("..") / "shared" / "data")
    parser.add_argument("--obstacles", type=int, nargs="+", default=[0, 8, 16])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--mode", choices=["tracking", "global"], default="tracking")
    parser.add_argument("--noise", default="some")
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--squash", type=float, default=1 / 2.2, help="the likelihood fields' squash (the beam model's is 1/2.2)")
    args = parser.parse_args(argv)
    map = load_map(args.data / MAPS[args.map])
    print("| obstacles | sensor model | position RMSE per seed (cm) | mean (cm) | converged |")
    print("|---|---|---|---|---|")
    for obstacles in args.obstacles:
        for model in MODELS:
            overrides: dict[str, object] = {"sensor_model": model}
            if model != "beam":
                overrides[f"{model}.squash"] = args.squash
            errors, converged = [], 0
            for seed in args.seeds:
                with tempfile.TemporaryDirectory() as tmp:
                    evaluation, _, _ = simulate_and_localize(
                        map, args.noise, seed, args.mode, duration=args.duration, obstacles=obstacles,
                        filter_overrides=overrides, workdir=Path(tmp),
                    )  # fmt: skip
                metrics = evaluation.metrics()
                converged += bool(metrics["convergence"]["converged"])
                rmse = metrics["ate_position_m"]["rmse"]  # over the whole drive: a lost stretch counts
                errors.append(float("nan") if rmse is None else 100 * rmse)
            per_seed = " ".join(f"{e:.1f}" for e in errors)
            mean = sum(errors) / len(errors)
            print(f"| {obstacles} | {model} | {per_seed} | {mean:.1f} | {converged}/{len(args.seeds)} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
