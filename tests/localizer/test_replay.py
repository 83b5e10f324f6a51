"""The replay loop: tracking a synthetic drive, gates, outputs, convergence, fit checks."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from drives import drive_records, room_map, true_drive, write_drive

from localizer.core.config import FilterConfig
from localizer.core.se2 import wrap_angle
from localizer.errors import LocalizerError
from localizer.eval.scan_fit import ScanFit
from localizer.io.cmu_log import CMU_LASER, read_cmu_log
from localizer.io.records import Scan
from localizer.io.trajectory import read_tum
from localizer.replay import replay

# Explicit gates and sensor parameters: these tests are about the loop, not the tuned defaults.
CONFIG = FilterConfig(particles=1000, seed=1).updated({
    "ray_casting.threads": 1, "scan.beams": 30, "beam.sigma_hit": 0.4, "beam.squash": 0.5,
    "beam.metres_per_cell": 0.2, "beam.table_width": 410,
    "update.min_d": 0.05, "update.min_a": 0.05,
})  # fmt: skip


def test_tracks_a_drive_and_writes_every_scan(tmp_path: Path) -> None:
    map, truth = write_drive(tmp_path / "drive.log")
    with read_cmu_log(tmp_path / "drive.log") as records:
        result = replay(map, records, CONFIG, initial_pose=truth[0] + [0.2, -0.2, 0.1], tum_path=tmp_path / "t.tum")
    assert result.scans == len(truth)
    times, poses = read_tum(tmp_path / "t.tum")
    np.testing.assert_allclose(times, result.times, atol=1e-6)
    np.testing.assert_allclose(poses[:, :2], result.poses[:, :2], atol=1e-5)
    error = np.hypot(*(result.poses[:, :2] - truth[:, :2]).T)
    heading = np.abs(wrap_angle(result.poses[:, 2] - truth[:, 2]))
    assert error[15:].max() < 0.1 and heading[15:].max() < np.deg2rad(3)
    # Gates: only the first of the 10 stationary scans updates; every moving scan (6 cm, over the 5 cm gate) does.
    assert not result.updated[1:10].any() and result.updated[0] and result.updated[10:].all()
    assert result.converged and result.converged_scan < 15
    assert len(result.update_seconds) == result.updated.sum()
    summary = result.summary()
    assert summary["scans"] == len(truth) and summary["converged_scan"] == result.converged_scan
    # The laser geometry comes from the records.
    np.testing.assert_array_equal(result.laser_offset, CMU_LASER.offset)
    assert result.max_range == CMU_LASER.max_range
    fit = ScanFit(map, CMU_LASER.max_range, CMU_LASER.offset).measure(result.poses, result.ranges, result.angles,
                                                                    first=result.converged_scan, search_every=5)
    assert fit.share_of_scans(0.7) == 1.0


def test_the_replay_reads_records_from_memory_as_from_a_file(tmp_path: Path) -> None:
    map, truth = write_drive(tmp_path / "drive.log", scans=20)
    records = drive_records(map, truth)
    from_memory = replay(map, records, CONFIG, initial_pose=truth[0])
    with read_cmu_log(tmp_path / "drive.log") as reader:
        from_file = replay(map, reader, CONFIG, initial_pose=truth[0])
    assert from_memory.scans == from_file.scans == len(truth)
    np.testing.assert_allclose(from_memory.poses, from_file.poses, atol=1e-3)  # the file rounds to 0.01 mm


def test_the_mount_pose_of_the_records_is_the_one_the_filter_uses() -> None:
    map, truth = room_map(), true_drive(25)
    records = drive_records(map, truth)
    right = replay(map, records, CONFIG, initial_pose=truth[0])
    moved = [dataclasses.replace(r, laser_pose=np.array([-0.25, 0.0, 0.0])) if isinstance(r, Scan) else r for r in records]
    wrong = replay(map, moved, CONFIG, initial_pose=truth[0])
    error_right = np.hypot(*(right.poses[-1, :2] - truth[-1, :2]))
    error_wrong = np.hypot(*(wrong.poses[-1, :2] - truth[-1, :2]))
    assert error_right < 0.05 and error_wrong > 0.3  # a laser 50 cm off puts the robot about as far off


def test_global_localization_in_the_room(tmp_path: Path) -> None:
    map, truth = room_map(), true_drive(60)
    result = replay(map, drive_records(map, truth), CONFIG.updated({"particles": 4000}))
    assert result.converged
    assert np.hypot(*(result.poses[-1, :2] - truth[-1, :2])) < 0.15


def test_interrupt_leaves_valid_trajectory(tmp_path: Path) -> None:
    map, truth = room_map(), true_drive(40)

    def stop(step) -> None:
        if step.index == 7:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        replay(map, drive_records(map, truth), CONFIG, initial_pose=truth[0], tum_path=tmp_path / "t.tum", on_scan=stop)
    times, poses = read_tum(tmp_path / "t.tum")
    assert len(times) == 8 and np.all(np.isfinite(poses))


def test_a_stream_without_scans_is_refused() -> None:
    map, truth = room_map(), true_drive(5)
    only_odometry = [r for r in drive_records(map, truth) if not isinstance(r, Scan)]
    with pytest.raises(LocalizerError, match="o.log: no laser scans"):
        replay(map, only_odometry, CONFIG, source="o.log")


def test_scans_that_cannot_fit() -> None:
    map = room_map()
    records = drive_records(map, true_drive(12))
    # A scan of another beam count than the first.
    changed = list(records)
    changed[5] = dataclasses.replace(changed[5], ranges=changed[5].ranges[:90], angles=changed[5].angles[:90], source="x:6")
    with pytest.raises(LocalizerError, match=r"x:6: a scan has 90 ranges, the first had 180"):
        replay(map, changed, CONFIG)
    # A map far smaller than what the scans see.
    tiny = type(map).from_occupancy(np.pad(np.zeros((6, 6), bool), 1, constant_values=True), 0.05)
    with pytest.raises(LocalizerError, match="wrong map"):
        replay(tiny, records, CONFIG)
