"""Trajectory evaluation on hand-made trajectories with known errors."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.errors import LocalizerError
from localizer.eval.evaluate import associate, evaluate


def _straight(n=101, dt=0.1, speed=1.0, heading=0.0):
    """A straight drive along ``heading``: times (n,), poses (n, 3)."""
    t = np.arange(n) * dt
    s = speed * t
    return t, np.column_stack([s * np.cos(heading), s * np.sin(heading), np.full(n, heading)])


def test_constant_offset_is_the_ate_and_no_relative_error():
    t, gt = _straight()
    est = gt + [0.06, -0.08, 0.0]
    m = evaluate(t, gt, t, est).metrics()
    for key in ("rmse", "mean", "median", "max"):
        assert m["ate_position_m"][key] == pytest.approx(0.1)
    assert m["ate_heading_deg"]["rmse"] == pytest.approx(0.0, abs=1e-9)
    assert m["rpe"]["translation_m"]["rmse"] == pytest.approx(0.0, abs=1e-9)
    assert m["rpe"]["pairs"] == 91  # starts with 1 m of path after them: t <= 9.0 s
    assert m["matched"] == 101 and m["unmatched_estimates"] == 0


def test_statistics_of_unequal_errors():
    t, gt = _straight(n=4)
    errors = np.array([0.0, 0.1, 0.2, 0.5])
    est = gt + np.column_stack([np.zeros(4), errors, np.zeros(4)])
    ate = evaluate(t, gt, t, est, convergence_threshold=0.3).metrics()["ate_position_m"]
    assert ate["rmse"] == pytest.approx(np.sqrt(np.mean(errors**2)))
    assert ate["mean"] == pytest.approx(0.2)
    assert ate["median"] == pytest.approx(0.15)
    assert ate["max"] == pytest.approx(0.5)


def test_heading_error_is_wrapped_across_the_seam():
    t, gt = _straight(heading=np.pi - 0.01)
    est = gt.copy()
    est[:, 2] = -np.pi + 0.01  # 0.02 rad away across +-pi
    heading = evaluate(t, gt, t, est).metrics()["ate_heading_deg"]
    assert heading["rmse"] == pytest.approx(np.rad2deg(0.02))
    assert heading["max"] == pytest.approx(np.rad2deg(0.02))


def test_convergence_time_is_when_the_error_stays_under_the_threshold():
    t, gt = _straight()
    est = gt.copy()
    est[t < 3.0, 0] += 5.0  # lost for 3 s
    est[np.isclose(t, 5.0), 1] += 0.3  # a single excursion past 0.25 m at 5 s
    est[t > 5.0, 1] += 0.02
    m = evaluate(t, gt, t, est).metrics()
    assert m["convergence"]["converged"]
    assert m["convergence"]["time_s"] == pytest.approx(5.1)
    after = m["after_convergence"]
    assert after["poses"] == 50  # t = 5.1 .. 10.0 s
    assert after["ate_position_m"]["rmse"] == pytest.approx(0.02)
    assert m["ate_position_m"]["max"] == pytest.approx(5.0)


def test_never_converged_when_the_last_pose_is_off():
    t, gt = _straight()
    est = gt + [0.0, 0.3, 0.0]
    m = evaluate(t, gt, t, est).metrics()
    assert not m["convergence"]["converged"] and m["convergence"]["time_s"] is None
    assert m["after_convergence"]["ate_position_m"]["rmse"] is None


def test_relative_error_of_a_scale_error():
    t, gt = _straight(dt=0.125)  # steps exact in binary: 1 m of path is exactly 8 steps
    est = gt.copy()
    est[:, 0] *= 1.1  # the estimate runs 10 % too far: 10 cm per metre
    rpe = evaluate(t, gt, t, est).metrics()["rpe"]
    assert rpe["translation_m"]["rmse"] == pytest.approx(0.1)
    assert rpe["rotation_deg"]["max"] == pytest.approx(0.0, abs=1e-9)


def test_relative_error_of_a_heading_offset_seen_in_the_motion():
    # Estimated heading off by 5 deg, positions exact: over 1 m the estimated motion, seen from the
    # estimated heading, is 1 m at -5 deg, so the error is 2 sin(2.5 deg) m and no rotation.
    t, gt = _straight()
    est = gt.copy()
    est[:, 2] += np.deg2rad(5.0)
    rpe = evaluate(t, gt, t, est).metrics()["rpe"]
    assert rpe["translation_m"]["median"] == pytest.approx(2 * np.sin(np.deg2rad(2.5)), rel=1e-6)
    assert rpe["rotation_deg"]["max"] == pytest.approx(0.0, abs=1e-9)


def test_matching_by_nearest_timestamp_within_tolerance():
    t, gt = _straight(n=11)
    est_t = np.concatenate([t[:5] + 0.004, t[5:] + 0.05])  # the last six are too far off
    gi, ei = associate(t, est_t, tolerance=0.01)
    np.testing.assert_array_equal(gi, np.arange(5))
    np.testing.assert_array_equal(ei, np.arange(5))
    ev = evaluate(t, gt, est_t, gt[:11], tolerance=0.01)
    assert ev.unmatched == 6
    # Shuffled estimates are matched to their own times.
    order = np.random.default_rng(0).permutation(11)
    gi, ei = associate(t, t[order])
    np.testing.assert_array_equal(t[gi], t[order][ei])
    assert np.all(np.diff(t[gi]) > 0)


def test_each_ground_truth_pose_is_matched_once():
    t = np.array([0.0, 1.0])
    gi, ei = associate(t, np.array([0.995, 1.0, 1.004]), tolerance=0.01)
    assert gi.tolist() == [1] and ei.tolist() == [1]


def test_no_match_is_a_clear_error():
    t, gt = _straight(n=5)
    with pytest.raises(LocalizerError, match="within"):
        evaluate(t, gt, t + 100.0, gt)
