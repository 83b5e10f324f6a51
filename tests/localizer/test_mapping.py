"""Mapping with known poses: map files written and read back, scans matched to trajectories, a
simulated run mapped from its ground truth, and ``localizer map`` end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
from drives import room_map
from PIL import Image
from scipy import ndimage

from localizer.cli import main
from localizer.core.grid_map import Map
from localizer.errors import LocalizerError
from localizer.io.map_writer import save_map, save_occupancy_image
from localizer.io.maps import load_map
from localizer.io.records import Odometry
from localizer.mapping import MapBuilder, MappingConfig, build_map, match_scans
from localizer.mapping.poses import poses_at
from localizer.sim.simulator import SimulationConfig, simulate


def test_save_map_round_trips_through_load_map(tmp_path):
    rng = np.random.default_rng(0)
    kind = rng.integers(0, 3, (23, 31))
    map = Map(kind == 0, kind == 1, kind == 2, 0.07, (-3.5, 1.25, 0.3))
    path = save_map(map, tmp_path / "maps" / "m.yaml")
    again = load_map(path)
    assert np.array_equal(again.occupied, map.occupied) and np.array_equal(again.free, map.free)
    assert np.array_equal(again.unknown, map.unknown)
    assert again.resolution == map.resolution and again.origin == map.origin
    # map_saver's grey levels, top row = largest y.
    pixels = np.asarray(Image.open(tmp_path / "maps" / "m.pgm"))
    assert set(np.unique(pixels)) <= {0, 205, 254} and pixels[0, 0] == {0: 0, 1: 254, 2: 205}[kind[-1, 0]]
    with pytest.raises(LocalizerError, match="yaml"):
        save_map(map, tmp_path / "m.pgm")


def test_occupancy_image(tmp_path):
    occupancy = np.array([[0.0, 0.5], [1.0, 0.25]])
    pixels = np.asarray(Image.open(save_occupancy_image(tmp_path / "o.png", occupancy)))
    assert pixels.tolist() == [[0, 191], [255, 128]]


def test_poses_at_takes_near_stamps_and_interpolates_between():
    times = np.array([0.0, 0.1, 0.2, 1.5])
    poses = np.array([[0.0, 0.0, 3.0], [1.0, 2.0, -3.0], [2.0, 2.0, 0.0], [5.0, 5.0, 0.0]])
    found_poses, found = poses_at([0.1000004, 0.05, -0.5, 0.9, 1.6, 0.15], times, poses)
    assert found.tolist() == [True, True, False, False, False, True]
    np.testing.assert_allclose(found_poses[0], poses[1])
    # Halfway from heading 3 to -3 the short way round, through pi.
    np.testing.assert_allclose(found_poses[1, :2], [0.5, 1.0], atol=1e-12)
    assert abs(found_poses[1, 2]) == pytest.approx(np.pi, abs=1e-12)
    np.testing.assert_allclose(found_poses[5], [1.5, 2.0, -1.5])


def test_match_scans_refuses_a_trajectory_of_another_run():
    map = room_map()
    sim = simulate(map, SimulationConfig.with_noise("none", duration=3.0), seed=0)
    records = list(sim.records())
    posed = match_scans(records, sim.scan_times, sim.scan_truth)
    assert len(posed) == posed.total == 30 and isinstance(records[0], Odometry)
    later = match_scans(records, sim.scan_times, sim.scan_truth, start=1.0)
    assert len(later) == 20 and later.total == 30
    with pytest.raises(LocalizerError, match="only 0 of 30 scans .* have a pose"):
        match_scans(records, sim.scan_times + 100.0, sim.scan_truth, source="other.tum")


def test_a_simulated_run_mapped_from_its_ground_truth_recovers_the_map():
    truth = room_map()
    sim = simulate(truth, SimulationConfig.with_noise("some", duration=30.0), seed=1)
    posed = match_scans(sim.records(), sim.scan_times, sim.scan_truth)
    h, w = truth.shape
    x0, y0, _ = truth.origin
    builder = build_map(posed, MappingConfig(resolution=truth.resolution), (x0, y0, x0 + w * 0.05, y0 + h * 0.05))
    built = builder.to_map()
    assert built.shape == truth.shape and built.origin == truth.origin
    seen = ~built.unknown
    assert seen.sum() > 0.9 * truth.free.sum()
    assert np.mean(built.occupied[seen] == truth.occupied[seen]) > 0.98
    # Walls within one cell: every wall built lies within a cell of a true wall, and the true
    # wall faces the scans saw are found within one cell.
    near_truth = ndimage.binary_dilation(truth.occupied, np.ones((3, 3), dtype=bool))
    assert not np.any(built.occupied & ~near_truth)
    near_built = ndimage.binary_dilation(built.occupied, np.ones((3, 3), dtype=bool))
    faces = truth.occupied & ndimage.binary_dilation(truth.free & built.free)
    assert np.mean(near_built[faces]) > 0.9


def test_builder_snaps_its_extent_to_cells_and_refuses_bad_ones():
    builder = MapBuilder((-1.0, -1.0, 11.0, 7.0), MappingConfig(resolution=0.05))
    assert builder.logodds.shape == (160, 240) and builder.grid.origin == pytest.approx((-1.0, -1.0, 0.0))
    assert not builder.seen().any() and np.all(builder.occupancy() == 0.5)
    with pytest.raises(LocalizerError, match="x1 > x0"):
        MapBuilder((0.0, 0.0, -1.0, 1.0))
    with pytest.raises(LocalizerError, match="too large"):
        MapBuilder((0.0, 0.0, 1e4, 1e4), MappingConfig(resolution=0.01))
    with pytest.raises(LocalizerError, match="l_occ > l_0 > l_free"):
        MappingConfig(l_free=0.5)


def test_localizer_map_builds_a_map_server_map(tmp_path, capsys):
    truth = room_map()
    sim = simulate(truth, SimulationConfig.with_noise("some", duration=10.0), seed=2)
    sim.write(tmp_path / "sim")
    out = tmp_path / "map"
    code = main(["map", "--log", str(tmp_path / "sim" / "log.log"), "--trajectory", str(tmp_path / "sim" / "ground_truth.tum"),
                 "--out", str(out), "--resolution", "0.1"])
    assert code == 0
    assert "mapped 100 of 100 scans" in capsys.readouterr().out
    built = load_map(out / "map.yaml")
    assert built.resolution == 0.1 and built.occupied.any() and built.free.sum() > 1000
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scans_used"] == 100 and summary["parameters"]["resolution"] == 0.1
    assert (out / "occupancy.png").is_file() and (out / "map.pgm").is_file()
    # A fixed extent; and a run's summary.json beside the trajectory leaves out the scans before
    # its convergence.
    (tmp_path / "sim" / "summary.json").write_text(json.dumps({"scans": 100, "first_converged_scan": 30}))
    code = main(["map", "--log", str(tmp_path / "sim" / "log.log"), "--trajectory", str(tmp_path / "sim" / "ground_truth.tum"),
                 "--out", str(out), "--extent", "-1", "-1", "11", "7"])
    assert code == 0 and "mapped 70 of 100 scans" in capsys.readouterr().out
    assert load_map(out / "map.yaml").shape == (160, 240)
    (tmp_path / "sim" / "summary.json").write_text(json.dumps({"converged_time": 5.0}))
    assert main(["map", "--log", str(tmp_path / "sim" / "log.log"), "--trajectory", str(tmp_path / "sim" / "ground_truth.tum"),
                 "--out", str(out)]) == 0
    assert "mapped 50 of 100 scans" in capsys.readouterr().out
    assert main(["map", "--log", str(tmp_path / "sim" / "log.log"), "--trajectory", str(tmp_path / "sim" / "ground_truth.tum"),
                 "--out", str(out), "--all-scans"]) == 0
    assert "mapped 100 of 100 scans" in capsys.readouterr().out


def test_localizer_map_bad_input_is_a_clear_error(tmp_path, capsys):
    truth = room_map()
    simulate(truth, SimulationConfig.with_noise("none", duration=2.0), seed=0).write(tmp_path)
    args = ["map", "--log", str(tmp_path / "log.log"), "--out", str(tmp_path / "o")]
    (tmp_path / "other.tum").write_text("100.0 1 2 0 0 0 0 1\n")
    assert main(args + ["--trajectory", str(tmp_path / "other.tum")]) == 2
    assert "only 0 of 20 scans" in capsys.readouterr().err
    assert main(args + ["--trajectory", str(tmp_path / "ground_truth.tum"), "--extent", "1", "2"]) == 2
    assert "--extent takes 'auto' or four numbers" in capsys.readouterr().err
    assert main(args + ["--trajectory", str(tmp_path / "ground_truth.tum"), str(tmp_path / "ground_truth.tum")]) == 2
    assert "one --trajectory per input" in capsys.readouterr().err


def test_localizer_map_reads_a_ros_bag_as_a_cmu_log(tmp_path, capsys):
    truth = room_map()
    sim = simulate(truth, SimulationConfig.with_noise("some", duration=6.0), seed=5)
    sim.write(tmp_path / "cmu")
    bag = sim.write(tmp_path / "bag", "ros1", map=truth)
    maps = {}
    for name, flag, source in (("cmu", "--log", tmp_path / "cmu" / "log.log"), ("bag", "--bag", bag)):
        out = tmp_path / f"map-{name}"
        code = main(["map", flag, str(source), "--trajectory", str(tmp_path / name / "ground_truth.tum"), "--out", str(out),
                     "--extent", "-1", "-1", "11", "7"])
        assert code == 0 and "mapped 60 of 60 scans" in capsys.readouterr().out
        maps[name] = load_map(out / "map.yaml")
    # The same scans at the same poses (the bag's readings in float32, the log's to 0.01 mm).
    same = np.mean(maps["bag"].occupied == maps["cmu"].occupied) * np.mean(maps["bag"].free == maps["cmu"].free)
    assert same > 0.995
