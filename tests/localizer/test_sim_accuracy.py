"""Issue 6's accuracy targets: the filter against simulated ground truth.

The whole table (both maps, 3 seeds, both modes) is `python -m localizer.experiments.sim_table`;
this is its lean slice for CI: on Wean one drive per noise level, tracking, plus one global run;
on the basement the drive whose estimate slipped along a corridor longer than a 20 m range cap.
"""

from __future__ import annotations

import pytest

from localizer.experiments.sim_table import MAPS, run_case
from localizer.core.grid_map import Map
from localizer.io.maps import load_map

from shared_data import DATA

pytestmark = pytest.mark.slow

# Issue 6's requirement, stated here so that loosening the package's table cannot loosen the test:
# noise level -> (position RMSE m, heading RMSE deg) after convergence, "under 5 cm and 1 degree
# for none and some, under 10 cm / 2 degrees for more".
TARGETS = {"none": (0.05, 1.0), "some": (0.05, 1.0), "more": (0.10, 2.0)}


@pytest.fixture(scope="module")
def maps() -> dict[str, Map]:
    return {}


@pytest.mark.parametrize(
    "map_name, noise, seed, mode, duration",
    [
        ("wean", "none", 0, "tracking", 30.0),
        ("wean", "some", 1, "tracking", 30.0),
        ("wean", "more", 2, "tracking", 30.0),
        ("wean", "some", 1, "global", 60.0),
        ("basement", "more", 2, "tracking", 60.0),
    ],
)
def test_error_after_convergence_meets_the_target(maps, tmp_path, map_name, noise, seed, mode, duration):
    if map_name not in maps:
        maps[map_name] = load_map(DATA / MAPS[map_name])
    row = run_case(maps[map_name], map_name, noise, seed, mode, duration=duration, workdir=tmp_path)
    position, heading = TARGETS[noise]
    assert row.converged
    assert row.position_rmse_m < position
    assert row.heading_rmse_deg < heading
