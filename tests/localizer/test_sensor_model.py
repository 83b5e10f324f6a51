"""The beam model table (issue 4's formulas) and per-particle log-weights through the fused kernel."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rangelib
from scipy.stats import norm

from localizer.errors import LocalizerError
from localizer.core.casters import RayCasting
from localizer.core.grid_map import Map
from localizer.core.se2 import compose
from localizer.core.sensors.beam import BeamModel, BeamParams, beam_model_table
from localizer.core.sensors.scan import ScanParams, select_beams


def reference_table(width, sigma, a_hit, a_short, a_max, a_rand, short="linear", lam=0.05):
    """The mixture written column by column with scipy's normal pdf (independent of the library's code)."""
    z_max = width - 1
    table = np.zeros((width, width))
    for d in range(width):
        hit = norm.pdf(np.arange(width), loc=d, scale=sigma)
        hit = hit / hit.sum()
        short_col = np.zeros(width)
        if d > 0:
            for z in range(d + 1):
                if short == "linear":
                    short_col[z] = 2.0 / d * (1.0 - z / d)
                else:
                    short_col[z] = lam * math.exp(-lam * z) / (1.0 - math.exp(-lam * d))
        max_col = np.zeros(width)
        max_col[z_max] = 1.0
        rand_col = np.full(width, 1.0 / z_max)
        column = a_hit * hit + a_short * short_col + a_max * max_col + a_rand * rand_col
        table[:, d] = column / column.sum()
    return table


@pytest.mark.parametrize(
    "args",
    [
        (201, 8.0, 0.74, 0.07, 0.07, 0.12),
        (51, 3.0, 0.5, 0.2, 0.1, 0.2),
        (2, 1.0, 1.0, 0.0, 0.0, 0.0),
    ],
)
def test_linear_table_matches_reference(args):
    table = beam_model_table(*args)
    np.testing.assert_allclose(table, reference_table(*args), rtol=0, atol=1e-12)
    np.testing.assert_allclose(table.sum(axis=0), 1.0, rtol=0, atol=1e-12)


def test_defaults_are_the_mit_table():
    # The MIT RSS lab's table: 201 cells, sigma 8 cells, weights 0.74 / 0.07 / 0.07 / 0.12, linear short.
    np.testing.assert_allclose(beam_model_table(), reference_table(201, 8.0, 0.74, 0.07, 0.07, 0.12), rtol=0, atol=1e-12)


def test_every_mixture_weight_weighs_its_own_component():
    # Unequal short and max weights: a table that swapped two components would not match.
    args = (41, 2.0, 0.4, 0.3, 0.2, 0.1)
    np.testing.assert_allclose(beam_model_table(*args), reference_table(*args), rtol=0, atol=1e-12)


def test_exponential_short_model_matches_reference():
    table = beam_model_table(101, 5.0, 0.7, 0.1, 0.05, 0.15, short_model="exponential", lambda_short=0.08)
    expected = reference_table(101, 5.0, 0.7, 0.1, 0.05, 0.15, short="exponential", lam=0.08)
    np.testing.assert_allclose(table, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(table.sum(axis=0), 1.0, rtol=0, atol=1e-12)
    assert not np.allclose(table, beam_model_table(101, 5.0, 0.7, 0.1, 0.05, 0.15))


@pytest.mark.parametrize(
    "kwargs",
    [{"width": 1}, {"sigma_hit": 0.0}, {"alpha_hit": -0.1}, {"alpha_hit": 0, "alpha_short": 0, "alpha_max": 0, "alpha_rand": 0},
     {"short_model": "quadratic"}, {"short_model": "exponential", "lambda_short": 0.0}],
)
def test_bad_table_parameters(kwargs):
    with pytest.raises(LocalizerError):
        beam_model_table(**kwargs)


def test_beam_selection():
    ranges = np.arange(10.0)
    angles = np.linspace(-1.0, 1.0, 10)
    r, a = select_beams(ranges, angles, 4, "stride")  # k = ceil(10 / 4) = 3
    np.testing.assert_array_equal(r, [0, 3, 6, 9])
    r, a = select_beams(ranges, angles, 4, "even")
    np.testing.assert_array_equal(r, [0, 3, 6, 9])
    np.testing.assert_array_equal(a, angles[[0, 3, 6, 9]])
    r, a = select_beams(ranges, angles, 5, "interpolate")  # ranges are linear in angle here
    np.testing.assert_allclose(a, np.linspace(-1.0, 1.0, 5))
    np.testing.assert_allclose(r, np.linspace(0.0, 9.0, 5))
    r, a = select_beams(ranges, angles, 0, "even")
    np.testing.assert_array_equal(r, ranges)
    with pytest.raises(LocalizerError):
        select_beams(ranges, angles[:-1], 4)
    with pytest.raises(LocalizerError):
        select_beams(ranges, angles, 4, "random")


@pytest.fixture(scope="module")
def box_map() -> Map:
    occupied = np.zeros((60, 80), bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    occupied[20:30, 30:35] = True
    return Map.from_occupancy(occupied, 0.1, (-1.0, 2.0, 0.4))


def beam_model(map: Map, max_range: float, caster=None, **params) -> BeamModel:
    """The beam model on ``map`` with some parameters changed, ray casting on one thread."""
    return BeamModel(map, BeamParams(**params), max_range=max_range, ray_casting=RayCasting("bl", threads=1), caster=caster)


def test_weights_match_numpy_evaluation(box_map):
    caster = rangelib.Bresenham(box_map.grid, 6.0)
    model = beam_model(box_map, 6.0, caster, squash=0.5, table_width=201, metres_per_cell=0.0)
    rng = np.random.default_rng(3)
    poses = np.c_[rng.uniform(0.5, 5.0, 50), rng.uniform(3.0, 6.5, 50), rng.uniform(-np.pi, np.pi, 50)]
    angles = np.linspace(-2.0, 2.0, 31)
    observed = rng.uniform(0.0, 7.0, 31)
    observed[5] = np.nan  # skipped
    mount = np.array([0.25, 0.05, 0.1])

    laser = compose(poses, mount)
    expected_d = caster.calc_range_repeat_angles(laser, angles)
    d = np.clip(np.round(expected_d / box_map.resolution), 0, 200).astype(int)
    z = np.clip(np.round(observed / box_map.resolution), 0, 200)
    keep = np.isfinite(observed)
    log_table = np.log(model.table)
    expected = 0.5 * log_table[z[keep].astype(int)[None, :], d[:, keep]].sum(axis=1)
    np.testing.assert_allclose(model.log_weights(poses, observed, angles, mount), expected, rtol=1e-9)


def test_max_range_readings_kept_or_dropped(box_map):
    rng = np.random.default_rng(4)
    poses = np.c_[rng.uniform(0.5, 5.0, 20), rng.uniform(3.0, 6.5, 20), rng.uniform(-np.pi, np.pi, 20)]
    angles = np.linspace(-1.5, 1.5, 12)
    observed = rng.uniform(0.5, 3.0, 12)
    observed[[2, 7]] = 5.0  # at max range
    model = beam_model(box_map, 5.0, rangelib.RayMarching(box_map.grid, 5.0))
    mount = np.zeros(3)
    kept = model.log_weights(poses, *ScanParams(beams=0).select(observed, angles, 0.0, 5.0), mount)
    dropped = model.log_weights(poses, *ScanParams(beams=0, drop_max_range=True).select(observed, angles, 0.0, 5.0), mount)
    without = np.delete(np.arange(12), [2, 7])
    np.testing.assert_allclose(dropped, model.log_weights(poses, observed[without], angles[without], mount))
    assert not np.allclose(kept, dropped)


def test_readings_below_range_min_are_no_readings():
    ranges, angles = np.array([0.05, 1.0, 0.2, 3.0]), np.linspace(-1, 1, 4)
    observed, _ = ScanParams(beams=0).select(ranges, angles, 0.1, 10.0)
    np.testing.assert_array_equal(observed, [np.nan, 1.0, 0.2, 3.0])


def test_a_table_that_does_not_reach_the_max_range_is_refused(box_map):
    with pytest.raises(LocalizerError, match="beam table reaches 10 m .* max range is 20 m"):
        beam_model(box_map, 20.0, table_width=101, metres_per_cell=0.1)
    assert beam_model(box_map, 10.0, table_width=101, metres_per_cell=0.1).table.shape == (101, 101)


def test_truth_scores_best(box_map):
    """A pose's own scan scores it above poses a few cells away."""
    caster = rangelib.Bresenham(box_map.grid, 8.0)
    model = beam_model(box_map, 8.0, caster)
    truth = np.array([2.0, 4.0, 0.3])
    angles = np.linspace(-np.pi, np.pi, 180, endpoint=False)
    scan = caster.calc_range_repeat_angles(truth[None], angles)[0]
    observed, beam_angles = ScanParams(beams=30).select(scan, angles, 0.0, 8.0)
    others = truth + np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, -0.3, 0.0], [0.0, 0.0, 0.2]])
    w = model.log_weights(others, observed, beam_angles, np.zeros(3))
    assert np.argmax(w) == 0
    # With the laser 0.3 m ahead of the robot centre, the centre 0.3 m behind the truth fits best.
    behind = np.vstack([others, truth - [0.3 * np.cos(0.3), 0.3 * np.sin(0.3), 0.0]])
    shifted = model.log_weights(behind, observed, beam_angles, np.array([0.3, 0.0, 0.0]))
    assert np.argmax(shifted) == len(behind) - 1


def test_the_model_tabulates_its_own_parameters(box_map):
    # Every mixture weight distinct, the exponential short model: each parameter reaches the table
    # in its own place (reference: the scipy table above).
    # Metres in the parameters, table cells of 0.1 m in the reference: sigma 2.5 cells, lambda 0.2 per cell.
    params = dict(table_width=61, sigma_hit=0.25, alpha_hit=0.5, alpha_short=0.25, alpha_max=0.15, alpha_rand=0.1,
                  short_model="exponential", lambda_short=2.0, metres_per_cell=0.1)
    model = beam_model(box_map, 6.0, **params)
    np.testing.assert_allclose(model.table, reference_table(61, 2.5, 0.5, 0.25, 0.15, 0.1, "exponential", 0.2), atol=1e-12)


def test_the_table_reaches_the_max_range_when_a_max_reading_rounds_into_its_last_cell(box_map):
    # 11 cells of 1 m reach 10 m: a reading of 10.4 m rounds to cell 10 (z_max), one of 10.6 m to
    # cell 11, off the table.
    assert beam_model(box_map, 10.4, table_width=11, metres_per_cell=1.0).table.shape == (11, 11)
    with pytest.raises(LocalizerError, match="beam table reaches 10 m"):
        beam_model(box_map, 10.6, table_width=11, metres_per_cell=1.0)


@pytest.mark.parametrize("bad", [{"sigma_hit": -0.1}, {"table_width": 1}, {"lambda_short": 0.0}, {"squash": 0.0},
                                 {"metres_per_cell": -0.1}, {"alpha_hit": -0.1}, {"short_model": "cubic"},
                                 {"alpha_hit": 0.0, "alpha_short": 0.0, "alpha_max": 0.0, "alpha_rand": 0.0}])
def test_bad_beam_parameters_are_refused_when_configured(bad):
    # Refused by the parameters themselves, before any table is built: the message names the key.
    with pytest.raises(LocalizerError, match=next(iter(bad)).split("_")[0]):
        BeamParams(**bad)


def test_the_range_cap_is_the_override_or_the_lasers():
    assert ScanParams(max_range=20.0).range_cap(81.83) == 20.0  # AMCL's laser_max_range
    assert ScanParams().range_cap(81.83) == 81.83  # 0: the laser's own
    for bad in (np.inf, 0.0, np.nan):
        with pytest.raises(LocalizerError, match="range_max must be finite"):
            ScanParams().range_cap(bad)
