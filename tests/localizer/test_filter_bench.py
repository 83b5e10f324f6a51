"""The step benchmark harness runs and reports one row per configuration."""

from __future__ import annotations

import numpy as np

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
    assert all(float(r[3]) > 0 and float(r[5]) > 0 for r in rows)  # step and kernel times
