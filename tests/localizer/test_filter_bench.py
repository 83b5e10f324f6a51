"""The step benchmark harness runs and reports one row per configuration."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from localizer.core.casters import METHODS
from localizer.experiments.bench import main
from localizer.io.maps import load_map
from shared_data import DATA


def test_bench_prints_a_row_per_configuration(capsys):
    path = DATA / "mit-stata" / "test_map.yaml"
    pose = load_map(path).cell_to_world(np.array([[10.5, 20.5]]))[0]
    argv = ["--map", str(path), "--pose", str(pose[0]), str(pose[1]), "0.3", "--particles", "50", "200",
            "--threads", "1", "--repeats", "1", "--methods", "rm", "bl", "--max-range", "5"]  # fmt: skip
    assert main(argv) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines() if line.split()[:1] in (["rm"], ["bl"])]
    assert [(r[0], int(r[2])) for r in rows] == [("rm", 50), ("rm", 200), ("bl", 50), ("bl", 200)]
    for r in rows:  # the columns are the figures they name: rates and ratios from the printed times
        step_ms, hz, kernel_ms, ratio = float(r[3]), float(r[4]), float(r[5]), float(r[6])
        # Times are printed to 0.01 ms, rates to 0.1 Hz and ratios to 0.01: each lies within what
        # the printed times' rounding intervals allow.
        assert 1e3 / (step_ms + 0.005) - 0.05 <= hz <= 1e3 / (step_ms - 0.005) + 0.05
        assert (step_ms - 0.005) / (kernel_ms + 0.005) - 0.005 <= ratio <= (step_ms + 0.005) / (kernel_ms - 0.005) + 0.005
        assert 0 < float(r[8])  # the prediction alone, a part of the step


def test_the_module_runs_with_its_default_map_and_methods():
    """``python -m localizer.experiments.bench`` as BENCHMARKS runs it, with small sizes."""
    root = Path(__file__).resolve().parents[2]
    argv = [sys.executable, "-m", "localizer.experiments.bench", "--particles", "100", "--threads", "1", "--repeats", "1"]
    done = subprocess.run(argv, cwd=root, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = [line.split() for line in done.stdout.splitlines() if line.split()[:1] in ([m] for m in METHODS)]
    assert [r[0] for r in rows] == [m for m in METHODS if m != "bl"]  # every method but bl, in order
    assert all(int(r[2]) == 100 for r in rows)


def test_another_sensor_model_is_one_row_per_size_whatever_the_methods(capsys):
    path = DATA / "mit-stata" / "test_map.yaml"
    pose = load_map(path).cell_to_world(np.array([[10.5, 20.5]]))[0]
    argv = ["--map", str(path), "--pose", str(pose[0]), str(pose[1]), "0.3", "--particles", "50", "--threads", "1",
            "--repeats", "1", "--max-range", "5", "--sensor-model", "likelihood_field"]  # fmt: skip
    assert main(argv) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines() if line.split()[:1] == ["likelihood_field"]]
    assert [(r[1], int(r[2])) for r in rows] == [("1", 50)] and float(rows[0][5]) > 0
