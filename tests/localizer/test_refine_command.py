"""``localizer refine`` end to end: localize, map from the estimates, localize again, per-round fit."""

from __future__ import annotations

import json

import pytest
from drives import room_map

from localizer.cli import main
from localizer.io.map_writer import save_map
from localizer.io.maps import load_map
from localizer.sim.simulator import SimulationConfig, simulate
from shared_data import DATA


def test_refine_writes_each_round_and_its_fit(tmp_path, capsys):
    truth = room_map()
    simulate(truth, SimulationConfig.with_noise("some", duration=6.0), seed=4).write(tmp_path)
    save_map(truth, tmp_path / "room.yaml")
    out = tmp_path / "out"
    code = main(["refine", "--map", str(tmp_path / "room.yaml"), "--log", str(tmp_path / "log.log"), "--out", str(out),
                 "--rounds", "1", "--particles", "500", "--seed", "1", "--track"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "round 0 log:" in printed and "round 1 log:" in printed and "beams within 20 cm" in printed
    report = json.loads((out / "refine.json").read_text())
    assert [r["round"] for r in report["rounds"]] == [0, 1]
    first = report["rounds"][0]["logs"]["log"]
    assert first["scans"] == 60 and abs(first["median_residual_m"]) < 0.05 and first["beam_share_within_20cm"] > 0.8
    assert report["rounds"][1]["logs"]["log"]["scans_measured"] > 0
    built = load_map(out / "round1" / "map.yaml")
    assert built.shape == truth.shape and built.origin == truth.origin  # the starting map's frame
    assert (out / "round0" / "log.tum").is_file() and (out / "round1" / "log.tum").is_file()


def test_refine_bad_input_is_a_clear_error(tmp_path, capsys):
    truth = room_map()
    save_map(truth, tmp_path / "room.yaml")
    assert main(["refine", "--map", str(tmp_path / "room.yaml"), "--log", str(tmp_path / "none.log"), "--out", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["refine", "--map", str(tmp_path / "room.yaml"), "--log", str(tmp_path / "none.log"), "--out", str(tmp_path),
                 "--rounds", "-1"]) == 2
    assert "--rounds must be >= 0" in capsys.readouterr().err


@pytest.mark.slow
def test_refine_on_wean_brings_the_misfit_near_zero(tmp_path):
    wean = DATA / "cmu-wean"
    out = tmp_path / "refine"
    assert main(["refine", "--map", str(wean / "wean.dat.gz"), "--log", str(wean / "robotdata1.log.gz"), "--out", str(out),
                 "--rounds", "1", "--profile", "cmu-wean"]) == 0
    rounds = json.loads((out / "refine.json").read_text())["rounds"]
    before, after = (r["logs"]["robotdata1"] for r in rounds)
    assert before["median_residual_m"] > 0.15  # the Wean map's walls are drawn thick
    # Within a cell of the map (10 cm): a reading lands anywhere in the cell it hits, the cast
    # stops at the cell's near edge.
    assert abs(after["median_residual_m"]) < 0.1
    assert after["beam_share_within_20cm"] > before["beam_share_within_20cm"] + 0.2
