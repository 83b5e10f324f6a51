"""`localizer run --out` never mixes two runs' files: stale outputs go once the inputs are read,
files appear complete or not at all, and an interrupted run (SIGINT, SIGTERM) writes its own
summary marked interrupted; a killed one leaves no summary beside its partial trajectory."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from shared_data import DATA

from localizer.cli import main
from localizer.io.trajectory import read_tum
from localizer.outputs import OutputDir, atomic_path

WEAN = DATA / "cmu-wean"


def test_clear_removes_only_the_named_outputs(tmp_path: Path) -> None:
    for name in ("summary.json", "trajectory.png", "notes.txt", "trajectory.partial.tum"):
        (tmp_path / name).write_text("old")
    (tmp_path / "result").mkdir()
    (tmp_path / "result" / "metadata.yaml").write_text("x")
    (tmp_path / "mine").mkdir()
    out = OutputDir(tmp_path, ("summary.json", "trajectory.png", "result/", "mine/"))
    assert sorted(out.clear()) == ["result/", "summary.json", "trajectory.partial.tum", "trajectory.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "notes.txt"]


def test_atomic_path_keeps_the_old_file_when_writing_fails(tmp_path: Path) -> None:
    target = tmp_path / "summary.json"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as temporary:
            temporary.write_text("half")
            raise RuntimeError
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def _args(out: Path) -> list[str]:
    return ["run", "--map", str(WEAN / "wean.dat.gz"), "--log", str(WEAN / "robotdata1.log.gz"), "--out", str(out),
            "--threads", "1"]


def test_a_bad_input_leaves_the_earlier_outputs(tmp_path: Path) -> None:
    (tmp_path / "summary.json").write_text("earlier run")
    args = _args(tmp_path)
    args[args.index("--log") + 1] = str(tmp_path / "missing.log")
    assert main(args) == 2
    assert (tmp_path / "summary.json").read_text() == "earlier run"


def _start(out: Path) -> subprocess.Popen:
    """Start a run of robotdata1 into ``out`` and wait until it has written a few estimates."""
    process = subprocess.Popen([sys.executable, "-m", "localizer", *_args(out)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    partial = out / "trajectory.partial.tum"
    while process.poll() is None:
        if partial.is_file() and partial.read_text().count("\n") >= 20:
            return process
        try:
            process.wait(timeout=0.05)
        except subprocess.TimeoutExpired:
            pass
    raise AssertionError(f"the run ended before it was interrupted: {process.stderr.read() if process.stderr else ''}")


def _stale(out: Path) -> None:
    out.mkdir()
    for name in ("summary.json", "trajectory.png", "trajectory.tum"):
        (out / name).write_text("from an earlier run")


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_writes_its_own_outputs_marked_interrupted(tmp_path: Path, signum: int) -> None:
    out = tmp_path / "out"
    _stale(out)
    process = _start(out)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=300)
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and 20 <= summary["scans"] < 713
    times, _ = read_tum(out / "trajectory.tum")
    assert len(times) == summary["scans"]
    assert (out / "trajectory.png").read_bytes()[:4] == b"\x89PNG"
    assert not list(out.glob("*.partial.*"))


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_a_killed_run_leaves_no_earlier_outputs_beside_its_partial_trajectory(tmp_path: Path) -> None:
    out = tmp_path / "out"
    _stale(out)
    process = _start(out)
    process.kill()
    process.communicate(timeout=60)
    assert sorted(p.name for p in out.iterdir()) == ["trajectory.partial.tum"]
