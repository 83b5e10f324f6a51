"""Small paths of the readers and the sweep command: a log that is a folder, a pose far off any
map, a corrupt compressed log counted, the sweep's progress and its --out."""

from __future__ import annotations

import gzip
from pathlib import Path
from types import SimpleNamespace

import pytest

from localizer.cli import main
from localizer.commands.sweep import Progress
from localizer.errors import LocalizerError
from localizer.io.cmu_log import count_scans, read_cmu_log


def test_a_log_that_is_a_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(LocalizerError, match="is a directory, not a log file"):
        read_cmu_log(tmp_path)


def test_a_pose_thousands_of_kilometres_out_is_a_bad_line(tmp_path: Path) -> None:
    (tmp_path / "far.log").write_text("O 1e12 0 0 0.1\n")  # centimetres: 10,000 km
    with pytest.raises(LocalizerError, match=r"far.log:1: .*pose coordinate is over"):
        list(read_cmu_log(tmp_path / "far.log"))


def test_counting_the_scans_of_a_truncated_compressed_log_is_a_clear_error(tmp_path: Path) -> None:
    data = gzip.compress(b"L 0 0 0 0 0 0 " + b"1 " * 180 + b"0.1\n" * 50)
    (tmp_path / "cut.log.gz").write_bytes(data[: len(data) // 2])
    with pytest.raises(LocalizerError, match="cut.log.gz: cannot read"):
        count_scans(tmp_path / "cut.log.gz")


def test_the_sweep_progress_keeps_the_best_figure_of_the_ok_rows(capsys) -> None:
    progress = Progress(total=3, slots=2, metric="position_rmse_m", mode="min", bar=True, quiet=False)
    rows = [{"status": "ok", "position_rmse_m": 0.08}, {"status": "failed", "position_rmse_m": 0.01},
            {"status": "ok", "position_rmse_m": 0.05}]
    for ran, row in enumerate(rows, start=1):
        progress(row, SimpleNamespace(ran=ran, failed=int(ran >= 2)))
    progress.close()
    assert progress.best == 0.05  # the failed row's figure does not count
    assert "done=2 failed=1 running=0 best position_rmse_m=0.05" in capsys.readouterr().err
    widest = Progress(total=2, slots=1, metric="median_agreement", mode="max", bar=False, quiet=True)
    for value in (0.4, 0.7, 0.6):
        widest({"status": "ok", "median_agreement": value}, SimpleNamespace(ran=1, failed=0))
    assert widest.best == 0.7


def test_the_sweep_refuses_an_out_that_is_a_file(tmp_path: Path, capsys) -> None:
    (tmp_path / "spec.yaml").write_text("map: m.yaml\nsimulate: {duration: 1}\n")
    (tmp_path / "out").write_text("a file")
    assert main(["sweep", str(tmp_path / "spec.yaml"), "--out", str(tmp_path / "out")]) == 2
    assert "--out" in capsys.readouterr().err and (tmp_path / "out").read_text() == "a file"
