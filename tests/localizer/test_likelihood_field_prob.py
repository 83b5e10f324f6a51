"""``likelihood_field_prob``: the likelihood field with AMCL's beam skipping, as the filter's sensor model."""

from __future__ import annotations

import numpy as np
import pytest
import rangelib
from drives import drive_records, room_map, true_drive

from localizer.core.casters import RayCasting
from localizer.core.config import FilterConfig
from localizer.core.filter import ParticleFilter
from localizer.core.grid_map import Map
from localizer.core.sensors import SENSOR_MODELS
from localizer.core.sensors.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from localizer.core.sensors.likelihood_field_prob import LikelihoodFieldProbModel, LikelihoodFieldProbParams
from localizer.errors import LocalizerError
from localizer.replay import replay
from localizer.sim.simulator import SimulationConfig, simulate

ANGLES = np.linspace(-np.pi / 2, np.pi / 2, 91)
TRUTH = np.array([1.5, 3.0, 0.1])


def prob_model(map: Map, **params) -> LikelihoodFieldProbModel:
    return LikelihoodFieldProbModel(map, LikelihoodFieldProbParams(**params), max_range=8.0, ray_casting=RayCasting(threads=1))


def box_scan(map: Map) -> tuple[np.ndarray, np.ndarray]:
    """A scan from TRUTH with a 0.6 m box 1.5 m ahead that the map does not have, and the box's beams."""
    world = map.grid.occupied.copy()
    rows, cols, _ = map.cell_index(np.array([[3.0, 3.15]]))
    world[rows[0] - 6 : rows[0] + 6, cols[0] - 6 : cols[0] + 6] = True
    seen = rangelib.Bresenham(rangelib.OccupancyGrid(world, map.resolution, map.origin), 8.0)
    mapped = rangelib.Bresenham(map.grid, 8.0)
    ranges = seen.calc_range_repeat_angles(TRUTH[None, :], ANGLES)[0].astype(float)
    return ranges, ranges < mapped.calc_range_repeat_angles(TRUTH[None, :], ANGLES)[0] - 0.3


def tracking_cloud(n: int = 400, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.c_[TRUTH[:2] + rng.normal(0, 0.05, (n, 2)), TRUTH[2] + rng.normal(0, 0.02, n)]


def test_the_registry_builds_it_from_its_section_with_amcls_defaults():
    assert SENSOR_MODELS["likelihood_field_prob"].params is LikelihoodFieldProbParams
    config = FilterConfig.from_dict({"sensor_model": "likelihood_field_prob", "likelihood_field_prob": {"sigma_hit": 0.1}})
    p = config.sensor
    assert isinstance(p, LikelihoodFieldProbParams) and p.sigma_hit == 0.1 and p.max_dist == 2.0
    assert (p.do_beamskip, p.beam_skip_distance, p.beam_skip_threshold, p.beam_skip_error_threshold) == (True, 0.5, 0.3, 0.9)
    pf = ParticleFilter(room_map(), config, range_max=8.0)
    assert isinstance(pf.sensor_model, LikelihoodFieldProbModel) and isinstance(pf.sensor_model, LikelihoodFieldModel)


def test_the_box_beams_are_skipped_and_the_rest_weighed_as_by_the_likelihood_field():
    map = room_map()
    ranges, blocked = box_scan(map)
    assert 8 < blocked.sum() < 40
    cloud = tracking_cloud()
    model = prob_model(map)
    got = model.log_weights(cloud, ranges, ANGLES, np.zeros(3))
    assert model.skipped[blocked].all() and model.skipped.sum() <= blocked.sum() + 2
    used = int((ranges < 8.0).sum())  # max-range readings are no beams
    assert used < len(ANGLES) and model.beams_weighed == used - model.skipped.sum()
    plain = LikelihoodFieldModel(map, LikelihoodFieldParams(), max_range=8.0, ray_casting=RayCasting(threads=1))
    np.testing.assert_array_equal(got, plain.log_weights(cloud, np.where(model.skipped, np.nan, ranges), ANGLES, np.zeros(3)))
    # Off, it is the likelihood field on every beam.
    off = prob_model(map, do_beamskip=False)
    np.testing.assert_array_equal(off.log_weights(cloud, ranges, ANGLES, np.zeros(3)), plain.log_weights(cloud, ranges, ANGLES, np.zeros(3)))
    assert not off.skipped.any() and off.beams_weighed == used


def test_a_lost_cloud_keeps_every_beam():
    """A cloud nowhere near the robot explains few beams: over the error threshold, none is skipped."""
    map = room_map()
    ranges, _ = box_scan(map)
    lost = tracking_cloud() + [7.0, 1.0, 2.0]
    model = prob_model(map, beam_skip_error_threshold=0.5)
    weights = model.log_weights(lost, ranges, ANGLES, np.zeros(3))
    assert not model.skipped.any() and model.beams_weighed == (ranges < 8.0).sum()
    np.testing.assert_array_equal(weights, prob_model(map, do_beamskip=False).log_weights(lost, ranges, ANGLES, np.zeros(3)))
    # With the error threshold at 1 (no fallback unless every beam goes), most beams are dropped.
    strict = prob_model(map, beam_skip_error_threshold=1.0)
    strict.log_weights(lost, ranges, ANGLES, np.zeros(3))
    assert strict.skipped.sum() > len(ANGLES) / 2


@pytest.mark.parametrize(
    "bad",
    [
        {"beam_skip_distance": -0.1},
        {"beam_skip_distance": float("nan")},
        {"beam_skip_threshold": 1.5},
        {"beam_skip_threshold": float("nan")},
        {"beam_skip_error_threshold": -0.1},
        {"sigma_hit": -0.1},
    ],
)
def test_bad_parameters_are_clear_errors(bad):
    with pytest.raises(LocalizerError, match="likelihood_field_prob parameter"):
        LikelihoodFieldProbParams(**bad)


def test_the_recovery_rule_counts_the_beams_weighed(monkeypatch):
    map = room_map()
    ranges, _ = box_scan(map)
    config = FilterConfig(particles=400, seed=1, sensor_model="likelihood_field_prob").updated(
        {"recovery.alpha_slow": 0.001, "recovery.alpha_fast": 0.1, "scan.beams": 0, "ray_casting.threads": 1}
    )
    pf = ParticleFilter(map, config, range_max=8.0)
    pf.initialize_pose(TRUTH, np.diag([0.05, 0.05, 0.02]) ** 2)
    seen: list[int] = []
    monkeypatch.setattr(pf.recovery, "observe", lambda log_mean, beams, squash: seen.append(beams))
    pf.update(ranges, ANGLES, laser_pose=np.zeros(3))
    assert seen == [pf.sensor_model.beams_weighed] and seen[0] < len(ANGLES) - 8


def test_the_simulator_adds_unmapped_boxes_only_to_the_scans():
    map = room_map()
    base = SimulationConfig.with_noise("none", duration=10.0)
    clear, boxed = simulate(map, base, seed=3), simulate(map, SimulationConfig.with_noise("none", duration=10.0, obstacles=6), seed=3)
    np.testing.assert_array_equal(clear.truth, boxed.truth)
    np.testing.assert_array_equal(clear.odometry, boxed.odometry)
    shorter = boxed.ranges < clear.ranges - 1e-6
    assert shorter.any() and not (boxed.ranges > clear.ranges + 1e-6).any()
    assert (boxed.ranges > 0).all()  # the robot never drives into a box
    with pytest.raises(LocalizerError, match="obstacles"):
        simulate(map, SimulationConfig.with_noise("none", duration=10.0, obstacles=-1))


def test_it_tracks_the_room_drive():
    map, truth = room_map(), true_drive(60)
    config = FilterConfig(particles=1000, seed=2, sensor_model="likelihood_field_prob").updated(
        {"ray_casting.threads": 1, "scan.beams": 30, "update.min_d": 0.05, "update.min_a": 0.05}
    )
    result = replay(map, drive_records(map, truth), config, initial_pose=truth[0] + [0.2, -0.2, 0.1])
    assert result.converged
    assert np.hypot(*(result.poses[-20:, :2] - truth[-20:, :2]).T).max() < 0.1
