"""Kidnapped-robot recovery in simulation, against ground truth (augmented MCL, issue 6).

The whole comparison (both maps, several seeds, with and without the rule) is
`python -m localizer.experiments.kidnap --without`; this is one Wean drive of it.
"""

from __future__ import annotations

import pytest

from localizer.experiments.kidnap import run_kidnap
from localizer.experiments.sim_table import MAPS
from localizer.io.maps import load_map

from shared_data import DATA

pytestmark = pytest.mark.slow

KIDNAP_AT = 15.0
# Issue 6's definition of convergence, the test's own copy: position error under 0.25 m.
CONVERGED_M = 0.25


@pytest.fixture(scope="module")
def wean():
    return load_map(DATA / MAPS["wean"])


def test_the_filter_relocalizes_after_a_kidnap_and_only_with_recovery(wean, tmp_path):
    on = run_kidnap(wean, "wean", "some", 0, recovery=True, kidnap_at=KIDNAP_AT, duration=40.0, workdir=tmp_path / "on")
    assert on.error_before_m < CONVERGED_M  # tracking held up to the kidnap
    assert on.error_after_m > 5.0  # and the robot was carried far away
    assert on.recovered  # the error came back under 0.25 m and stayed there to the end ...
    assert on.recovery_s < 10.0  # ... within seconds of simulated driving
    assert on.position_rmse_m < 0.05
    assert on.injected > 0 and on.peak_particles > 5000  # the search drew KLD-sampling's larger cloud
    off = run_kidnap(wean, "wean", "some", 0, recovery=False, kidnap_at=KIDNAP_AT, duration=40.0, workdir=tmp_path / "off")
    assert off.error_before_m < CONVERGED_M
    assert not off.recovered and off.injected == 0
