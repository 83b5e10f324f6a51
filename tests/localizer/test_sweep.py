"""`localizer sweep`: the same figures through Ray and the local process pool, resume after an
interruption, failing cases as rows, refused specs before anything runs, the outputs."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from localizer.cli import main
from localizer.errors import LocalizerError
from localizer.experiments.executor import LocalExecutor, RayExecutor
from localizer.experiments.sweep import SweepReport, run_sweep
from localizer.experiments.sweep_spec import expand, parse_spec
from localizer.io.maps import load_map
from localizer.run_config import load_config
from localizer.sim.simulator import SimulationConfig, simulate

from shared_data import DATA

BUILDING = str(DATA / "mit-stata" / "building_31.yaml")
#: A small, fast filter: few particles and beams, tight update gates, a table spanning the CMU laser.
SMALL = {"particles": 300, "initial_particles_factor": 2, "scan.beams": 30, "update.min_d": 0.05,
         "update.min_a": 0.05, "beam.table_width": 1638}
#: 2 methods x 2 random draws x 2 seeds = 8 cases on 4 s drives.
EIGHT: dict[str, Any] = {
    "map": BUILDING,
    "simulate": {"duration": 4, "noise": "some"},
    "seeds": [1, 2],
    "initial": "tracking",
    "config": SMALL,
    "grid": {"ray_casting.method": ["rm", "cddt"]},
    "random": {"draws": 2, "beam.sigma_hit": [0.2, 0.5]},
}
#: Columns that differ between two runs of the same cases.
TIMING = {"wall_s", "worker"}


def read_rows(path: Path) -> dict[str, dict[str, str]]:
    with path.open() as f:
        return {row["key"]: row for row in csv.DictReader(f)}


def figures(rows: dict[str, dict[str, str]]) -> dict[str, dict[str, str]]:
    return {key: {k: v for k, v in row.items() if k not in TIMING} for key, row in rows.items()}


def test_ray_and_the_local_pool_give_identical_results(ray_local, tmp_path):
    spec = parse_spec(EIGHT)
    with RayExecutor() as executor:  # joins the session's instance
        on_ray = run_sweep(spec, tmp_path / "ray", executor)
    with LocalExecutor(2) as executor:
        local = run_sweep(spec, tmp_path / "local", executor)
    assert on_ray.ran == local.ran == 8 and on_ray.failed == local.failed == 0
    ray_rows, local_rows = read_rows(tmp_path / "ray" / "results.csv"), read_rows(tmp_path / "local" / "results.csv")
    assert len(ray_rows) == 8 and figures(ray_rows) == figures(local_rows)
    row = next(iter(ray_rows.values()))
    assert row["status"] == "ok" and float(row["position_rmse_m"]) < 0.5 and int(row["scans"]) == 40
    assert {r["ray_casting.method"] for r in ray_rows.values()} == {"rm", "cddt"}
    assert len({r["beam.sigma_hit"] for r in ray_rows.values()}) == 4  # 2 draws per grid point, drawn apart
    assert all(0.2 <= float(r["beam.sigma_hit"]) <= 0.5 for r in ray_rows.values())
    assert {r["seed"] for r in ray_rows.values()} == {"1", "2"}
    # The workers ran the cases: a Ray worker process is not this one.
    assert all(r["worker"] and r["error"] == "" for r in ray_rows.values())


def test_resume_after_an_interruption_reruns_nothing_finished(ray_local, tmp_path):
    spec = parse_spec(EIGHT)
    out = tmp_path / "sweep"

    def stop_after_three(row: dict[str, Any], report: SweepReport) -> None:
        if report.ran == 3:
            raise KeyboardInterrupt

    with RayExecutor() as executor, pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, executor, on_row=stop_after_three)
    kept = read_rows(out / "results.csv")
    assert len(kept) == 3 and all(r["status"] == "ok" for r in kept.values())
    with LocalExecutor(2) as executor:  # the keys do not depend on the executor
        again = run_sweep(spec, out, executor)
    assert (again.skipped, again.ran) == (3, 5)
    rows = read_rows(out / "results.csv")
    assert len(rows) == 8
    for key, row in kept.items():  # the finished cases were not run again: their rows are unchanged
        assert rows[key] == row
    with LocalExecutor(2) as executor:
        assert run_sweep(spec, out, executor).ran == 0


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, str]:
    """A simulated drive in building 31 as a CMU log with its ground truth, and a copy with a broken line."""
    folder = tmp_path_factory.mktemp("logs")
    simulate(load_map(BUILDING), SimulationConfig.with_noise("some", duration=4.0), seed=5).write(folder)
    lines = (folder / "log.log").read_text().splitlines()
    lines[len(lines) // 2] = "L 1.0 2.0 not-a-number"
    (folder / "broken.log").write_text("\n".join(lines) + "\n")
    return {"log": str(folder / "log.log"), "truth": str(folder / "ground_truth.tum"), "broken": str(folder / "broken.log")}


def test_a_case_that_raises_is_a_failed_row_and_the_others_run(ray_local, logs, tmp_path):
    spec = parse_spec({
        "map": BUILDING,
        "logs": [logs["log"], logs["broken"], {"log": logs["log"], "ground_truth": logs["truth"]}],
        "initial": "global",
        "config": {**SMALL, "particles": 500, "initial_particles_factor": 20},
    })
    with RayExecutor() as executor:
        report = run_sweep(spec, tmp_path / "out", executor)
    assert (report.ran, report.failed) == (3, 1)
    rows = list(read_rows(tmp_path / "out" / "results.csv").values())
    by_log = {(r["log"], r["ground_truth"] != ""): r for r in rows}
    broken = by_log[(logs["broken"], False)]
    assert broken["status"] == "failed" and "line" in broken["error"] and broken["position_rmse_m"] == ""
    stored = json.loads((tmp_path / "out" / "cases" / f"{broken['key']}.json").read_text())
    assert "Traceback" in stored["traceback"]
    plain = by_log[(logs["log"], False)]  # no ground truth: the fit figures
    assert plain["status"] == "ok" and plain["error"] == ""
    if plain["converged"] == "True":
        assert 0.0 <= float(plain["median_agreement"]) <= 1.0
    with_truth = by_log[(logs["log"], True)]
    assert with_truth["status"] == "ok" and float(with_truth["ate_position_rmse_m"]) >= 0.0
    # A rerun tries the failed case again (and only it).
    with LocalExecutor(1) as executor:
        again = run_sweep(spec, tmp_path / "out", executor)
    assert (again.skipped, again.ran, again.failed) == (2, 1, 1)


def test_every_case_is_checked_before_any_runs(tmp_path):
    unknown_model = {**EIGHT, "grid": {"sensor_model": ["beam", "sonar"]}}
    with pytest.raises(LocalizerError, match="sensor_model"):
        expand(parse_spec(unknown_model), lambda path: "digest")
    assert main(["sweep", str(_write(tmp_path / "bad.yaml", unknown_model)), "--out", str(tmp_path / "out"),
                 "--local"]) == 2
    assert not (tmp_path / "out").exists()  # nothing ran, nothing was written
    for bad, message in [
        ({**EIGHT, "grid": {"beam.sigma_hitt": [1.0]}}, "sigma_hitt"),
        ({**EIGHT, "grid": {"particles": [0, 100]}}, "particles"),
        ({**EIGHT, "random": {"draws": 2, "beam.sigma_hit": "wide"}}, "random.beam.sigma_hit"),
        ({**EIGHT, "simulate": {"noise": "lots"}}, "noise"),
        ({**EIGHT, "gird": {}}, "gird"),
        ({"map": BUILDING, "logs": ["a.log"], "initial": "tracking"}, "tracking"),
        ({"logs": ["a.log"]}, "needs `map:`"),
        ({**EIGHT, "random": {"draws": 3}}, "draws"),
        ({"map": BUILDING}, "needs inputs"),
    ]:
        with pytest.raises(LocalizerError, match=message):
            expand(parse_spec(bad), lambda path: "digest")


def test_dotted_top_level_and_flat_keys_name_the_same_cases():
    def keys(grid: dict[str, list[Any]]) -> list[str]:
        return [c.key for c in expand(parse_spec({**EIGHT, "random": {}, "grid": grid}), lambda path: "digest")]

    dotted = keys({"beam.sigma_hit": [5.0, 6.0], "ray_casting.method": ["rm"], "particles": [300]})
    assert dotted == keys({"sigma_hit": [5.0, 6.0], "method": ["rm"], "particles": [300]})
    assert len(set(dotted)) == 4  # 2 values x 2 seeds
    assert keys({"particles": [300, 300, 400]}) == keys({"particles": [300, 400]})  # a value twice is one case
    # A grid value that is a mapping sets several keys together, labelled by its name.
    cases = expand(parse_spec({**EIGHT, "random": {}, "grid": {"mode": [
        {"name": "tracking", "initial": "tracking"}, {"name": "global", "initial": "global", "initial_particles_factor": 4}
    ]}}), lambda path: "digest")
    assert [(c.params["mode"], c.initial, c.config.filter.initial_particles_factor) for c in cases[::2]] == [
        ("tracking", "tracking", 2.0), ("global", "global", 4.0)]


def _write(path: Path, spec: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(spec))
    return path


def test_the_command_writes_results_a_summary_and_a_config_for_run(tmp_path, capsys):
    spec = _write(tmp_path / "spec.yaml", {**EIGHT, "seeds": [1], "random": {}, "grid": {"particles": [300, 600]}})
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--local", "--jobs", "2", "--quiet"]) == 0
    assert "running on 2 local process(es)" in capsys.readouterr().err
    rows = read_rows(out / "results.csv")
    assert sorted(r["particles"] for r in rows.values()) == ["300", "600"]
    assert (out / "summary.png").stat().st_size > 0
    try:
        import pyarrow.parquet as pq
    except ImportError:  # Parquet only with pyarrow (the test extra has it)
        assert not (out / "results.parquet").exists()
    else:
        table = pq.read_table(out / "results.parquet").to_pylist()
        assert sorted(r["key"] for r in table) == sorted(rows) and {r["particles"] for r in table} == {300, 600}
    best = load_config(out / "best.yaml")  # `localizer run --config` reads it
    means = {r["particles"]: float(r["position_rmse_m"]) for r in rows.values()}
    assert best.filter.particles == int(min(means, key=means.get))
    assert best.filter.ray_casting.threads == 0  # the spec's own value (the default), not the sweep's 1
    assert main(["sweep", str(spec), "--out", str(out), "--dry-run"]) == 0
    listing = capsys.readouterr()
    assert "2 already finished" in listing.err and listing.out.count("finished") == 2


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> dict[str, str]:
    """A simulated drive in building 31 written by the project's bag writer: a ROS 1 bag file and
    a ROS 2 bag directory (each with its map on /map), and the ground truth."""
    folder = tmp_path_factory.mktemp("bags")
    drive = simulate(load_map(BUILDING), SimulationConfig.with_noise("some", duration=4.0), seed=6)
    ros1 = drive.write(folder / "ros1", format="ros1", map=load_map(BUILDING))
    ros2 = drive.write(folder / "ros2", format="ros2")
    return {"ros1": str(ros1), "ros2": str(ros2), "truth": str(folder / "ros1" / "ground_truth.tum"),
            "truth2": str(folder / "ros2" / "ground_truth.tum")}


def test_bags_sweep_through_the_local_executor_as_run_reads_them(bags, tmp_path):
    """Two cases: a ROS 1 bag with its map taken from its /map topic, a ROS 2 bag directory with
    the map file and the bag options of `localizer run --bag` spelled out; both against truth."""
    spec = parse_spec({
        "map": BUILDING,
        "bags": [{"bag": bags["ros1"], "map_topic": "/map", "ground_truth": bags["truth"]},
                 {"bag": bags["ros2"], "ground_truth": bags["truth2"], "scan_topic": "/scan", "odom_topic": "/odom",
                  "odom_frame": "odom", "base_frame": "base_link"}],
        "initial": "tracking",
        "config": SMALL,
    })
    with LocalExecutor(2) as executor:
        report = run_sweep(spec, tmp_path / "out", executor)
    assert (report.ran, report.failed) == (2, 0)
    rows = {Path(r["bag"]).name: r for r in read_rows(tmp_path / "out" / "results.csv").values()}
    assert set(rows) == {"drive.bag", "drive"}
    for row in rows.values():
        assert row["status"] == "ok" and row["error"] == "", row["error"]
        assert int(row["scans"]) == 40 and float(row["position_rmse_m"]) < 0.5  # 4 s at 10 Hz, tracked
    assert rows["drive.bag"]["map"] == f"{bags['ros1']}:/map"
    # The bag's contents name the case: the same sweep again runs nothing.
    with LocalExecutor(1) as executor:
        assert run_sweep(spec, tmp_path / "out", executor).skipped == 2


def test_bad_bag_entries_are_refused_before_anything_runs(bags):
    for bad, message in [
        ({"map": BUILDING, "logs": [bags["ros1"]]}, "under `bags:`"),
        ({"map": BUILDING, "logs": [bags["ros2"]]}, "under `bags:`"),
        ({"map": BUILDING, "bags": [{"bag": bags["ros1"], "topic": "/scan"}]}, "bags: expected"),
        ({"map": BUILDING, "bags": [{"bag": bags["ros1"], "map": BUILDING, "map_topic": "/map"}]}, "not both"),
        ({"map": BUILDING, "bags": [{"bag": bags["ros1"], "laser_pose": [0.1, 0.0]}]}, "laser_pose"),
        ({"bags": [bags["ros1"]]}, "needs `map:`"),
        ({"map": [BUILDING, BUILDING + "x"], "bags": [bags["ros1"]]}, "name its map"),
    ]:
        with pytest.raises(LocalizerError, match=message):
            parse_spec(bad)
