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


def test_a_map_refuses_masks_that_do_not_tile_the_grid() -> None:
    import numpy as np

    from localizer.core.grid_map import Map

    occupied = np.zeros((3, 4), bool)
    with pytest.raises(ValueError, match="non-empty 2D grid"):
        Map(np.zeros((0, 4), bool), np.zeros((0, 4), bool), np.zeros((0, 4), bool), 0.1, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="same shape"):
        Map(occupied, np.ones((3, 3), bool), np.zeros((3, 4), bool), 0.1, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="exactly one of occupied, free, unknown"):
        Map(occupied, np.ones((3, 4), bool), np.ones((3, 4), bool), 0.1, (0.0, 0.0, 0.0))  # free and unknown


def test_writing_a_map_or_an_image_where_no_file_can_be_is_a_clear_error(tmp_path: Path) -> None:
    import numpy as np

    from drives import room_map
    from localizer.io.map_writer import save_map, save_occupancy_image

    (tmp_path / "file").write_text("")
    with pytest.raises(LocalizerError, match="cannot write map"):
        save_map(room_map(), tmp_path / "file" / "m.yaml")  # a folder under a file
    with pytest.raises(LocalizerError, match="cannot write image"):
        save_occupancy_image(tmp_path / "file" / "m.png", np.zeros((2, 2)))


@pytest.mark.parametrize("bad, message", [
    ({"resolution": 0.0}, "resolution must be > 0"),
    ({"l_occ": -1.0}, "log-odds need"),
    ({"margin": -1.0}, "must be >= 0 metres"),
    ({"free_thresh": 0.9, "occupied_thresh": 0.5}, "thresholds need"),
    ({"threads": -1}, "threads must be >= 0"),
])
def test_bad_mapping_parameters_are_refused(bad: dict, message: str) -> None:
    from localizer.mapping import MappingConfig

    with pytest.raises(LocalizerError, match=message):
        MappingConfig(**bad)


def test_a_trajectory_needs_as_many_times_as_poses(tmp_path: Path) -> None:
    import numpy as np

    from localizer.io.trajectory import TumWriter, write_tum

    with pytest.raises(ValueError, match="2 times but 1 poses"):
        write_tum(tmp_path / "t.tum", [0.0, 1.0], np.zeros((1, 3)))
    with pytest.raises(ValueError, match="2 times but 1 stamps"):
        write_tum(tmp_path / "t.tum", [0.0, 1.0], np.zeros((2, 3)), stamps_ns=[5])
    with pytest.raises(RuntimeError, match="outside its 'with' block"):
        TumWriter(tmp_path / "t.tum").write(0.0, np.zeros(3))


def test_filter_configuration_refusals_name_the_section() -> None:
    from localizer.core.config import FilterConfig
    from localizer.core.motion import GaussianNoise

    with pytest.raises(LocalizerError, match="unknown filter section 'nowhere' in 'nowhere.key'"):
        FilterConfig().updated({"nowhere.key": 1})
    with pytest.raises(LocalizerError, match="gaussian: expected a mapping of 'key: value' lines"):
        GaussianNoise.from_dict([1, 2])  # type: ignore[arg-type]


def test_a_non_finite_initial_pose_or_landmark_is_refused() -> None:
    import numpy as np

    from localizer.core.initialization import gaussian_cloud
    from localizer.core.landmarks import LandmarkMap

    with pytest.raises(LocalizerError, match="must be finite"):
        gaussian_cloud(np.array([0.0, np.nan, 0.0]), np.eye(3), 10, np.random.default_rng(0))
    with pytest.raises(LocalizerError, match="ids must be >= 0 and positions finite"):
        LandmarkMap(np.array([1, -2]), np.array([[0.0, 0.0], [1.0, 1.0]]))


def test_a_scan_without_a_reading_keeps_the_estimate(tmp_path: Path) -> None:
    import numpy as np

    from drives import room_map
    from localizer.eval.scan_fit import ScanFit, search_grid

    fit = ScanFit(room_map(), 10.0, np.zeros(3), threads=1)
    saturated = np.full(30, 10.0)  # every beam at the cap: nothing to fit
    assert fit.best_nearby(np.array([2.0, 3.0, 0.0]), saturated, np.linspace(-1, 1, 30), search_grid()).tolist() == [0, 0, 0]


def test_an_unreadable_landmark_file_is_refused(tmp_path: Path) -> None:
    from localizer.io.landmarks import read_landmarks

    (tmp_path / "l.yaml").write_bytes(b"- {id: 1, x: 0, y: 0}  # caf\xe9\n")
    with pytest.raises(LocalizerError, match=r"l\.yaml:1: not UTF-8 text"):
        read_landmarks(tmp_path / "l.yaml")


@pytest.mark.parametrize("bad, message", [
    ({"duration": 0.0}, "duration, speed and max turn rate must be positive"),
    ({"scan_rate": 0.0}, "odometry and scan rates must be positive"),
])
def test_a_simulation_that_cannot_run_is_refused(bad: dict, message: str) -> None:
    from drives import room_map
    from localizer.sim.simulator import SimulationConfig, simulate

    with pytest.raises(LocalizerError, match=message):
        simulate(room_map(), SimulationConfig(**bad), seed=0)
    with pytest.raises(LocalizerError, match="unknown noise level 'loud'"):
        SimulationConfig.with_noise("loud")


def test_simulated_runs_are_written_in_the_known_formats_only(tmp_path: Path) -> None:
    from drives import room_map
    from localizer.sim.simulator import SimulationConfig, simulate

    sim = simulate(room_map(), SimulationConfig.with_noise("none", duration=1.0), seed=0)
    with pytest.raises(LocalizerError, match="unknown log format 'csv'"):
        sim.write(tmp_path, "csv")


def test_image_map_thresholds_out_of_order_are_refused() -> None:
    from localizer.io.image_map import ImageMap

    with pytest.raises(LocalizerError, match="thresholds must satisfy"):
        ImageMap(free_thresh=0.8, occupied_thresh=0.3)
