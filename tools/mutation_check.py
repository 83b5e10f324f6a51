"""A short mutation check: deliberate breakages of the sensor, resampling and motion models.

Each mutant is one exact snippet of one source file replaced by a broken version (a flipped
sign, an off-by-one, swapped parameters, a dropped term). The script copies the tree into a
temporary directory, applies each mutant there in turn, runs the mutant's fast tests against the
copy and reports the mutant **killed** (a test failed) or **survived** (every test passed). The
working tree is never modified.

Python mutants (``python/``) run on a copy of ``python/`` and ``tests/`` that imports the
installed compiled module. C++ mutants (``cpp/``: the motion models, the samplers, ESS, the KLD
count, the kept modes of ``rangelib.FilterCore``) need the module rebuilt: when one is chosen,
the whole source tree is copied and the ``_rangelib`` target configured once with cmake in the
scratch directory (Release, but no LTO: a mutation build need not be the fastest code, and the
link-time step would dominate each rebuild), and the copy's ``python/rangelib`` imports that
build (checked once, on the unmutated copy). Each C++ mutant is applied, built incrementally
(``-j2``; a mutant that fails to compile is an error), tested and reverted; the reverted source
is rebuilt before the next test run.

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
CORE_MOTION_TESTS = ("tests/localizer/test_motion_model.py", "tests/localizer/test_filter_core.py")
CORE_RESAMPLING_TESTS = ("tests/localizer/test_resampling.py", "tests/localizer/test_filter_core.py",
                         "tests/localizer/test_filter.py")

BEAM = "python/localizer/core/sensors/beam.py"
SCAN = "python/localizer/core/sensors/scan.py"
LF = "python/localizer/core/sensors/likelihood_field.py"
LFP = "python/localizer/core/sensors/likelihood_field_prob.py"
MOTION = "python/localizer/core/motion.py"
RESAMPLING = "python/localizer/core/resampling.py"
CORE = "cpp/src/filter_core.cpp"
EDT = "cpp/src/edt.cpp"
CORE_RESAMPLE = "cpp/src/filter_resample.cpp"
SAMPLERS = "cpp/src/resampling.cpp"
CLUSTERS = "cpp/src/clusters.cpp"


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
    Mutant("beam-laser-offset-dropped", BEAM, "sensor_offset=tuple(np.asarray(laser_pose, dtype=float).tolist()),",
           "sensor_offset=(0.0, 0.0, 0.0),", SENSOR_TESTS),
    Mutant("beam-reach-check", BEAM, "reach < self.max_range - self.metres_per_cell / 2",
           "reach < self.max_range - self.metres_per_cell * 2", SENSOR_TESTS),
    Mutant("beam-sigma-check", BEAM, "(self.sigma_hit >= 0, ", "(self.sigma_hit >= -1, ", SENSOR_TESTS),
    # Beam selection and range limits.
    Mutant("scan-range-min-flipped", SCAN, "np.where(ranges < range_min, np.nan, ranges)",
           "np.where(ranges > range_min, np.nan, ranges)", SENSOR_TESTS),
    Mutant("scan-stride-floor", SCAN, "int(np.ceil(n / beams))", "int(np.floor(n / beams))", SENSOR_TESTS),
    Mutant("scan-even-skips-first", SCAN, "np.linspace(0, n - 1, beams)", "np.linspace(1, n - 1, beams)", SENSOR_TESTS),
    Mutant("scan-drop-max-boundary", SCAN, "ranges >= range_cap, np.nan", "ranges > range_cap, np.nan", SENSOR_TESTS),
    Mutant("scan-cap-override-ignored", SCAN, "cap = self.max_range or float(laser_range_max)", "cap = float(laser_range_max)",
           SENSOR_TESTS),
    # The likelihood field models.
    Mutant("lf-outside-not-free", EDT, "f_free[C] = on_edge || free_any", "f_free[C] = free_any",
           ("tests/rangelib/test_likelihood_field_surface.py", *LF_TESTS)),
    Mutant("lf-unknown-ignored", LF, "unknown=map.unknown if params.unknown_is_far else None", "unknown=None", LF_TESTS),
    Mutant("lf-z-swapped", LF, "z_hit=p.z_hit,\n            z_rand=p.z_rand,", "z_hit=p.z_rand,\n            z_rand=p.z_hit,", LF_TESTS),
    Mutant("lfp-weighed-counts-skipped", LFP, "int(used.sum() - self.skipped.sum())", "int(used.sum())", LF_TESTS),
    Mutant("lfp-thresholds-swapped", LFP, "(self.beam_skip_distance, self.beam_skip_threshold, self.beam_skip_error_threshold)",
           "(self.beam_skip_distance, self.beam_skip_error_threshold, self.beam_skip_threshold)", LF_TESTS),
    Mutant("lfp-threshold-check", LFP, "(0 <= self.beam_skip_threshold <= 1, ", "(0 <= self.beam_skip_threshold, ", LF_TESTS),
    # The motion models (rangelib.FilterCore's predict).
    Mutant("gaussian-y-uses-x", CORE, "noise.sigma_y + noise.k_trans * t", "noise.sigma_x + noise.k_trans * t", CORE_MOTION_TESTS),
    Mutant("gaussian-rot-abs-dropped", CORE, "noise.k_rot * std::fabs(delta.theta)", "noise.k_rot * delta.theta", CORE_MOTION_TESTS),
    Mutant("odometry-alphas-swapped", CORE, "std::sqrt(a.alpha1 * rot1 * rot1 + a.alpha2 * trans * trans)",
           "std::sqrt(a.alpha2 * rot1 * rot1 + a.alpha1 * trans * trans)", CORE_MOTION_TESTS),
    Mutant("odometry-rot2-dropped", CORE, "a.alpha4 * (rot1 * rot1 + rot2 * rot2)", "a.alpha4 * rot1 * rot1", CORE_MOTION_TESTS),
    Mutant("odometry-backward-one-side", CORE, "if (std::fabs(rot1) > kPi / 2)", "if (rot1 > kPi / 2)", CORE_MOTION_TESTS),
    Mutant("odometry-backward-not-reversed", CORE, "    trans = -trans;\n", "", CORE_MOTION_TESTS),
    Mutant("odometry-direction-without-rot1", CORE, "for (std::size_t i = 0; i < m; ++i) t[i] += d[3 * i];", "",
           ("tests/localizer/test_filter_step.py",)),
    Mutant("odometry-rot2-sign", CORE, "wrap_angle(delta.theta - rot1)", "wrap_angle(delta.theta + rot1)", CORE_MOTION_TESTS),
    Mutant("odometry-centimetres-swapped", MOTION, "alpha2 * 1e4, alpha3, alpha4 * 1e-4", "alpha2 * 1e-4, alpha3, alpha4 * 1e4",
           MOTION_TESTS),
    # Resampling: ESS, the samplers, KLD-sampling's count, the kept modes.
    Mutant("ess-not-squared", CORE, "lane_sum(first, last, [&](std::size_t i) { return out[i] * out[i]; });",
           "lane_sum(first, last, [&](std::size_t i) { return out[i]; });", CORE_RESAMPLING_TESTS),
    Mutant("ess-set-weights-not-squared", CORE, "    out[i] = w[i] / total;\n    squares += out[i] * out[i];",
           "    out[i] = w[i] / total;\n    squares += out[i];", CORE_RESAMPLING_TESTS),
    Mutant("counts-rounding-lost", SAMPLERS, "  counts[below.size() - 1] += std::uint32_t(n - previous);\n", "",
           CORE_RESAMPLING_TESTS),
    Mutant("counts-margin-dropped", SAMPLERS, "tolerance = count * 0x1p-48;", "tolerance = 0.0;",
           CORE_RESAMPLING_TESTS),
    Mutant("systematic-spacing", SAMPLERS, "const double count = double(n), tolerance", "const double count = double(n + 1), tolerance",
           CORE_RESAMPLING_TESTS),
    Mutant("stratified-strata", SAMPLERS, "(sampler_uniform(seed, stream, i) + double(i)) / double(n); }",
           "(sampler_uniform(seed, stream, i) + double(i)) / double(n + 1); }", CORE_RESAMPLING_TESTS),
    Mutant("residual-biased-rest", SAMPLERS, "scratch.residual[j] = std::max(0.0, share - copies);", "scratch.residual[j] = w[j];",
           CORE_RESAMPLING_TESTS),
    Mutant("resample-at-equality", RESAMPLING, "return ess < threshold * n", "return ess <= threshold * n", RESAMPLING_TESTS),
    Mutant("kld-a-off-by-one", CLUSTERS, "const double k = double(bins - 1);", "const double k = double(bins);", CORE_RESAMPLING_TESTS),
    Mutant("kld-square-not-cube", CLUSTERS, "std::sqrt(a) * z, 3)", "std::sqrt(a) * z, 2)", CORE_RESAMPLING_TESTS),
    Mutant("modes-weight-not-shared", CORE_RESAMPLE, "sum += nw[k] = mass_[c] / double(drawn_[c]);", "sum += nw[k] = mass_[c];",
           CORE_RESAMPLING_TESTS),
    Mutant("modes-cap-dropped", CORE_RESAMPLE, "std::min(kept.mode_particles, kept.wanted / kept.modes)", "kept.mode_particles",
           CORE_RESAMPLING_TESTS),
    Mutant("threshold-check", RESAMPLING, "(0.0 <= self.threshold <= 1.0, ", "(0.0 <= self.threshold, ", RESAMPLING_TESTS),
]

#: Mutants that change no behaviour, with why: no test can kill them, and none should.
EQUIVALENT: dict[str, str] = {
    "counts-rounding-lost": "a systematic position lands past the last interval (cumulative weight exactly 1) only when "
                            "(u + n - 1) / n rounds up to 1, i.e. for an offset u within about n * 2^-53 of 1: no seed a "
                            "test can find draws one",
}


def copy_tree(destination: Path, compiled: bool) -> None:
    """The sources and tests in ``destination / "tree"``, importable without the editable install,
    the shared data reached as it is from here. With ``compiled`` the whole source tree (for a
    cmake build of it, :func:`configure`); without, the installed compiled module is linked in."""
    tree = destination / "tree"
    ignore = shutil.ignore_patterns("__pycache__", "*.so")
    for name in ("python", "tests") + (("cpp",) if compiled else ()):
        shutil.copytree(ROOT / name, tree / name, ignore=ignore)
    for name in ("pyproject.toml",) + (("CMakeLists.txt", "README.md") if compiled else ()):
        shutil.copy2(ROOT / name, tree / name)
    if not compiled:
        import rangelib._rangelib as installed  # the build the tests run against

        installed_path = Path(installed.__file__)
        os.symlink(installed_path, tree / "python" / "rangelib" / installed_path.name)
    # tests/shared_data.py finds the data at <tree>/../shared/data.
    os.symlink((ROOT.parent / "shared").resolve(), destination / "shared")


def configure(destination: Path) -> Path:
    """Configure the copy's ``_rangelib`` build in ``destination / "build"`` and build it, linked
    into the copy's ``python/rangelib``. Release without LTO: each rebuild compiles the one
    mutated source and links, and the link-time optimization would be most of that."""
    import pybind11

    build = destination / "build"
    command = ["cmake", "-S", str(destination / "tree"), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
               "-DCMAKE_INTERPROCEDURAL_OPTIMIZATION=OFF", f"-DPython_EXECUTABLE={sys.executable}",
               f"-Dpybind11_DIR={pybind11.get_cmake_dir()}"]
    if shutil.which("ninja"):
        command += ["-G", "Ninja"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"cmake could not configure the copy:\n{result.stdout}{result.stderr}")
    if not build_module(build):
        raise SystemExit("the unmutated copy does not build")
    (module,) = build.glob("_rangelib*.so")
    os.symlink(module, destination / "tree" / "python" / "rangelib" / module.name)
    return build


def build_module(build: Path) -> bool:
    """Whether the (incremental) build of the copy's ``_rangelib`` succeeded (two jobs at most)."""
    result = subprocess.run(["cmake", "--build", str(build), "--target", "_rangelib", "-j2"], capture_output=True, text=True)
    return result.returncode == 0


#: Runs pytest on the copy: the editable install's finder (which maps the package names to the
#: working tree) is taken out of the import system so that the copy's sources are imported.
RUNNER = """
import sys
sys.meta_path[:] = [f for f in sys.meta_path if type(f).__name__ != "ScikitBuildRedirectingFinder"]
sys.path.insert(0, {python!r})
{body}
"""
PYTEST = "import pytest\nsys.exit(pytest.main({args!r}))"
WHERE = "import localizer, rangelib._rangelib\nprint(rangelib._rangelib.__file__)\nprint(localizer.__file__)"


def run_in_copy(tree: Path, body: str) -> subprocess.CompletedProcess[str]:
    """``body`` run by this interpreter in ``tree``, importing the copy's packages."""
    code = RUNNER.format(python=str(tree / "python"), body=body)
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    return subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True)


def run_tests(tree: Path, tests: tuple[str, ...]) -> tuple[int, float, str]:
    """Exit code, wall seconds and first failure (pytest's summary line) of the fast tests
    ``tests`` on ``tree``, stopping at the first failure."""
    args = ["-q", "-x", "-m", "not slow", "-p", "no:cacheprovider", "--no-header", *tests]
    start = time.perf_counter()
    result = run_in_copy(tree, PYTEST.format(args=args))
    failures = [line for line in result.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    return result.returncode, time.perf_counter() - start, (failures[:1] or [""])[0]


def check_imports(tree: Path) -> None:
    """Stop unless the copy imports its own packages (and compiled module): print where they are."""
    result = run_in_copy(tree, WHERE)
    paths = result.stdout.split()
    if result.returncode != 0 or len(paths) != 2:
        raise SystemExit(f"the copy does not import:\n{result.stderr}")
    for path in paths:
        # The compiled module is a link into the copy (to its build or the installed module).
        if not Path(path).is_relative_to(tree / "python"):
            raise SystemExit(f"the copy imports {path}, not its own module")
        print(f"the copy imports {path} -> {Path(path).resolve()}")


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
    counts = {"killed": 0, "survived": 0, "equivalent": 0, "stale": 0, "error": 0}
    start = time.perf_counter()
    compiled = any(m.file.startswith("cpp/") for m in chosen)
    with tempfile.TemporaryDirectory(prefix="mutation-") as scratch:
        base = Path(scratch)
        copy_tree(base, compiled)
        tree = base / "tree"
        build = configure(base) if compiled else None
        if build is not None:
            print(f"copy built ({time.perf_counter() - start:.0f} s)")
        check_imports(tree)
        code, seconds, failure = run_tests(tree, tuple(sorted({t for m in chosen for t in m.tests})))
        if code != 0:
            print(f"the unmutated copy fails its tests (exit {code}, {failure}): fix them first", file=sys.stderr)
            return 2
        print(f"unmutated copy: tests pass ({seconds:.0f} s)")
        stale_build = False  # a reverted C++ source not yet rebuilt
        for m in chosen:
            path = tree / m.file
            source = path.read_text()
            if source.count(m.original) != 1:
                counts["stale"] += 1
                print(f"stale       {m.id}: the original snippet is not in {m.file} exactly once")
                continue
            path.write_text(source.replace(m.original, m.replacement))
            rebuild = build is not None and (m.file.startswith("cpp/") or stale_build)
            try:
                compiles = build is None or not rebuild or build_module(build)
                code, seconds, failure = run_tests(tree, m.tests) if compiles else (-1, 0.0, "")
            finally:
                path.write_text(source)
            if rebuild:
                stale_build = m.file.startswith("cpp/")
            if code == -1:
                verdict = "error"
            elif code == 0:
                verdict = "equivalent" if m.id in EQUIVALENT else "survived"
            else:
                verdict = "killed"
            counts[verdict] += 1
            note = {"equivalent": f"  ({EQUIVALENT.get(m.id)})", "error": "  (does not compile: fix the mutant)",
                    "killed": f"  {failure}"}.get(verdict, "")
            print(f"{verdict:11s} {m.id} ({seconds:.0f} s){note}", flush=True)
        if stale_build and build is not None and not build_module(build):
            print("the reverted copy does not build", file=sys.stderr)
    run = counts["killed"] + counts["survived"]
    rate = counts["killed"] / run if run else 0.0
    print(f"\n{counts['killed']} killed, {counts['survived']} survived, {counts['equivalent']} equivalent, "
          f"{counts['stale']} stale, {counts['error']} errors: kill rate {rate:.0%} of the {run} non-equivalent "
          f"mutants ({time.perf_counter() - start:.0f} s)")
    return 0 if counts["survived"] == counts["stale"] == counts["error"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
