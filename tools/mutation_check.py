"""A short mutation check: deliberate breakages of the sensor, resampling and motion models.

Each mutant is one exact snippet of one source file replaced by a broken version (a flipped
sign, an off-by-one, swapped parameters, a dropped term). For each, the script copies the tree
(``python/`` and ``tests/``) into a temporary directory, applies the mutant there, runs the
mutant's fast tests against the copy and reports the mutant **killed** (a test failed) or
**survived** (every test passed). The working tree is never modified.

    python tools/mutation_check.py            # every mutant
    python tools/mutation_check.py beam-      # the mutants whose id starts with "beam-"
    python tools/mutation_check.py --list     # the ids, files and tests

To update the list after a module changes, edit :data:`MUTANTS`: a mutant whose original
snippet is no longer in its file (exactly once) is reported as ``stale`` rather than run.
Mutants known to be equivalent (no behaviour changes, so no test can kill them) are listed in
:data:`EQUIVALENT` with the reason, and reported as such.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SENSOR_TESTS = ("tests/localizer/test_sensor_model.py", "tests/localizer/test_config.py")
LF_TESTS = ("tests/localizer/test_likelihood_field_model.py", "tests/localizer/test_likelihood_field_prob.py")
MOTION_TESTS = ("tests/localizer/test_motion_model.py", "tests/localizer/test_config.py")
RESAMPLING_TESTS = ("tests/localizer/test_resampling.py", "tests/localizer/test_filter.py")

BEAM = "python/localizer/core/sensors/beam.py"
SCAN = "python/localizer/core/sensors/scan.py"
LF = "python/localizer/core/sensors/likelihood_field.py"
LFP = "python/localizer/core/sensors/likelihood_field_prob.py"
MOTION = "python/localizer/core/motion.py"
RESAMPLING = "python/localizer/core/resampling.py"


@dataclass(frozen=True)
class Mutant:
    """One deliberate breakage: in ``file``, the only occurrence of ``original`` becomes ``replacement``."""

    id: str
    file: str
    original: str
    replacement: str
    tests: tuple[str, ...]


MUTANTS: list[Mutant] = [
    # The beam model's table and its parameters.
    Mutant("beam-hit-variance", BEAM, "/ (2.0 * sigma_hit**2)) / np.sqrt", "/ (sigma_hit**2)) / np.sqrt", SENSOR_TESTS),
    Mutant("beam-short-support", BEAM, "short_support = (z <= d) & (d > 0)", "short_support = (z < d) & (d > 0)", SENSOR_TESTS),
    Mutant("beam-linear-short-sign", BEAM, "(1.0 - z / d_safe)", "(1.0 + z / d_safe)", SENSOR_TESTS),
    Mutant("beam-exponential-short-of-d", BEAM, "np.exp(-lambda_short * z)", "np.exp(-lambda_short * d_safe)", SENSOR_TESTS),
    Mutant("beam-max-off-by-one", BEAM, "(z == z_max, (width, width))", "(z == z_max - 1, (width, width))", SENSOR_TESTS),
    Mutant("beam-rand-over-width", BEAM, "np.full((width, width), 1.0 / z_max)", "np.full((width, width), 1.0 / width)", SENSOR_TESTS),
    Mutant("beam-mixture-swap", BEAM, "alpha_short * p_short + alpha_max * p_max", "alpha_max * p_short + alpha_short * p_max", SENSOR_TESTS),
    Mutant("beam-no-normalization", BEAM, "return table / table.sum(axis=0, keepdims=True)", "return table", SENSOR_TESTS),
    Mutant("beam-args-swapped", BEAM, "params.alpha_short,\n                params.alpha_max,",
           "params.alpha_max,\n                params.alpha_short,", SENSOR_TESTS),
    Mutant("beam-squash-dropped", BEAM, "squash=self.params.squash,", "squash=1.0,", SENSOR_TESTS),
    Mutant("beam-laser-offset-dropped", BEAM, "sensor_offset=tuple(float(v) for v in laser_pose),",
           "sensor_offset=(0.0, 0.0, 0.0),", SENSOR_TESTS),
    Mutant("beam-reach-check", BEAM, "reach < self.max_range - metres_per_cell / 2", "reach < self.max_range - metres_per_cell * 2",
           SENSOR_TESTS),
    Mutant("beam-sigma-check", BEAM, "(self.sigma_hit > 0, ", "(self.sigma_hit >= 0, ", SENSOR_TESTS),
    # Beam selection and range limits.
    Mutant("scan-range-min-flipped", SCAN, "np.where(ranges < range_min, np.nan, ranges)",
           "np.where(ranges > range_min, np.nan, ranges)", SENSOR_TESTS),
    Mutant("scan-stride-floor", SCAN, "int(np.ceil(n / beams))", "int(np.floor(n / beams))", SENSOR_TESTS),
    Mutant("scan-even-skips-first", SCAN, "np.linspace(0, n - 1, beams)", "np.linspace(1, n - 1, beams)", SENSOR_TESTS),
    Mutant("scan-drop-max-boundary", SCAN, "ranges >= range_cap, np.nan", "ranges > range_cap, np.nan", SENSOR_TESTS),
    Mutant("scan-cap-override-ignored", SCAN, "cap = self.max_range or float(laser_range_max)", "cap = float(laser_range_max)",
           SENSOR_TESTS),
    # The likelihood field models.
    Mutant("lf-border-occupied", LF, "border_value=1)", "border_value=0)", LF_TESTS),
    Mutant("lf-unknown-ignored", LF, "unknown=map.unknown if params.unknown_is_far else None", "unknown=None", LF_TESTS),
    Mutant("lf-z-swapped", LF, "z_hit=p.z_hit,\n            z_rand=p.z_rand,", "z_hit=p.z_rand,\n            z_rand=p.z_hit,", LF_TESTS),
    Mutant("lfp-weighed-counts-skipped", LFP, "int(used.sum() - self.skipped.sum())", "int(used.sum())", LF_TESTS),
    Mutant("lfp-thresholds-swapped", LFP, "(self.beam_skip_distance, self.beam_skip_threshold, self.beam_skip_error_threshold)",
           "(self.beam_skip_distance, self.beam_skip_error_threshold, self.beam_skip_threshold)", LF_TESTS),
    Mutant("lfp-threshold-check", LFP, "(0 <= self.beam_skip_threshold <= 1, ", "(0 <= self.beam_skip_threshold, ", LF_TESTS),
    # The motion models.
    Mutant("gaussian-y-uses-x", MOTION, "self.sigma_y + self.k_trans * t", "self.sigma_x + self.k_trans * t", MOTION_TESTS),
    Mutant("odometry-alphas-swapped", MOTION, "self.alpha1 * rot1**2 + self.alpha2 * trans**2",
           "self.alpha2 * rot1**2 + self.alpha1 * trans**2", MOTION_TESTS),
    Mutant("odometry-rot2-dropped", MOTION, "self.alpha4 * (rot1**2 + rot2**2)", "self.alpha4 * rot1**2", MOTION_TESTS),
    Mutant("odometry-backward-one-side", MOTION, "if abs(rot1) > np.pi / 2:", "if rot1 > np.pi / 2:", MOTION_TESTS),
    Mutant("odometry-rot2-sign", MOTION, "wrap_angle(delta[2] - rot1)", "wrap_angle(delta[2] + rot1)", MOTION_TESTS),
    Mutant("odometry-centimetres-swapped", MOTION, "alpha2 * 1e4, alpha3, alpha4 * 1e-4", "alpha2 * 1e-4, alpha3, alpha4 * 1e4",
           MOTION_TESTS),
    Mutant("gaussian-rot-abs-dropped", MOTION, "self.k_rot * abs(delta[2])", "self.k_rot * delta[2]", MOTION_TESTS),
    # Resampling.
    Mutant("ess-not-squared", RESAMPLING, "1.0 / np.sum(weights * weights)", "1.0 / np.sum(weights)", RESAMPLING_TESTS),
    Mutant("counts-rounding-lost", RESAMPLING, "    counts[-1] += n - below[-1]", "    pass", RESAMPLING_TESTS),
    Mutant("stratified-strata", RESAMPLING, "(rng.random(n) + np.arange(n)) / n", "(rng.random(n) + np.arange(n)) / (n + 1)",
           RESAMPLING_TESTS),
    Mutant("residual-biased-rest", RESAMPLING, "multinomial(n * weights - copies, rest, rng)", "multinomial(weights, rest, rng)",
           RESAMPLING_TESTS),
    Mutant("resample-at-equality", RESAMPLING, "return ess < threshold * n", "return ess <= threshold * n", RESAMPLING_TESTS),
    Mutant("kld-a-off-by-one", RESAMPLING, "a = 2.0 / (9.0 * (k - 1))", "a = 2.0 / (9.0 * k)", RESAMPLING_TESTS),
    Mutant("kld-square-not-cube", RESAMPLING, "(1.0 - a + np.sqrt(a) * z) ** 3", "(1.0 - a + np.sqrt(a) * z) ** 2", RESAMPLING_TESTS),
    Mutant("modes-weight-not-shared", RESAMPLING, "kept = mass[owner] / np.bincount(owner, minlength=len(mass))[owner]",
           "kept = mass[owner]", RESAMPLING_TESTS),
    Mutant("modes-cap-dropped", RESAMPLING, "min(params.mode_particles, particles_wanted // params.keep_modes)",
           "params.mode_particles", RESAMPLING_TESTS),
    Mutant("threshold-check", RESAMPLING, "(0.0 <= self.threshold <= 1.0, ", "(0.0 <= self.threshold, ", RESAMPLING_TESTS),
]

#: Mutants that change no behaviour, with why: no test can kill them, and none should.
EQUIVALENT: dict[str, str] = {}


def copy_tree(destination: Path) -> None:
    """The package sources and tests in ``destination``, importable without the editable install:
    the compiled rangelib module is linked in, and the shared data is reached as it is from here."""
    shutil.copytree(ROOT / "python", destination / "tree" / "python", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "tests", destination / "tree" / "tests", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "pyproject.toml", destination / "tree" / "pyproject.toml")
    import rangelib._rangelib as compiled  # the build the tests run against

    compiled_path = Path(compiled.__file__)
    os.symlink(compiled_path, destination / "tree" / "python" / "rangelib" / compiled_path.name)
    # tests/shared_data.py finds the data at <tree>/../shared/data.
    os.symlink((ROOT.parent / "shared").resolve(), destination / "shared")


#: Runs pytest on the copy: the editable install's finder (which maps the package names to the
#: working tree) is taken out of the import system so that the copy's sources are imported.
RUNNER = """
import sys
sys.meta_path[:] = [f for f in sys.meta_path if type(f).__name__ != "ScikitBuildRedirectingFinder"]
sys.path.insert(0, {python!r})
import pytest
sys.exit(pytest.main({args!r}))
"""


def run_tests(tree: Path, tests: tuple[str, ...]) -> tuple[int, float]:
    """Exit code and wall seconds of the fast tests ``tests`` on ``tree``, stopping at the first failure."""
    args = ["-q", "-x", "-m", "not slow", "-p", "no:cacheprovider", "--no-header", *tests]
    code = RUNNER.format(python=str(tree / "python"), args=args)
    start = time.perf_counter()
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    result = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True)
    return result.returncode, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("prefix", nargs="*", help="run only the mutants whose id starts with one of these")
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.prefix or any(m.id.startswith(p) for p in args.prefix)]
    if args.list:
        for m in chosen:
            print(f"{m.id:32s} {m.file}  [{' '.join(Path(t).name for t in m.tests)}]")
        return 0
    counts = {"killed": 0, "survived": 0, "equivalent": 0, "stale": 0}
    with tempfile.TemporaryDirectory(prefix="mutation-") as scratch:
        base = Path(scratch)
        copy_tree(base)
        tree = base / "tree"
        code, seconds = run_tests(tree, tuple(sorted({t for m in chosen for t in m.tests})))
        if code != 0:
            print(f"the unmutated copy fails its tests (exit {code}): fix them first", file=sys.stderr)
            return 2
        print(f"unmutated copy: tests pass ({seconds:.0f} s)")
        for m in chosen:
            path = tree / m.file
            source = path.read_text()
            if source.count(m.original) != 1:
                counts["stale"] += 1
                print(f"stale       {m.id}: the original snippet is not in {m.file} exactly once")
                continue
            path.write_text(source.replace(m.original, m.replacement))
            try:
                code, seconds = run_tests(tree, m.tests)
            finally:
                path.write_text(source)
            if code == 0:
                verdict = "equivalent" if m.id in EQUIVALENT else "survived"
            else:
                verdict = "killed"
            counts[verdict] += 1
            note = f"  ({EQUIVALENT[m.id]})" if verdict == "equivalent" else ""
            print(f"{verdict:11s} {m.id} ({seconds:.0f} s){note}", flush=True)
    run = counts["killed"] + counts["survived"]
    rate = counts["killed"] / run if run else 0.0
    print(f"\n{counts['killed']} killed, {counts['survived']} survived, {counts['equivalent']} equivalent, "
          f"{counts['stale']} stale: kill rate {rate:.0%} of the {run} non-equivalent mutants")
    return 0 if counts["survived"] == 0 and counts["stale"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
