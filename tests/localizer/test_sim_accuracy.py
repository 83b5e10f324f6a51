"""Issue 6's accuracy targets: the filter against simulated ground truth.

The whole table (both maps, 3 seeds, both modes) is `python -m localizer.experiments.sim_table`;
this is its lean slice for CI: on Wean one drive per noise level, tracking, plus one global run;
on the basement the drive whose estimate slipped along a corridor longer than a 20 m range cap,
and the global starts of the likelihood field whose first full-likelihood scan collapsed the cloud
off the truth.
"""

from __future__ import annotations

import numpy as np
import pytest

from localizer.experiments.sim_table import MAPS, run_case, simulate_and_localize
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


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


@pytest.mark.parametrize("noise", ["none", "some", "more"])
def test_likelihood_field_global_start_settles_without_a_transient(maps, tmp_path, noise):
    # From 200,000 uniform particles, a first scan weighed by the full likelihood put all the
    # weight on the one initial particle that fitted best, 20-26 cm off along a corridor (the
    # particles within a degree of the true heading lie ~30 cm apart), and 5000 copies of it
    # drifted back only as fast as the motion noise spread them: 15-20 cm RMS over the first 5 s
    # after convergence, 5.1-6.2 cm over the drive. Tempering the spread cloud's updates keeps
    # it spread until the scans agree. Issue 14's target: under 5 cm and 1 degree in every run.
    if "basement" not in maps:
        maps["basement"] = load_map(DATA / MAPS["basement"])
    evaluation, _, _ = simulate_and_localize(
        maps["basement"], noise, 1, "global", filter_overrides={"sensor_model": "likelihood_field"}, workdir=tmp_path
    )
    first = evaluation.converged_index
    assert first is not None
    position, heading = evaluation.position_error[first:], evaluation.heading_error[first:]
    assert rms(position) < 0.05
    assert np.degrees(rms(heading)) < 1.0
    since = evaluation.times[first:] - evaluation.times[first]
    assert rms(position[since < 5.0]) < 0.10
