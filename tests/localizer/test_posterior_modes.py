"""The posterior's modes in the summary: two identical rooms stay ambiguous, a difference converges."""

from __future__ import annotations

import numpy as np
import pytest
from drives import TWIN, drive_records, two_rooms

from localizer.convergence import Convergence
from localizer.core.config import FilterConfig
from localizer.core.se2 import compose
from localizer.replay import replay

def drive(start: np.ndarray, scans: int = 20) -> np.ndarray:
    """Poses (scans, 3): 5 still, then 4 cm and 0.02 rad a scan."""
    poses = [start]
    for k in range(1, scans):
        poses.append(compose(poses[-1], np.zeros(3) if k < 5 else np.array([0.04, 0.0, 0.02])))
    return np.array(poses)


@pytest.fixture(scope="module")
def config() -> FilterConfig:
    # The beam model with kept modes; a hit model wide against the initial cloud's spacing (~15 cm),
    # so that identical modes weigh alike: with a few centimetres the first update weighs them by
    # which initial particle fell nearest the truth (e^30 apart), and the summary would rightly
    # report that one. A filter small enough for a test, gates under a step.
    return FilterConfig(particles=2000, seed=3).updated({
        "beam.sigma_hit": 0.5, "beam.squash": 0.2, "ray_casting.threads": 1,
        "update.min_d": 0.03, "update.min_a": 0.03, "initial_particles_factor": 40.0,
    })  # fmt: skip


def test_two_identical_rooms_leave_two_modes_and_the_summary_says_ambiguous(config) -> None:
    map = two_rooms(pillar=False)
    truth = drive(np.array([1.2, 1.5, 0.3]))
    result = replay(map, drive_records(map, truth), config)
    posterior = result.summary()["posterior"]
    assert posterior["state"] == "ambiguous"
    modes = posterior["modes"]
    assert len(modes) >= 2
    end = truth[-1]
    candidates = [end, end + [TWIN, 0.0, 0.0]]
    # The two heaviest modes are the true pose and its twin in the other room, neither negligible.
    for mode in modes[:2]:
        nearest = min(np.hypot(*(np.array(mode["pose"][:2]) - c[:2])) for c in candidates)
        assert nearest < 0.15
        assert mode["weight"] > 0.1
    assert abs(modes[0]["pose"][0] - modes[1]["pose"][0]) == pytest.approx(TWIN, abs=0.1)
    assert modes[0]["weight"] + modes[1]["weight"] > 0.9
    # Per scan, the heaviest mode's weight: split from the first update to the last.
    per_scan = result.summary()["cluster_weight_per_scan"]
    assert len(per_scan) == len(truth) and max(per_scan[5:]) < 0.9
    assert "ambiguous between" in result.posterior.text()


def test_a_difference_between_the_rooms_converges_to_the_true_one(config) -> None:
    map = two_rooms(pillar=True)
    truth = drive(np.array([TWIN + 1.2, 1.5, 0.3]))  # in the room with the pillar, which it sees
    result = replay(map, drive_records(map, truth), config)
    posterior = result.summary()["posterior"]
    assert posterior["state"] == "converged"
    best = posterior["modes"][0]
    assert best["weight"] >= 0.9
    assert np.hypot(*(np.array(best["pose"][:2]) - truth[-1, :2])) < 0.15


def test_the_state_rule_on_made_up_clouds() -> None:
    rule = Convergence()
    rng = np.random.default_rng(0)
    blob = lambda x, n: np.column_stack([rng.normal(x, 0.05, n), rng.normal(0.0, 0.05, n), rng.normal(0.0, 0.02, n)])
    cells = (0.5, np.deg2rad(10.0))
    two = np.vstack([blob(0.0, 500), blob(5.0, 500)])
    halves = rule.posterior(two, np.ones(1000), cells)
    assert halves.state == "ambiguous" and [round(m.weight, 2) for m in halves.modes] == [0.5, 0.5]
    # 95 % in one place: converged, the light mode still listed.
    weights = np.r_[np.full(500, 0.95 / 500), np.full(500, 0.05 / 500)]
    one = rule.posterior(two, weights, cells)
    assert one.state == "converged" and len(one.modes) == 2 and one.modes[1].pose[0] == pytest.approx(5.0, abs=0.05)
    # A cloud spread over the map: no mode holds the weight, alone or with a few others.
    spread = np.column_stack([rng.uniform(0, 20, 1000), rng.uniform(0, 20, 1000), rng.uniform(-3, 3, 1000)])
    assert rule.posterior(spread, np.ones(1000), cells).state == "not converged"
