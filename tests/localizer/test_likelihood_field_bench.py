"""The likelihood field benchmark runs and reports a row per cloud, kernel and thread count."""

from __future__ import annotations

from localizer.experiments import likelihood_field_bench
from shared_data import DATA


def test_benchmark_script_runs(capsys):
    test_map = DATA / "mit-stata" / "test_map.yaml"
    argv = ["--map", str(test_map), "--particles", "50", "--beams", "8", "--runs", "1",
            "--pose", "1.0", "1.0", "0.0", "--max-range", "3.0"]  # fmt: skip
    assert likelihood_field_bench.main(argv) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith(("| tracking", "| spread"))]
    empty = [row for row in rows if "LF-0-beams" in row]
    timed = [row for row in rows if row not in empty]
    assert len(timed) == 8 and all(float(row.split("|")[5]) > 0 for row in timed)
    assert len(empty) == 4 and all(float(row.split("|")[4]) > 0 and "of LF's call" in row for row in empty)
