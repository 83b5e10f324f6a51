"""`localizer calibrate` on `localizer simulate` logs with known noise: the fit recovers the simulator's noise."""

from __future__ import annotations

import json

import numpy as np
import pytest
import rangelib

from localizer.cli import main
from localizer.core.se2 import laser_poses
from localizer.io.map_writer import save_map
from localizer.io.maps import load_map
from localizer.io.trajectory import read_tum, write_tum
from localizer.run_config import load_config
from localizer.sim.demo_map import FloorPlan, build_demo_map

from shared_data import DATA

BASEMENT = DATA / "mit-stata" / "basement_fixed.map.yaml"

# Two noise settings (sigma m, short, max, random rates) on two maps and lasers.
ROOMS = {"sigma": 0.05, "short": 0.05, "max": 0.02, "random": 0.04, "beams": 180, "fov": np.pi, "range_max": 12.0}
HALLS = {"sigma": 0.12, "short": 0.10, "max": 0.04, "random": 0.07, "beams": 90, "fov": 4.7, "range_max": 30.0}


def simulate(tmp_path, map_path, noise, duration, seed):
    out = tmp_path / "sim"
    code = main(["simulate", "--map", str(map_path), "--out", str(out), "--duration", str(duration), "--seed", str(seed),
                 "--range-sigma", str(noise["sigma"]), "--short-rate", str(noise["short"]), "--max-rate", str(noise["max"]),
                 "--random-rate", str(noise["random"]), "--beams", str(noise["beams"]), "--fov", str(noise["fov"]),
                 "--range-max", str(noise["range_max"])])  # fmt: skip
    assert code == 0
    config = tmp_path / "laser.yaml"  # a CMU log does not say which laser took it
    config.write_text(f"laser:\n  beams: {noise['beams']}\n  fov: {noise['fov']}\n  max_range: {noise['range_max']}\n")
    return out, config


def true_mixture(map_path, sim, noise, scans=None):
    """The share of hit / short / max / random readings the simulator made (its rules in sim.noise):
    a beam that hits something (a share f of the beams, counted by casting the simulator's rays) is
    short, a dropout or random at the given rates, else a hit; one that hits nothing reads max range
    unless it is random."""
    times, truth = read_tum(sim / "ground_truth.tum")
    truth = truth if scans is None else truth[scans]
    angles = -noise["fov"] / 2 + noise["fov"] / noise["beams"] * np.arange(noise["beams"])
    caster = rangelib.Bresenham(load_map(map_path).grid, noise["range_max"])
    exact = caster.calc_range_repeat_angles(laser_poses(truth, (0.25, 0.0, 0.0)), angles)
    f = float(np.mean(exact < noise["range_max"]))
    s, m, r = noise["short"], noise["max"], noise["random"]
    return {"z_hit": (1 - s - m - r) * f, "z_short": s * f, "z_max": m * f + (1 - r) * (1 - f), "z_rand": r}


@pytest.fixture(scope="module")
def rooms(tmp_path_factory):
    """A procedural floor made here (not a shared map), 20 s of driving at the ROOMS noise."""
    tmp = tmp_path_factory.mktemp("rooms")
    map_path = save_map(build_demo_map(5, FloorPlan(width=30.0, height=20.0)), tmp / "floor.yaml")
    sim, config = simulate(tmp, map_path, ROOMS, 20, seed=2)
    return map_path, sim, config


def calibrate(map_path, sim, config, out, *extra):
    code = main(["calibrate", "--map", str(map_path), "--log", str(sim / "log.log"), "--config", str(config),
                 "--out", str(out), *extra])  # fmt: skip
    assert code == 0
    return json.loads((out / "calibration.json").read_text())


@pytest.mark.parametrize("setting", ["rooms", "halls"])
def test_calibrate_recovers_the_simulated_beam_noise(setting, rooms, tmp_path):
    if setting == "rooms":
        map_path, sim, config = rooms
        noise = ROOMS
    else:
        map_path, noise = BASEMENT, HALLS
        sim, config = simulate(tmp_path, map_path, noise, 10, seed=4)
    out = tmp_path / "cal"
    report = calibrate(map_path, sim, config, out, "--poses", str(sim / "ground_truth.tum"))
    fitted, truth = report["fitted"], true_mixture(map_path, sim, noise, report["scan_indices"])
    assert fitted["short_model"] == "linear"  # the configured model, the simulator's too
    assert fitted["sigma_hit"] == pytest.approx(noise["sigma"], rel=0.10)
    for name, value in truth.items():
        assert fitted[name] == pytest.approx(value, abs=0.03), name
    assert report["converged"] and report["scans_used"] == report["scans"]

    # The configuration file holds them in metres, the table's rounding (c^2 / 12 for the reading and
    # for the cast range) added to the hit width, and `run` takes it.
    beam = load_config(out / "calibrated.yaml").filter.beam
    assert beam.sigma_hit**2 == pytest.approx(fitted["sigma_hit"] ** 2 + beam.metres_per_cell**2 / 6)
    assert (beam.alpha_hit, beam.alpha_short, beam.alpha_max, beam.alpha_rand) == pytest.approx(
        (fitted["z_hit"], fitted["z_short"], fitted["z_max"], fitted["z_rand"]))
    assert round(noise["range_max"] / beam.metres_per_cell) == beam.table_width - 1  # max readings land in z_max
    assert (out / "residuals.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def check_recovered(report, map_path, sim, noise):
    fitted, truth = report["fitted"], true_mixture(map_path, sim, noise, report["scan_indices"])
    assert fitted["sigma_hit"] == pytest.approx(noise["sigma"], rel=0.10)
    for name, value in truth.items():
        assert fitted[name] == pytest.approx(value, abs=0.03), name


def test_calibrate_starts_from_a_profile(rooms, tmp_path):
    """--profile cmu-wean under the file: the fit keeps the profile's 0.2 m table (the rooms map has 5 cm cells)."""
    map_path, sim, config = rooms
    calibrate(map_path, sim, config, tmp_path / "cal", "--poses", str(sim / "ground_truth.tum"), "--profile", "cmu-wean")
    beam = load_config(tmp_path / "cal" / "calibrated.yaml").filter.beam
    assert beam.metres_per_cell == 0.2 and beam.squash == 0.1  # the profile's, not the map's 5 cm and 1/2.2


def test_calibrate_the_exponential_short_model(rooms, tmp_path):
    map_path, sim, config = rooms
    exponential = tmp_path / "exponential.yaml"
    exponential.write_text(config.read_text() + "beam:\n  short_model: exponential\n  metres_per_cell: 0.1\n  table_width: 300\n")
    out = tmp_path / "cal"
    report = calibrate(map_path, sim, exponential, out, "--poses", str(sim / "ground_truth.tum"))
    fitted = report["fitted"]
    assert fitted["short_model"] == "exponential" and fitted["lambda_short"] > 0
    # The simulator's short readings are linear on [0, z*]: the exponential model takes them as well.
    check_recovered(report, map_path, sim, ROOMS)
    beam = load_config(out / "calibrated.yaml").filter.beam
    assert beam.short_model == "exponential" and beam.metres_per_cell == 0.1 and beam.table_width == 121
    assert beam.lambda_short == pytest.approx(fitted["lambda_short"])  # per metre
    assert beam.sigma_hit**2 == pytest.approx(fitted["sigma_hit"] ** 2 + 0.1**2 / 6)


def test_calibrate_at_the_poses_of_a_localized_run(rooms, tmp_path):
    map_path, sim, config = rooms
    _, truth = read_tum(sim / "ground_truth.tum")
    track = ["--particles", "200", "--initial-pose", *map(str, truth[0])]
    report = calibrate(map_path, sim, config, tmp_path / "cal", *track)
    check_recovered(report, map_path, sim, ROOMS)
    # The filter's estimates are a few cm off: refining them takes sigma_hit from far above the truth to it.
    refinement = report["refinement"]
    assert refinement["sigma_hit_per_round"][0] > 1.2 * ROOMS["sigma"]
    assert 0.005 < refinement["median_shift_m"] < 0.2


@pytest.mark.slow
def test_calibrate_after_a_global_localization_on_a_shared_map(tmp_path):
    sim, config = simulate(tmp_path, BASEMENT, HALLS, 40, seed=6)
    report = calibrate(BASEMENT, sim, config, tmp_path / "cal")
    assert report["scans_used"] > 0.5 * report["scans"]
    check_recovered(report, BASEMENT, sim, HALLS)
    raw = calibrate(BASEMENT, sim, config, tmp_path / "raw", "--no-refine")
    assert "refinement" not in raw and raw["fitted"]["sigma_hit"] == pytest.approx(report["refinement"]["sigma_hit_per_round"][0])


def test_the_calibrated_config_runs(rooms, tmp_path):
    map_path, sim, config = rooms
    out = tmp_path / "cal"
    calibrate(map_path, sim, config, out, "--poses", str(sim / "ground_truth.tum"))
    _, truth = read_tum(sim / "ground_truth.tum")
    code = main(["run", "--map", str(map_path), "--log", str(sim / "log.log"), "--config", str(out / "calibrated.yaml"),
                 "--out", str(tmp_path / "run"), "--particles", "200", "--initial-pose", *map(str, truth[0]), "--quiet"])
    assert code == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["parameters"]["beam"]["sigma_hit"] == pytest.approx(load_config(out / "calibrated.yaml").filter.beam.sigma_hit)
    # A run's trajectory as --poses: its scans from the run's convergence on (its summary.json says when), refined.
    again = calibrate(map_path, sim, config, tmp_path / "again", "--poses", str(tmp_path / "run" / "trajectory.tum"), "--refine")
    assert again["scan_indices"][0] == summary["first_converged_scan"] and len(again["scan_indices"]) == 200 - summary["first_converged_scan"]
    assert again["fitted"]["sigma_hit"] == pytest.approx(ROOMS["sigma"], rel=0.10) and "refinement" in again


def test_calibrate_the_likelihood_field(rooms, tmp_path):
    map_path, sim, config = rooms
    out = tmp_path / "cal"
    report = calibrate(map_path, sim, config, out, "--poses", str(sim / "ground_truth.tum"), "--sensor-model", "likelihood_field")
    fitted = report["fitted"]
    assert fitted["z_hit"] + fitted["z_rand"] == pytest.approx(1.0)
    # An endpoint is no farther from the wall than the reading is from the cast range (oblique
    # walls bring it nearer), but the field's distances are between cell centres (5 cm).
    assert 0.5 * ROOMS["sigma"] < fitted["sigma_hit"] < 1.1 * ROOMS["sigma"]
    # Short and random readings ending near some wall count as hits.
    assert 0.85 < fitted["z_hit"] < 1.0
    lf = load_config(out / "calibrated.yaml").filter
    assert lf.sensor_model == "likelihood_field" and lf.likelihood_field.sigma_hit == pytest.approx(fitted["sigma_hit"])


def test_bad_input_is_a_clear_error(rooms, tmp_path, capsys):
    map_path, sim, config = rooms
    times, truth = read_tum(sim / "ground_truth.tum")
    few = tmp_path / "few.tum"
    write_tum(few, times[:3], truth[:3])  # 3 scans: 540 beams
    args = ["calibrate", "--map", str(map_path), "--log", str(sim / "log.log"), "--config", str(config), "--out", str(tmp_path / "o")]
    assert main([*args, "--poses", str(few)]) == 2
    assert "too few beams to calibrate: 540" in capsys.readouterr().err
    write_tum(few, times + 100.0, truth)
    assert main([*args, "--poses", str(few)]) == 2
    assert "only 0 of 200 scans" in capsys.readouterr().err
    assert main([*args, "--sensor-model", "beam", "--log", str(tmp_path / "missing.log")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_a_localization_that_never_converges_is_a_clear_error(rooms, tmp_path, capsys):
    map_path, sim, config = rooms
    short_log = tmp_path / "short.log"  # the first second: too few scans for a global localization to settle
    lines = (sim / "log.log").read_text().splitlines()
    short_log.write_text("\n".join(line for line in lines if float(line.split()[-1]) < 1.0) + "\n")
    # A wide, squashed hit model: a second of scans cannot make a global cloud settle with it.
    wide = tmp_path / "wide.yaml"
    wide.write_text(config.read_text() + "beam:\n  sigma_hit: 1.0\n  squash: 0.05\n")
    code = main(["calibrate", "--map", str(map_path), "--log", str(short_log), "--config", str(wide),
                 "--out", str(tmp_path / "o"), "--particles", "300"])  # fmt: skip
    assert code == 2
    assert "did not converge" in capsys.readouterr().err


def test_refined_poses_come_back_to_the_truth(rooms):
    from localizer.eval.calibration import BeamMixture
    from localizer.eval.pose_refinement import refine_poses
    from localizer.io.cmu_log import CMU_LASER, read_cmu_log
    from localizer.io.records import Scan

    map_path, sim, _ = rooms
    _, truth = read_tum(sim / "ground_truth.tum")
    laser = CMU_LASER.__class__(beams=ROOMS["beams"], fov=ROOMS["fov"], max_range=ROOMS["range_max"])
    scans = [r for r in read_cmu_log(sim / "log.log", laser=laser) if isinstance(r, Scan)][::4]
    truth = truth[::4]
    ranges = np.array([s.ranges for s in scans])
    rng = np.random.default_rng(0)
    start = truth + np.column_stack([rng.uniform(-0.04, 0.04, (len(truth), 2)), rng.uniform(-0.01, 0.01, len(truth))])
    mixture = BeamMixture(0.85, 0.05, 0.05, 0.05, ROOMS["sigma"], 1.0, "linear", ROOMS["range_max"])
    refined = refine_poses(load_map(map_path), start, ranges, scans[0].angles, scans[0].laser_pose, mixture)
    before = np.hypot(*(start - truth)[:, :2].T)
    after = np.hypot(*(refined - truth)[:, :2].T)
    assert np.median(after) < 0.01 < 0.02 < np.median(before)
    assert np.median(np.abs(refined[:, 2] - truth[:, 2])) < np.deg2rad(0.1)


def test_the_localization_flags_reach_the_calibrated_file_and_bad_lines_can_be_skipped(rooms, tmp_path, capsys):
    """--seed, --particles and --threads set the configuration calibrate localizes with (and
    writes); --skip-bad-lines reads past a malformed line that otherwise stops it."""
    map_path, sim, config = rooms
    bad_log = tmp_path / "bad.log"
    lines = (sim / "log.log").read_text().splitlines()
    bad_log.write_text("\n".join([lines[0], "L 1.0 2.0 not-a-number", *lines[1:]]) + "\n")
    args = ["calibrate", "--map", str(map_path), "--log", str(bad_log), "--config", str(config),
            "--poses", str(sim / "ground_truth.tum")]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "stops")]) == 2
    assert "bad.log:2: malformed log line" in capsys.readouterr().err
    out = tmp_path / "skips"
    assert main([*args, "--out", str(out), "--skip-bad-lines", "--seed", "17", "--particles", "321", "--threads", "1"]) == 0
    filter_config = load_config(out / "calibrated.yaml").filter
    assert (filter_config.seed, filter_config.particles, filter_config.ray_casting.threads) == (17, 321, 1)
