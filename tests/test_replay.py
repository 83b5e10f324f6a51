"""The replay loop: tracking a synthetic drive, gates, outputs, convergence, fit checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from replay_fixtures import room_map, true_drive, drive_records, write_drive

from localizer.errors import LocalizerError
from localizer.filter import FilterConfig
from localizer.logs import CMU_LASER, Laser, write_cmu_log
from localizer.motion_model import wrap_angle
from localizer.replay import replay_log
from localizer.scan_fit import ScanFit
from localizer.trajectory import read_tum

# Explicit gates and sensor parameters: these tests are about the loop, not the tuned defaults.
CONFIG = FilterConfig(particles=1000, laser_offset=CMU_LASER.offset, seed=1, threads=1, beams=30, sigma_hit=2.0,
                      squash=0.5, update_min_d=0.05, update_min_a=0.05)


def test_tracks_a_drive_and_writes_every_scan(tmp_path: Path) -> None:
    map, truth = write_drive(tmp_path / "drive.log")
    result = replay_log(map, tmp_path / "drive.log", CONFIG, initial_pose=truth[0] + [0.2, -0.2, 0.1],
                        tum_path=tmp_path / "t.tum")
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
    fit = ScanFit(map, CMU_LASER.max_range, CMU_LASER.offset).measure(result.poses, result.ranges, result.angles,
                                                                    first=result.converged_scan, search_every=5)
    assert fit.share_of_scans(0.7) == 1.0


def test_global_localization_in_the_room(tmp_path: Path) -> None:
    map, truth = write_drive(tmp_path / "drive.log", scans=60)
    config = FilterConfig.from_dict({**CONFIG.to_dict(), "particles": 4000})
    result = replay_log(map, tmp_path / "drive.log", config)
    assert result.converged
    assert np.hypot(*(result.poses[-1, :2] - truth[-1, :2])) < 0.15


def test_interrupt_leaves_valid_trajectory(tmp_path: Path) -> None:
    map, truth = write_drive(tmp_path / "drive.log")

    def stop(step) -> None:
        if step.index == 7:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        replay_log(map, tmp_path / "drive.log", CONFIG, initial_pose=truth[0], tum_path=tmp_path / "t.tum", on_scan=stop)
    times, poses = read_tum(tmp_path / "t.tum")
    assert len(times) == 8 and np.all(np.isfinite(poses))


def test_log_without_scans(tmp_path: Path) -> None:
    map, _ = write_drive(tmp_path / "drive.log", scans=5)
    only_odometry = [line for line in (tmp_path / "drive.log").read_text().splitlines() if line.startswith("O")]
    (tmp_path / "o.log").write_text("\n".join(only_odometry) + "\n")
    with pytest.raises(LocalizerError, match="no laser scans"):
        replay_log(map, tmp_path / "o.log", CONFIG)


def _rewrite(path: Path, records: list) -> Path:
    write_cmu_log(path, records)
    return path


def test_scans_that_cannot_fit(tmp_path: Path) -> None:
    map = room_map()
    records = drive_records(map, true_drive(12))
    # Wrong beam count.
    cut = [Laser(r.t, r.pose, r.laser_pose, r.ranges[:90]) if isinstance(r, Laser) else r for r in records]
    with pytest.raises(LocalizerError, match=r"bad\.log:2: a scan has 90 ranges but the laser has 180"):
        replay_log(map, _rewrite(tmp_path / "bad.log", cut), CONFIG)
    # The configuration puts the laser elsewhere than the log does.
    centred = FilterConfig.from_dict({**CONFIG.to_dict(), "laser_offset": [0.0, 0.0, 0.0]})
    with pytest.raises(LocalizerError, match="laser_offset"):
        replay_log(map, _rewrite(tmp_path / "ok.log", records), centred)
    # A map far smaller than what the scans see.
    tiny = type(map).from_occupancy(np.pad(np.zeros((6, 6), bool), 1, constant_values=True), 0.05)
    with pytest.raises(LocalizerError, match="wrong map"):
        replay_log(tiny, tmp_path / "ok.log", CONFIG)
