"""Issue 6's accuracy targets on the Wean map: the filter against simulated ground truth.

The whole table (both maps, 3 seeds, both modes) is `python -m localizer.experiments.sim_table`;
this is its lean slice for CI: one drive per noise level, tracking, plus one global run.
"""

from __future__ import annotations

import pytest

from localizer.experiments.sim_table import MAPS, THRESHOLDS, run_case
from localizer.maps import load_map

from maps_for_tests import DATA

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def wean():
    return load_map(DATA / MAPS["wean"])


@pytest.mark.parametrize(
    "noise, seed, mode, duration",
    [("none", 0, "tracking", 30.0), ("some", 1, "tracking", 30.0), ("more", 2, "tracking", 30.0), ("some", 1, "global", 60.0)],
)
def test_error_after_convergence_meets_the_target(wean, tmp_path, noise, seed, mode, duration):
    row = run_case(wean, "wean", noise, seed, mode, duration=duration, workdir=tmp_path)
    position, heading = THRESHOLDS[noise]
    assert row.converged
    assert row.position_rmse_m < position
    assert row.heading_rmse_deg < heading
