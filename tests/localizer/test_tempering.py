"""Likelihood tempering: the exponent keeps the ESS, is 1 when it can be, and keeps aliased places apart."""

from __future__ import annotations

import numpy as np
import pytest
import rangelib
from drives import RESOLUTION, TWIN, drive_records, room_map, two_rooms
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import logsumexp

from localizer.core.config import FilterConfig
from localizer.core.filter import ParticleFilter
from localizer.core.se2 import compose, laser_poses
from localizer.core.tempering import TemperingParams, weighted_log_mean
from localizer.errors import LocalizerError
from localizer.io.cmu_log import CMU_LASER
from localizer.replay import replay


def ess(log_likelihoods: np.ndarray, weights: np.ndarray) -> float:
    """ESS 1 / sum(w^2) of the weights times the likelihoods, normalised (computed here, in float64)."""
    w = weights * np.exp(log_likelihoods - np.max(log_likelihoods))
    w = w / w.sum()
    return float(1.0 / np.sum(w**2))


@pytest.mark.parametrize("tau", [0.1, 0.5, 0.9])
@pytest.mark.parametrize("scale", [300.0, 30000.0, 3e6])
def test_a_tempered_update_keeps_tau_n_effective_particles_and_beta_is_the_largest_that_does(tau, scale) -> None:
    rng = np.random.default_rng(7)
    n = 20000
    log_l = -scale * rng.random(n) ** 2  # a sharp likelihood: few particles near the best
    uniform = np.full(n, 1.0 / n)
    params = TemperingParams(enabled=True, ess_fraction=tau, tolerance=0.01)
    assert ess(log_l, uniform) < tau * n  # the full likelihood would collapse the cloud
    scaled = log_l.copy()
    beta = params.temper(scaled, uniform)
    assert 0.0 < beta < 1.0
    np.testing.assert_array_equal(scaled, log_l * beta)
    assert ess(scaled, uniform) >= tau * n * (1 - 1e-9)
    # The largest within the tolerance: 2 % more would drop below tau N.
    assert ess(log_l * min(1.0, beta * 1.02), uniform) < tau * n


def test_the_conditional_ess_is_kept_for_uneven_weights_before_the_update() -> None:
    rng = np.random.default_rng(3)
    n = 5000
    weights = rng.random(n) ** 4
    weights /= weights.sum()
    log_l = -1000.0 * rng.random(n)
    beta = TemperingParams(enabled=True, ess_fraction=0.3).exponent(log_l, weights)
    g = np.exp(beta * (log_l - log_l.max()))
    cess = n * np.sum(weights * g) ** 2 / np.sum(weights * g**2)
    assert 0.3 * n * (1 - 1e-9) <= cess < 0.3 * n * 1.05


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-0.5, 0.0), min_size=2, max_size=200), st.floats(0.05, 0.5))
def test_beta_is_one_and_the_array_untouched_when_the_full_likelihood_keeps_the_ess(values, tau) -> None:
    # Log-likelihoods within 0.5 of each other: the weights stay within e^0.5, ESS >= 0.6 N.
    log_l = np.array(values)
    uniform = np.full(len(log_l), 1.0 / len(log_l))
    scaled = log_l.copy()
    assert TemperingParams(enabled=True, ess_fraction=tau).temper(scaled, uniform) == 1.0
    assert scaled.tobytes() == log_l.tobytes()


def test_zero_likelihoods_stay_zero_and_do_not_decide_the_exponent() -> None:
    rng = np.random.default_rng(1)
    n = 4000
    log_l = -500.0 * rng.random(n)
    log_l[:1000] = -np.inf
    log_l[1000:1010] = np.nan
    uniform = np.full(n, 1.0 / n)
    scaled = log_l.copy()
    beta = TemperingParams(enabled=True, ess_fraction=0.5).temper(scaled, uniform)
    assert 0 < beta < 1
    assert np.all(np.isneginf(scaled[:1000])) and np.all(np.isnan(scaled[1000:1010]))
    # Half the effective sample of the 2990 particles that can carry weight.
    rest = slice(1010, None)
    assert ess(scaled[rest], uniform[rest]) >= 0.5 * 2990 * (1 - 1e-9)
    every = np.full(n, -np.inf)
    assert TemperingParams(enabled=True).temper(every, uniform) == 1.0 and np.all(np.isneginf(every))


def test_disabled_tempering_never_scales() -> None:
    log_l = np.array([0.0, -1e6])
    scaled = log_l.copy()
    assert TemperingParams(enabled=False).temper(scaled, np.array([0.5, 0.5])) == 1.0
    assert scaled.tobytes() == log_l.tobytes()


@pytest.mark.parametrize("values", [
    {"ess_fraction": 0.0}, {"ess_fraction": 1.0}, {"ess_fraction": -0.2}, {"tolerance": 0.0},
    {"tolerance": 1.5}, {"enabled": 1}, {"enabled": "yes"}, {"ess_fraction": float("nan")}, {"beta": 0.5},
])  # fmt: skip
def test_bad_tempering_values_are_refused_by_name(values) -> None:
    with pytest.raises(LocalizerError, match="tempering"):
        FilterConfig.from_dict({"tempering": values})


def scanned_filter(values: dict, pose: np.ndarray = np.array([1.5, 3.0, 0.1])) -> ParticleFilter:
    """A filter on the test room (a global cloud of 40,000 poses), after one exact scan from ``pose``."""
    map = room_map()
    pf = ParticleFilter(map, FilterConfig(particles=1000, seed=2).updated({"ray_casting.threads": 1, **values}),
                        range_max=CMU_LASER.max_range)
    pf.initialize_global()
    caster = rangelib.Bresenham(map.grid, CMU_LASER.max_range)
    laser = laser_poses(pose, CMU_LASER.offset)[None, :]
    ranges = caster.calc_range_repeat_angles(laser, CMU_LASER.angles())[0].astype(float)
    pf.update(ranges, CMU_LASER.angles(), laser_pose=np.asarray(CMU_LASER.offset))
    return pf


def test_the_filter_tempers_a_collapsing_update_to_tau_n_and_leaves_others_bit_identical() -> None:
    off = scanned_filter({"tempering.enabled": False, "resampling.threshold": 0.0})
    assert off.beta == 1.0 and off.ess < 0.01 * off.n  # a sharp model on a global cloud: collapse
    on = scanned_filter({"tempering.enabled": True, "tempering.ess_fraction": 0.5, "resampling.threshold": 0.0})
    assert 0.0 < on.beta < 1.0 and on.ess >= 0.5 * on.n * (1 - 1e-6)
    # A tau no update can miss (the ESS is at least 1): beta 1, the weights those of the untempered filter.
    loose = scanned_filter({"tempering.enabled": True, "tempering.ess_fraction": 1e-9, "resampling.threshold": 0.0})
    assert loose.beta == 1.0 and loose.weights.tobytes() == off.weights.tobytes()


def test_while_spread_a_cloud_of_the_tracking_count_is_not_tempered_unless_asked() -> None:
    fixed = {"initial_particles_factor": 1.0, "resampling.threshold": 0.0, "tempering.enabled": True}
    tracking = scanned_filter(fixed)  # 1,000 particles, the tracking count: not spread
    assert tracking.n == 1000 and tracking.beta == 1.0
    every = scanned_filter({**fixed, "tempering.while_spread": False})
    assert 0.0 < every.beta < 1.0 and every.ess >= 0.5 * every.n * (1 - 1e-6)


def test_augmented_mcl_averages_the_full_likelihood_of_a_tempered_update() -> None:
    """A tempered mean reads lower than the full one (Jensen): the recovery rule would inject on."""
    rules = {"recovery.alpha_slow": 0.001, "recovery.alpha_fast": 0.1, "resampling.threshold": 0.0}
    off = scanned_filter({**rules, "tempering.enabled": False})
    on = scanned_filter({**rules, "tempering.enabled": True})
    assert off.beta == 1.0 and 0.0 < on.beta < 1.0
    assert on.recovery.w_slow == pytest.approx(off.recovery.w_slow, rel=1e-9)
    assert on.recovery.w_fast == pytest.approx(off.recovery.w_fast, rel=1e-9)


def test_the_weighted_log_mean_counts_non_finite_as_zero_likelihood() -> None:
    rng = np.random.default_rng(5)
    x, w = rng.normal(-400.0, 30.0, 500), rng.random(500)
    w /= w.sum()
    x[:7], x[7] = -np.inf, np.nan
    usable = np.isfinite(x)
    assert weighted_log_mean(x, w) == pytest.approx(float(logsumexp(x[usable], b=w[usable])), rel=1e-12)
    assert weighted_log_mean(np.full(3, -np.inf), np.full(3, 1 / 3)) is None


def turning_drive(scans: int = 50) -> np.ndarray:
    """In the pillar's room facing away from it (west), 3 still scans, then a left turn toward it
    (0.06 rad and 2 cm a scan)."""
    poses = [np.array([TWIN + 1.2, 1.6, np.pi])]
    for k in range(1, scans):
        poses.append(compose(poses[-1], np.zeros(3) if k < 3 else np.array([0.02, 0.0, 0.06])))
    return np.array(poses)


def first_scan_seeing_the_pillar(poses: np.ndarray) -> int:
    """The first pose whose scan differs with and without the pillar."""
    casters = [rangelib.Bresenham(two_rooms(p).grid, CMU_LASER.max_range) for p in (True, False)]
    for k, pose in enumerate(poses):
        laser = laser_poses(pose, CMU_LASER.offset)[None, :]
        with_, without = (c.calc_range_repeat_angles(laser, CMU_LASER.angles())[0] for c in casters)
        if np.any(np.abs(with_ - without) > 2 * RESOLUTION):
            return k
    raise AssertionError("the drive never sees the pillar")


def room_shares(result) -> tuple[float, float]:
    """The final posterior's modes' weight in the first room and in the second (the pillar's)."""
    modes = result.summary()["posterior"]["modes"]
    second = sum(m["weight"] for m in modes if m["pose"][0] > TWIN)
    return sum(m["weight"] for m in modes if m["pose"][0] <= TWIN), second


def rooms_replays(seed: int, tempering: bool):
    """Replays of the turning drive in the two rooms: up to the pillar, and to the end."""
    map = two_rooms(pillar=True)
    truth = turning_drive()
    seen = first_scan_seeing_the_pillar(truth)
    assert 10 <= seen <= 30  # the drive is the test's: a stretch of aliased scans, then enough to decide
    # The plain defaults' sharp beam model (hit width derived from the 5 cm cells) against a global
    # cloud of 80,000 poses: untempered, the first scan is weighed by which initial particle fell
    # nearest a pose that fits, in either room.
    config = FilterConfig(particles=2000, seed=seed).updated({
        "ray_casting.threads": 1, "update.min_d": 0.01, "update.min_a": 0.03, "initial_particles_factor": 40.0,
        "tempering.enabled": tempering,
    })  # fmt: skip
    records = drive_records(map, truth)
    aliased = records[: 2 * seen]  # an odometry and a scan record per pose: the scans before the pillar
    return replay(map, aliased, config), replay(map, records, config), truth


def ends_in_the_right_room(result, truth: np.ndarray) -> bool:
    posterior = result.summary()["posterior"]
    best = posterior["modes"][0]
    return (posterior["state"] == "converged" and room_shares(result)[1] > 0.9
            and np.hypot(*(np.array(best["pose"][:2]) - truth[-1, :2])) < 0.15)


def test_tempering_keeps_both_aliased_rooms_until_the_pillar_is_seen_then_picks_the_right_one() -> None:
    # Seed 3: one where the untempered filter picks the wrong room on the first scans and ends there.
    early, final, truth = rooms_replays(3, tempering=False)
    assert early.summary()["posterior"]["state"] == "converged" and room_shares(early)[0] > 0.99
    assert room_shares(final)[0] > 0.99 and final.summary()["posterior"]["state"] == "converged"
    # Tempered: both rooms hold weight before the pillar is seen, and the summary says ambiguous ...
    early, final, truth = rooms_replays(3, tempering=True)
    assert min(room_shares(early)) > 0.1 and early.summary()["posterior"]["state"] == "ambiguous"
    # ... and once it is in view, the right room, converged, at the truth.
    assert ends_in_the_right_room(final, truth)


@pytest.mark.slow
def test_over_seeds_the_tempered_filter_never_ends_converged_in_the_wrong_room() -> None:
    # Untempered, every seed collapses onto one room before the pillar; tempered, every seed ends in
    # the right one (on seeds 0-7 the untempered filter ends converged in the wrong one, weight 1.0, in 3).
    for seed in range(8):
        early, _, _ = rooms_replays(seed, tempering=False)
        assert early.summary()["posterior"]["state"] == "converged" and max(room_shares(early)) > 0.9
        _, final, truth = rooms_replays(seed, tempering=True)
        assert ends_in_the_right_room(final, truth), seed
