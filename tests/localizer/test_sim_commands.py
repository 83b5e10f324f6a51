"""`localizer simulate`, `eval` and `demo` end to end through localizer.cli.main."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from localizer.cli import main
from localizer.io.cmu_log import CMU_LASER, read_cmu_log
from localizer.io.records import Scan
from localizer.io.trajectory import read_tum, write_tum

from shared_data import DATA

BASEMENT = DATA / "mit-stata" / "basement_fixed.map.yaml"


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim")
    code = main(["simulate", "--map", str(BASEMENT), "--out", str(out), "--duration", "8", "--noise", "some", "--seed", "3"])
    assert code == 0
    return out


def test_simulate_writes_a_cmu_log_and_ground_truth(simulated, capsys):
    scans = [r for r in read_cmu_log(simulated / "log.log") if isinstance(r, Scan)]
    assert len(scans) == 80 and all(len(s.ranges) == 180 for s in scans)
    times, truth = read_tum(simulated / "ground_truth.tum")
    np.testing.assert_allclose(times, [s.stamp for s in scans], atol=1e-6)
    config = json.loads((simulated / "simulation.json").read_text())
    assert config["laser"]["beams"] == 180 and config["duration"] == 8


def test_simulate_other_laser_layout_and_noise_override(tmp_path):
    code = main(["simulate", "--map", str(BASEMENT), "--out", str(tmp_path), "--duration", "2", "--noise", "none",
                 "--beams", "61", "--fov", "4.7", "--max-rate", "0.5", "--seed", "1"])
    assert code == 0
    laser = dataclasses.replace(CMU_LASER, beams=61, fov=4.7)
    scans = [r for r in read_cmu_log(tmp_path / "log.log", laser=laser) if isinstance(r, Scan)]
    ranges = np.array([s.ranges for s in scans])
    assert ranges.shape == (20, 61)
    assert 0.4 < np.mean(ranges >= 81.83 - 1e-6) < 0.6  # the overridden dropout rate


def test_simulate_bad_input_is_a_clear_error(tmp_path, capsys):
    assert main(["simulate", "--map", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "error" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["simulate", "--map", "m.yaml", "--out", "o", "--noise", "loud"])


def test_eval_of_the_truth_against_itself_and_a_shifted_copy(simulated, tmp_path, capsys):
    times, truth = read_tum(simulated / "ground_truth.tum")
    write_tum(tmp_path / "est.tum", times, truth + [0.03, 0.04, np.deg2rad(1.0)])
    out = tmp_path / "eval"
    assert main(["eval", "--gt", str(simulated / "ground_truth.tum"), "--est", str(tmp_path / "est.tum"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "position error: rmse 0.050 m" in printed
    metrics = json.loads((out / "eval.json").read_text())
    assert metrics["ate_position_m"]["rmse"] == pytest.approx(0.05, abs=1e-5)
    assert metrics["ate_heading_deg"]["max"] == pytest.approx(1.0, abs=1e-4)
    assert metrics["convergence"]["time_s"] == 0.0
    # The error plot is drawn: coloured curves (not only the black, grey and white of empty axes).
    from PIL import Image

    picture = np.asarray(Image.open(out / "errors.png").convert("RGB")).astype(int)
    assert (picture.max(axis=2) - picture.min(axis=2) > 80).sum() > 200


def test_eval_malformed_trajectory_exits_2(tmp_path, capsys):
    (tmp_path / "gt.tum").write_text("0 0 0 0 0 0 0 1\n")
    (tmp_path / "est.tum").write_text("0 0 0 0\n")
    assert main(["eval", "--gt", str(tmp_path / "gt.tum"), "--est", str(tmp_path / "est.tum")]) == 2
    assert "est.tum:1" in capsys.readouterr().err


def test_run_replays_a_simulated_log_unchanged(simulated, tmp_path):
    """`localizer run` takes the simulator's log as it is and tracks the truth."""
    times, truth = read_tum(simulated / "ground_truth.tum")
    start = [str(v) for v in truth[0] + [0.1, -0.1, 0.05]]
    code = main(["run", "--map", str(BASEMENT), "--log", str(simulated / "log.log"), "--out", str(tmp_path),
                 "--particles", "1000", "--quiet", "--initial-pose", *start])
    assert code == 0
    est_t, est = read_tum(tmp_path / "trajectory.tum")
    np.testing.assert_allclose(est_t, times, atol=1e-6)
    # Tracked throughout (the run defaults' 0.3 m gates dead-reckon between updates: ~10 cm).
    assert np.hypot(*(est[10:, :2] - truth[10:, :2]).T).max() < 0.3


@pytest.mark.slow
def test_demo_localizes_and_writes_its_outputs(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "converged after" in printed
    metrics = json.loads((tmp_path / "eval.json").read_text())
    assert metrics["convergence"]["converged"]
    assert metrics["after_convergence"]["ate_position_m"]["rmse"] < 0.1
    for name in ("trajectory.png", "errors.png", "trajectory.tum", "log.log", "ground_truth.tum"):
        assert (tmp_path / name).exists()


def test_demo_exits_1_when_the_filter_does_not_localize(tmp_path, capsys):
    # One particle dropped uniformly on a 1,400 m2 floor cannot find the robot.
    assert main(["demo", "--out", str(tmp_path), "--particles", "1"]) == 1
    assert "FAILED" in capsys.readouterr().out
    assert not json.loads((tmp_path / "eval.json").read_text())["convergence"]["converged"]
