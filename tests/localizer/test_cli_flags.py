"""Every flag of `localizer simulate`, `eval`, `demo` and `run` that no other test sets, each with a
check of its effect, on the small synthetic room (seconds per command)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from drives import room_map
from test_run_command import _run, world  # noqa: F401  (the room, its map file and its drive)

from localizer.cli import main
from localizer.core.se2 import compose
from localizer.io.cmu_log import CMU_LASER, read_cmu_log
from localizer.io.map_writer import save_map
from localizer.io.records import Odometry, Scan
from localizer.io.ros_bag import BagReader
from localizer.io.trajectory import read_tum, write_tum
from rangelib.reference import reference_ranges


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return save_map(room_map(), tmp_path_factory.mktemp("room") / "room.yaml")


def simulate(room: Path, out: Path, *flags: str) -> tuple[list[Odometry], list[Scan], np.ndarray, np.ndarray]:
    """Run `localizer simulate` on the room; its odometry, scans, and ground truth (times, poses)."""
    assert main(["simulate", "--map", str(room), "--out", str(out), "--seed", "4", *flags]) == 0
    records = list(read_cmu_log(out / "log.log"))
    times, truth = read_tum(out / "ground_truth.tum")
    return ([r for r in records if isinstance(r, Odometry)], [r for r in records if isinstance(r, Scan)], times, truth)


def test_simulate_rates_set_the_record_counts(room: Path, tmp_path: Path) -> None:
    odometry, scans, times, _ = simulate(room, tmp_path, "--duration", "4", "--odometry-rate", "15", "--scan-rate", "4")
    assert len(odometry) == 60 and len(scans) == 16  # 4 s at 15 Hz and 4 Hz
    np.testing.assert_allclose(np.diff(times), 0.25, atol=1e-6)


def top_speed(times: np.ndarray, truth: np.ndarray) -> float:
    return float(np.max(np.hypot(*np.diff(truth[:, :2], axis=0).T) / np.diff(times)))


def test_simulate_speed_caps_the_drive(room: Path, tmp_path: Path) -> None:
    _, _, times, truth = simulate(room, tmp_path / "slow", "--duration", "6", "--speed", "0.3")
    slow = top_speed(times, truth)
    _, _, times, truth = simulate(room, tmp_path / "fast", "--duration", "6", "--speed", "1.0")
    assert slow <= 0.3 * 1.01 < top_speed(times, truth)  # the slow drive never exceeds its top speed


def test_simulate_kidnap_teleports_once_at_its_time(room: Path, tmp_path: Path) -> None:
    _, _, times, truth = simulate(room, tmp_path, "--duration", "5", "--kidnap-at", "2.5", "--noise", "none")
    steps = np.hypot(*np.diff(truth[:, :2], axis=0).T)
    jumps = np.flatnonzero(steps > 0.5)  # a 10 Hz scan step at 1 m/s is 0.1 m
    assert len(jumps) == 1 and times[jumps[0]] < 2.5 <= times[jumps[0] + 1]


def exact_ranges(room: Path, scans: list[Scan], truth: np.ndarray) -> np.ndarray:
    """(S, K) exact ranges of the scans from their true poses, by the numpy reference caster."""
    from localizer.io.maps import load_map

    laser = compose(truth, np.asarray(CMU_LASER.offset, float))
    angles = CMU_LASER.angles()
    rays = np.repeat(laser, len(angles), axis=0)
    rays[:, 2] += np.tile(angles, len(laser))
    return reference_ranges(load_map(room).grid, CMU_LASER.max_range, rays).reshape(len(scans), -1)


def test_simulate_noise_overrides_shape_the_readings(room: Path, tmp_path: Path) -> None:
    # "more" noise, every part of it turned off by the flags: the exact ray cast.
    quiet = ("--range-sigma", "0", "--short-rate", "0", "--max-rate", "0", "--random-rate", "0")
    _, scans, _, truth = simulate(room, tmp_path / "exact", "--duration", "2", "--noise", "more", *quiet)
    exact = exact_ranges(room, scans, truth)
    np.testing.assert_allclose([s.ranges for s in scans], exact, rtol=0, atol=1e-4)
    # Only short readings: every one below the exact range.
    short = ("--range-sigma", "0", "--short-rate", "1", "--max-rate", "0", "--random-rate", "0")
    _, scans, _, truth = simulate(room, tmp_path / "short", "--duration", "2", "--noise", "more", *short)
    ranges = np.array([s.ranges for s in scans])
    assert np.all(ranges <= exact_ranges(room, scans, truth) + 1e-4) and np.mean(ranges) < 0.5 * np.mean(exact)
    # Only random readings: uniform over [0, range max], whatever the room.
    rand = ("--range-sigma", "0", "--short-rate", "0", "--max-rate", "0", "--random-rate", "1")
    _, scans, _, _ = simulate(room, tmp_path / "random", "--duration", "2", "--noise", "more", *rand)
    ranges = np.array([s.ranges for s in scans]).ravel()
    assert np.mean(ranges) == pytest.approx(CMU_LASER.max_range / 2, rel=0.05)
    # A range sigma alone: readings spread around the exact ones by that much.
    sigma = ("--range-sigma", "0.05", "--short-rate", "0", "--max-rate", "0", "--random-rate", "0")
    _, scans, _, truth = simulate(room, tmp_path / "sigma", "--duration", "2", "--noise", "more", *sigma)
    residual = np.array([s.ranges for s in scans]) - exact_ranges(room, scans, truth)
    assert np.std(residual) == pytest.approx(0.05, rel=0.1)


def test_simulate_format_ros2_writes_a_bag_of_the_same_drive(room: Path, tmp_path: Path) -> None:
    assert main(["simulate", "--map", str(room), "--out", str(tmp_path), "--duration", "2", "--format", "ros2"]) == 0
    bags = [p for p in tmp_path.iterdir() if p.is_dir()]
    assert len(bags) == 1 and (bags[0] / "metadata.yaml").is_file()
    with BagReader(bags[0]) as reader:
        scans = [r for r in reader if isinstance(r, Scan)]
    times, _ = read_tum(tmp_path / "ground_truth.tum")
    assert len(scans) == len(times) == 20


@pytest.fixture()
def tracks(tmp_path: Path) -> tuple[Path, np.ndarray, np.ndarray]:
    """A straight 5 m ground truth at 1 m/s, 10 Hz."""
    times = np.arange(50) * 0.1
    truth = np.column_stack([times * 1.0, np.zeros(50), np.zeros(50)])
    write_tum(tmp_path / "gt.tum", times, truth)
    return tmp_path, times, truth


def evaluate_cli(folder: Path, *flags: str) -> tuple[int, dict | None]:
    out = folder / "eval"
    code = main(["eval", "--gt", str(folder / "gt.tum"), "--est", str(folder / "est.tum"), "--out", str(out), *flags])
    path = out / "eval.json"
    return code, (json.loads(path.read_text()) if code == 0 else None)


def test_eval_tolerance_sets_which_stamps_match(tracks, capsys) -> None:
    folder, times, truth = tracks
    write_tum(folder / "est.tum", times + 0.02, truth)  # stamped 20 ms late
    code, _ = evaluate_cli(folder)  # the default tolerance (evo's 10 ms) matches none
    assert code == 2 and "within 0.01 s" in capsys.readouterr().err
    code, metrics = evaluate_cli(folder, "--tolerance", "0.03")
    assert code == 0 and metrics["matched"] == 50 and metrics["unmatched_estimates"] == 0


def test_eval_threshold_sets_when_the_estimate_converged(tracks) -> None:
    folder, times, truth = tracks
    write_tum(folder / "est.tum", times, truth + [0.0, 0.3, 0.0])  # 30 cm off the whole way
    _, metrics = evaluate_cli(folder)  # default 0.25 m: never within
    assert not metrics["convergence"]["converged"]
    _, metrics = evaluate_cli(folder, "--threshold", "0.4")
    assert metrics["convergence"]["converged"] and metrics["convergence"]["time_s"] == 0.0
    assert metrics["convergence"]["threshold_m"] == 0.4


def test_eval_rpe_distance_sets_the_path_length_of_the_relative_error(tracks) -> None:
    folder, times, truth = tracks
    # The estimate runs 10% long: over d metres of true path the relative error is 0.1 d.
    write_tum(folder / "est.tum", times, truth * [1.1, 1.0, 1.0])
    for distance in (1.0, 2.0):
        _, metrics = evaluate_cli(folder, "--rpe-distance", str(distance))
        rpe = metrics["rpe"]
        assert rpe["distance_m"] == distance
        assert rpe["translation_m"]["median"] == pytest.approx(0.1 * distance, rel=0.02)


def test_demo_flags_reach_the_run(room: Path, tmp_path: Path, capsys) -> None:
    code = main(["demo", "--out", str(tmp_path), "--map", str(room), "--seed", "3", "--method", "rm", "--threads", "1",
                 "--particles", "1500"])
    report = (tmp_path / "report.txt").read_text()
    assert report.startswith(f"map: {room}, 12 x 8 m at 5 cm")  # the given map, not a generated floor
    summary = json.loads((tmp_path / "summary.json").read_text())
    parameters = summary["parameters"]
    assert parameters["seed"] == 3 and parameters["particles"] == 1500
    assert parameters["ray_casting"] == {**parameters["ray_casting"], "method": "rm", "threads": 1}
    simulation = json.loads((tmp_path / "simulation.json").read_text())
    assert code == (0 if "converged after" in report else 1) and simulation["duration"] > 0
    # The seed is the drive's too: another seed drives elsewhere.
    _, first = read_tum(tmp_path / "ground_truth.tum")
    assert main(["demo", "--out", str(tmp_path / "other"), "--map", str(room), "--seed", "4", "--threads", "1",
                 "--particles", "1500"]) in (0, 1)
    _, second = read_tum(tmp_path / "other" / "ground_truth.tum")
    assert not np.allclose(first[: len(second)][:20], second[:20])
    capsys.readouterr()


def test_run_reports_without_quiet_and_with_a_valid_method(world, capsys) -> None:  # noqa: F811
    out = world["dir"] / "out"
    assert main(["run", "--map", str(world["map"]), "--log", str(world["log"]), "--out", str(out), "--particles", "2000",
                 "--threads", "1", "--method", "CDDT", "--initial-pose", "1.5", "3.0", "0.1"]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "cddt" and summary["parameters"]["ray_casting"]["method"] == "cddt"
    assert printed.startswith(f"{summary['scans']} scans in ") and "final pose x=" in printed
    x, y = (float(printed.split(f"{axis}=")[1].split()[0]) for axis in ("x", "y"))
    assert [x, y] == pytest.approx(summary["final_estimate"]["pose"][:2], abs=0.006)  # printed to the cm
    assert "trajectory.tum" in printed and "summary.json" in printed  # the listing of what it wrote


def test_run_warns_when_the_estimate_never_converged(world, capsys) -> None:  # noqa: F811
    # A convergence test no cloud can pass (a spread under a micrometre).
    (world["dir"] / "strict.yaml").write_text("convergence:\n  position_std: 1.0e-6\n")
    assert _run(world, "--config", str(world["dir"] / "strict.yaml"), "--initial-pose", "1.5", "3.0", "0.1") == 0
    assert "warning: the estimate did not converge" in capsys.readouterr().err
    summary = json.loads((world["dir"] / "out" / "summary.json").read_text())
    assert summary["converged_scan"] is None


def test_run_out_naming_a_file_is_refused_before_anything_runs(world, capsys) -> None:  # noqa: F811
    (world["dir"] / "file").write_text("not a folder")
    code = main(["run", "--map", str(world["map"]), "--log", str(world["log"]), "--out", str(world["dir"] / "file"),
                 "--quiet"])
    assert code == 2 and "exists and is not a directory" in capsys.readouterr().err
    assert (world["dir"] / "file").read_text() == "not a folder"


@pytest.mark.parametrize(
    "text, message",
    [
        ("particles: many\n", "particles: bad value 'many'"),
        ("beam:\n  sigma_hit: [1, 2]\n", "sigma_hit"),
        ("scan:\n  drop_max_range: 1\n", "drop_max_range"),
        ("- particles\n", "a configuration is a mapping"),
        ("particles: [1\n", r"strict.yaml:\d+: not valid YAML"),
        ("convergence: 3\n", "convergence"),
        ("flying: yes\n", "flying"),
    ],
)
def test_a_config_file_with_wrong_types_is_refused_naming_the_key(world, capsys, text: str, message: str) -> None:  # noqa: F811
    (world["dir"] / "strict.yaml").write_text(text)
    assert _run(world, "--config", str(world["dir"] / "strict.yaml")) == 2
    err = capsys.readouterr().err
    assert "strict.yaml" in err and re.search(message, err), err
    assert not (world["dir"] / "out" / "summary.json").exists()  # refused before the run


def test_a_missing_or_undecodable_config_file_is_refused(world, capsys) -> None:  # noqa: F811
    assert _run(world, "--config", str(world["dir"] / "absent.yaml")) == 2
    assert "absent.yaml: no such configuration file" in capsys.readouterr().err
    (world["dir"] / "latin1.yaml").write_bytes("particles: 5  # caf\xe9\n".encode("latin-1"))
    assert _run(world, "--config", str(world["dir"] / "latin1.yaml")) == 2
    assert "latin1.yaml:1: not UTF-8 text" in capsys.readouterr().err
    (world["dir"] / "empty.yaml").write_text("")  # an empty file: every default
    assert _run(world, "--config", str(world["dir"] / "empty.yaml"), "--initial-pose", "1.5", "3.0", "0.1") == 0


def test_run_on_a_terminal_shows_a_progress_bar_to_the_last_scan(world, capsys, monkeypatch) -> None:  # noqa: F811
    import sys

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    out = world["dir"] / "out"
    assert main(["run", "--map", str(world["map"]), "--log", str(world["log"]), "--out", str(out), "--particles", "1000",
                 "--threads", "1", "--initial-pose", "1.5", "3.0", "0.1"]) == 0
    err = capsys.readouterr().err
    assert "localizing" in err and "40/40" in err  # every scan of the 40-scan drive counted


def test_run_warns_of_an_initial_pose_on_an_occupied_cell(world, capsys) -> None:  # noqa: F811
    # (-0.975, -0.975) is in the room's bottom-left wall cell.
    assert _run(world, "--initial-pose", "-0.975", "-0.975", "0.0") == 0
    assert "warning: --initial-pose -0.975 -0.975 is on an occupied or unknown cell" in capsys.readouterr().err
