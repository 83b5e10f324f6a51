"""MCL with range-bearing landmarks, alone and with the laser, against simulated ground truth.

The drive is 20 s through the MIT Stata basement with 40 landmarks at random free cells, seen
within 10 m with sigma_r = 5 cm and sigma_phi = 0.02 rad (about 5 in view at a time). A single
update with M landmarks in view pins the position to about sigma_r / sqrt(M / 2) ~ 3 cm (each
range constrains one direction); the bounds below are twice sigma_r (10 cm) and twice sigma_phi
for the heading, after the first second (10 scans) for a global start.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import rangelib

from localizer.cli import main
from localizer.core.config import FilterConfig
from localizer.core.grid_map import Map
from localizer.core.landmarks import LandmarkMap
from localizer.core.se2 import laser_poses, wrap_angle
from localizer.core.sensors import SENSOR_MODELS
from localizer.io.cmu_log import CMU_LASER, read_cmu_log
from localizer.io.landmarks import write_landmarks
from localizer.io.records import LandmarkObservation, Scan
from localizer.io.trajectory import read_tum
from localizer.replay import replay
from localizer.sim.landmarks import LandmarkSensor
from localizer.sim.simulator import Simulation, SimulationConfig, simulate

from shared_data import DATA

BASEMENT = DATA / "mit-stata" / "basement_fixed.map.yaml"
SIGMA_R, SIGMA_PHI = 0.05, 0.02
SETTLE = 10  # entries (1 s) before a global start is scored


def random_landmarks(map: Map, count: int, seed: int) -> LandmarkMap:
    """``count`` landmarks at the centres of random free cells, ids 1, 4, 7, ..."""
    rows, cols = np.nonzero(map.free)
    pick = np.random.default_rng(seed).choice(len(rows), count, replace=False)
    xy = map.cell_to_world(np.column_stack([cols[pick] + 0.5, rows[pick] + 0.5]).astype(float))
    return LandmarkMap(np.arange(count) * 3 + 1, xy)


@pytest.fixture(scope="module")
def landmarks(basement_map) -> LandmarkMap:
    return random_landmarks(basement_map, 40, seed=0)


@pytest.fixture(scope="module")
def drive(basement_map, landmarks) -> Simulation:
    config = SimulationConfig.with_noise("some", duration=20.0, landmark_sensor=LandmarkSensor(10.0, SIGMA_R, SIGMA_PHI))
    return simulate(basement_map, config, seed=1, landmarks=landmarks)


def config(**values) -> FilterConfig:
    return FilterConfig.from_dict({"seed": 2, "landmarks": {"sigma_r": SIGMA_R, "sigma_phi": SIGMA_PHI}, **values})


def errors(poses: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Position RMSE (m) and heading RMSE (rad) of estimates (S, 3) against the truth (S, 3)."""
    position = np.hypot(*(poses[:, :2] - truth[:, :2]).T)
    heading = wrap_angle(poses[:, 2] - truth[:, 2])
    return float(np.sqrt(np.mean(position**2))), float(np.sqrt(np.mean(heading**2)))


def only(sim: Simulation, kind: type) -> list:
    """The drive's records without those of ``kind``."""
    return [r for r in sim.records() if not isinstance(r, kind)]


def test_the_simulated_observations_are_the_landmarks_in_range_with_their_noise(drive, landmarks):
    truth = drive.scan_truth
    assert len(drive.landmarks) == len(truth)
    assert np.mean([len(ids) for ids, _, _ in drive.landmarks]) >= 3
    rows = {int(i): k for k, i in enumerate(landmarks.ids)}
    dr, dphi = [], []
    for pose, (ids, ranges, bearings) in zip(truth, drive.landmarks):
        d = landmarks.xy - pose[:2]
        exact = np.hypot(d[:, 0], d[:, 1])
        k = [rows[int(i)] for i in ids]
        np.testing.assert_array_equal(np.sort(k), np.flatnonzero(exact <= 10.0))  # all in range, no other
        dr += list(ranges - exact[k])
        dphi += list(wrap_angle(bearings - (np.arctan2(d[k, 1], d[k, 0]) - pose[2])))
    assert np.std(dr) == pytest.approx(SIGMA_R, rel=0.1) and abs(np.mean(dr)) < 0.01
    assert np.std(dphi) == pytest.approx(SIGMA_PHI, rel=0.1)
    kinds = [type(r).__name__ for r in drive.records()]
    assert kinds.count("LandmarkObservation") == kinds.count("Scan") == len(truth)


@pytest.mark.parametrize("correspondence", ["known", "unknown"])
def test_landmarks_alone_track_the_drive(basement_map, drive, landmarks, correspondence):
    result = replay(basement_map, only(drive, Scan), config(particles=1000, initial_particles_factor=1.0,
                    landmarks={"sigma_r": SIGMA_R, "sigma_phi": SIGMA_PHI, "correspondence": correspondence}),
                    initial_pose=drive.scan_truth[0], landmarks=landmarks)  # fmt: skip
    assert result.scans == len(drive.scan_truth) and result.landmark_updates > 20
    np.testing.assert_allclose(result.times, drive.scan_times)
    position, heading = errors(result.poses, drive.scan_truth)
    assert position < 2 * SIGMA_R
    assert heading < 2 * SIGMA_PHI
    assert result.converged


def test_landmarks_alone_localize_globally(basement_map, drive, landmarks):
    result = replay(basement_map, only(drive, Scan), config(particles=2000), landmarks=landmarks)
    # Tempering keeps half the effective sample per observation while the cloud is spread: settled
    # within 3 s (untempered: 1 s).
    assert result.converged and result.converged_scan <= 3 * SETTLE
    first = result.converged_scan
    position, heading = errors(result.poses[first:], drive.scan_truth[first:])
    assert position < 2 * SIGMA_R
    assert heading < 2 * SIGMA_PHI


def test_landmarks_and_laser_together_beat_the_laser_alone(basement_map, drive, landmarks):
    laser = replay(basement_map, only(drive, LandmarkObservation), config(particles=2000))
    both = replay(basement_map, list(drive.records()), config(particles=2000), landmarks=landmarks)
    assert both.scans == laser.scans == len(drive.scan_truth)  # one entry per scan
    assert both.landmark_updates > 20 and laser.landmark_updates == 0
    assert both.converged and both.converged_scan <= laser.converged_scan
    with_landmarks, _ = errors(both.poses[SETTLE:], drive.scan_truth[SETTLE:])
    laser_alone, _ = errors(laser.poses[SETTLE:], drive.scan_truth[SETTLE:])
    assert with_landmarks < 2 * SIGMA_R
    assert with_landmarks <= laser_alone


def test_landmarks_break_the_symmetry_the_laser_cannot():
    # An empty rectangular room looks the same to the laser from a pose and its half-turn about the centre.
    occupied = np.zeros((100, 160), dtype=bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    map = Map.from_occupancy(occupied, 0.05, (0.0, 0.0, 0.0))
    truth = np.array([2.0, 1.5, 0.4])
    mirrored = np.array([8.0 - 2.0, 5.0 - 1.5, 0.4 - np.pi])
    # A wide hit model (1 m on 0.2 m cells): a sharp one would settle between the two candidates
    # on the first scan, by which initial particle fell nearest (e^30 apart), before any landmark.
    cfg = config(particles=2000, initial_particles_factor=20.0, update={"min_d": 0.0, "min_a": 0.0},
                 beam={"sigma_hit": 1.0, "squash": 0.1, "metres_per_cell": 0.2, "table_width": 410})
    scan_model = SENSOR_MODELS["beam"].build(map, cfg.beam, max_range=CMU_LASER.max_range, ray_casting=cfg.ray_casting)
    ranges = rangelib.Bresenham(map.grid, CMU_LASER.max_range).calc_range_repeat_angles(
        laser_poses(truth, CMU_LASER.offset)[None, :], CMU_LASER.angles())[0].astype(float)
    log_w = scan_model.log_weights(np.array([truth, mirrored]), ranges.astype(np.float32), CMU_LASER.angles(), np.array(CMU_LASER.offset))
    off = scan_model.log_weights(np.array([truth + [0.3, 0.0, 0.0]]), ranges.astype(np.float32), CMU_LASER.angles(), np.array(CMU_LASER.offset))
    # The laser alone cannot tell them apart: far less than between poses 30 cm apart (the caster's angle bins).
    assert abs(log_w[0] - log_w[1]) < 0.2 * (log_w[0] - off[0])
    # One landmark in a corner tells them apart.
    lm = LandmarkMap(np.array([0]), np.array([[1.0, 1.0]]))
    d = lm.xy[0] - truth[:2]
    obs = LandmarkObservation(0.0, np.zeros(3), lm.ids, np.array([np.hypot(*d)]), np.array([np.arctan2(d[1], d[0]) - truth[2]]))
    records = [CMU_LASER.scan(0.0, ranges, np.zeros(3)), obs] * 3
    result = replay(map, records, cfg, landmarks=lm)  # global: both poses are candidates
    assert np.hypot(*(result.estimate.pose[:2] - truth[:2])) < 0.3


def test_simulate_and_run_with_landmark_files_end_to_end(basement_map, landmarks, tmp_path, capsys):
    write_landmarks(tmp_path / "lm.yaml", landmarks)
    sim = tmp_path / "sim"
    assert main(["simulate", "--map", str(BASEMENT), "--out", str(sim), "--duration", "8", "--seed", "3",
                 "--landmarks", str(tmp_path / "lm.yaml"), "--landmark-range", "10", "--landmark-sigma-r", "0.05",
                 "--landmark-sigma-phi", "0.02"]) == 0  # fmt: skip
    assert "landmark observations" in capsys.readouterr().out
    records = list(read_cmu_log(sim / "log.log"))
    observations = [r for r in records if isinstance(r, LandmarkObservation)]
    assert len(observations) == sum(isinstance(r, Scan) for r in records) == 80
    assert max(r.ranges.max() for r in observations if len(r.ranges)) <= 10.0 + 0.3
    assert (sim / "landmarks.yaml").is_file()
    out = tmp_path / "out"
    # Sigmas twice the simulated noise: a margin against particle depletion after a global start with one landmark in view;
    # and a wide laser model (1 m on 0.2 m cells): with the sharp default, 2000 particles settle on the first scans
    # before the landmarks have been seen from more than a place or two.
    (tmp_path / "c.yaml").write_text(f"landmarks: {{sigma_r: {2 * SIGMA_R}, sigma_phi: {2.5 * SIGMA_PHI}}}\n"
                                     "beam: {sigma_hit: 1.0, squash: 0.1, metres_per_cell: 0.2, table_width: 410}\n")
    assert main(["run", "--map", str(BASEMENT), "--log", str(sim / "log.log"), "--landmarks", str(sim / "landmarks.yaml"),
                 "--config", str(tmp_path / "c.yaml"), "--particles", "2000", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert summary["landmark_observations"] == 80 and summary["landmark_updates"] > 5
    assert summary["parameters"]["landmarks"]["sigma_r"] == 2 * SIGMA_R
    times, estimates = read_tum(out / "trajectory.tum")
    _, truth = read_tum(sim / "ground_truth.tum")
    # 8 m of driving, updates every 0.3 m: a global start is scored on the second half.
    position, _ = errors(estimates[40:], truth[40:])
    assert position < 2 * SIGMA_R
    # A log of landmarks alone (no L line): one estimate per LM line, a plot without a scan.
    lines = (sim / "log.log").read_text().splitlines()
    (tmp_path / "lm.log").write_text("\n".join(line for line in lines if not line.startswith("L ")) + "\n")
    # From landmarks alone a global start is a random outcome (one landmark in view at times): the
    # median of three filter seeds is scored.
    scores = []
    for seed in range(3):
        assert main(["run", "--map", str(BASEMENT), "--log", str(tmp_path / "lm.log"), "--landmarks", str(sim / "landmarks.yaml"),
                     "--config", str(tmp_path / "c.yaml"), "--particles", "2000", "--out", str(tmp_path / "o2"), "--quiet",
                     "--seed", str(seed)]) == 0  # fmt: skip
        times2, estimates2 = read_tum(tmp_path / "o2" / "trajectory.tum")
        np.testing.assert_allclose(times2, times, atol=1e-6)
        scores.append(errors(estimates2[40:], truth[40:])[0])
    assert np.median(scores) < 2 * SIGMA_R
    assert (tmp_path / "o2" / "trajectory.png").is_file()
    # Without --landmarks the LM lines are counted and skipped.
    assert main(["run", "--map", str(BASEMENT), "--log", str(sim / "log.log"), "--particles", "500", "--out",
                 str(tmp_path / "o3"), "--quiet"]) == 0  # fmt: skip
    skipped = json.loads((tmp_path / "o3" / "summary.json").read_text())
    assert skipped["landmark_observations"] == 80 and skipped["landmark_updates"] == 0


def test_run_with_a_bad_landmark_file_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "lm.yaml").write_text("- {id: 1, x: 0, y: 0}\n- {id: 1, x: 1, y: 1}\n")
    (tmp_path / "log.log").write_text("O 0 0 0 0.0\n")
    assert main(["run", "--map", str(BASEMENT), "--log", str(tmp_path / "log.log"), "--landmarks", str(tmp_path / "lm.yaml"),
                 "--out", str(tmp_path / "out")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "lm.yaml" in err and "duplicate id 1" in err and "Traceback" not in err
    assert main(["simulate", "--map", str(BASEMENT), "--out", str(tmp_path / "s"), "--duration", "1",
                 "--landmarks", str(tmp_path / "lm.yaml")]) == 2  # fmt: skip
    assert "duplicate id 1" in capsys.readouterr().err


def test_landmarks_go_to_cmu_logs_only(landmarks, tmp_path, capsys):
    write_landmarks(tmp_path / "lm.yaml", landmarks)
    assert main(["simulate", "--map", str(BASEMENT), "--out", str(tmp_path / "s"), "--duration", "1", "--format", "ros1",
                 "--landmarks", str(tmp_path / "lm.yaml")]) == 2  # fmt: skip
    assert "CMU logs only" in capsys.readouterr().err
