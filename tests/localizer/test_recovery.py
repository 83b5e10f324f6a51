"""Augmented MCL's recovery rule: the likelihood averages and the injection probability."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.core.recovery import RecoveryParams, RecoveryRule

SQUASH = 0.5
BEAMS = 60


def observe(rule: RecoveryRule, per_beam: float, times: int = 1) -> None:
    """Feed ``times`` scans whose per-beam likelihood is ``per_beam`` (as the filter reports them)."""
    for _ in range(times):
        rule.observe(SQUASH * BEAMS * np.log(per_beam), BEAMS, SQUASH)


def test_no_injection_while_the_fit_is_steady():
    rule = RecoveryRule(RecoveryParams(0.001, 0.1))
    assert rule.injection_probability == 0.0  # nothing seen yet
    observe(rule, 0.04, 200)
    assert rule.w_slow == pytest.approx(0.04) and rule.w_fast == pytest.approx(0.04)
    assert rule.injection_probability == 0.0


def test_injection_rises_as_the_likelihood_drops_and_stops_when_it_returns():
    rule = RecoveryRule(RecoveryParams(0.001, 0.1))
    observe(rule, 0.04, 100)
    probabilities = []
    for _ in range(20):  # kidnapped: each reading half as likely
        observe(rule, 0.02)
        probabilities.append(rule.injection_probability)
    assert probabilities[0] > 0.0
    assert np.all(np.diff(probabilities) > 0)
    # The fast average nears 0.02, the slow one stays near 0.04: the book's 1 - w_fast / w_slow.
    assert probabilities[-1] == pytest.approx(1 - rule.w_fast / rule.w_slow)
    assert 0.35 < probabilities[-1] < 0.5
    observe(rule, 0.04, 50)  # re-localized
    assert rule.injection_probability == 0.0


def test_a_better_fit_than_usual_injects_nothing():
    rule = RecoveryRule(RecoveryParams(0.001, 0.1))
    observe(rule, 0.02, 50)
    observe(rule, 0.04, 20)
    assert rule.w_fast > rule.w_slow and rule.injection_probability == 0.0


def test_the_scale_is_per_beam_and_without_the_squash():
    # The same per-beam drop gives the same probability whatever the beam count and squash:
    # the filter's log scan likelihoods differ by a factor of 6 between these two.
    results = []
    for beams, squash in ((30, 1.0), (180, 0.1)):
        rule = RecoveryRule(RecoveryParams(0.01, 0.2))
        for per_beam in [0.05] * 50 + [0.01] * 5:
            rule.observe(squash * beams * np.log(per_beam), beams, squash)
        results.append(rule.injection_probability)
    assert results[0] == pytest.approx(results[1])
    assert 0.4 < results[0] < 1.0
    # A scan likelihood of e^-3000 neither underflows nor counts for more than its beams say.
    rule = RecoveryRule(RecoveryParams(0.01, 0.2))
    rule.observe(-3000.0, 1000, 1.0)
    assert rule.w_slow == pytest.approx(np.exp(-3.0))


def test_scans_without_readings_are_ignored_and_disabled_rules_never_inject():
    rule = RecoveryRule(RecoveryParams(0.001, 0.1))
    observe(rule, 0.04, 10)
    rule.observe(-np.inf, BEAMS, SQUASH)
    rule.observe(-5.0, 0, SQUASH)
    assert rule.w_fast == pytest.approx(0.04)
    for alphas in ((0.0, 0.0), (0.0, 0.1), (0.1, 0.1), (0.2, 0.1)):
        off = RecoveryRule(RecoveryParams(*alphas))
        observe(off, 0.04, 10)
        observe(off, 0.001, 10)
        assert not off.enabled and off.injection_probability == 0.0
