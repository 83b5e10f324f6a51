"""The likelihood field as the filter's sensor model: the registry, its world, its known limits."""

from __future__ import annotations

import json

import numpy as np
import pytest
import rangelib
from drives import drive_records, room_map, true_drive, write_drive
from lf_levels import assert_within_levels, half_level, surface_distance
from lf_levels import log_p as lf_log_p
from PIL import Image

from localizer.cli import main
from localizer.core.casters import RayCasting
from localizer.core.config import FilterConfig
from localizer.core.filter import ParticleFilter
from localizer.core.grid_map import Map
from localizer.core.se2 import compose
from localizer.core.sensors import SENSOR_MODELS
from localizer.core.sensors.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from localizer.errors import LocalizerError
from localizer.replay import replay

LF = FilterConfig(particles=1000, seed=2, sensor_model="likelihood_field").updated({
    "ray_casting.threads": 1, "scan.beams": 30, "update.min_d": 0.05, "update.min_a": 0.05,
})  # fmt: skip


def model(map: Map, max_range: float = 10.0, **params) -> LikelihoodFieldModel:
    return LikelihoodFieldModel(map, LikelihoodFieldParams(**params), max_range=max_range, ray_casting=RayCasting(threads=1))


def numpy_weights(map: Map, poses, ranges, angles, mount, p: LikelihoodFieldParams, max_range: float) -> np.ndarray:
    """The formula, from scipy's distance transform to the surface of what rays stop at."""
    distance = surface_distance(map.grid.occupied) * map.resolution
    keep = np.isfinite(ranges) & (ranges < max_range)
    laser = compose(poses, mount)
    beam = laser[:, 2:3] + angles[keep]
    x = laser[:, :1] + ranges[keep] * np.cos(beam)
    y = laser[:, 1:2] + ranges[keep] * np.sin(beam)
    rows, cols, inside = map.cell_index(np.c_[x.ravel(), y.ravel()])
    d = np.where(inside, np.minimum(distance[rows, cols], p.max_dist), p.max_dist).reshape(x.shape)
    gauss = np.exp(-0.5 * (d / p.sigma_hit) ** 2) / (np.sqrt(2 * np.pi) * p.sigma_hit)
    return p.squash * np.log(p.z_hit * gauss + p.z_rand / max_range).sum(axis=1)


def test_the_registry_builds_it_from_its_section():
    assert SENSOR_MODELS["likelihood_field"].params is LikelihoodFieldParams
    config = FilterConfig.from_dict({"sensor_model": "likelihood_field", "likelihood_field": {"sigma_hit": 0.1}})
    assert config.sensor == LikelihoodFieldParams(sigma_hit=0.1)
    pf = ParticleFilter(room_map(), config, range_max=8.0)
    assert isinstance(pf.sensor_model, LikelihoodFieldModel) and pf.sensor_model.field.max_dist == 2.0


def test_weights_are_the_formula_on_the_surface_of_what_rays_stop_at():
    map = room_map()
    rng = np.random.default_rng(4)
    poses = np.c_[rng.uniform(-1.5, 11.5, 200), rng.uniform(-1.5, 7.5, 200), rng.uniform(-np.pi, np.pi, 200)]
    angles = np.linspace(-2.0, 2.0, 41)
    ranges = rng.uniform(0.0, 9.0, 41)
    ranges[[3, 9]] = np.nan  # no reading
    ranges[5] = 10.0  # at the cap: skipped
    mount = np.array([0.2, -0.05, 0.1])
    params = LikelihoodFieldParams(sigma_hit=0.15, z_hit=0.8, z_rand=0.2, max_dist=1.0, squash=0.5)
    got = model(map, 10.0, **vars(params)).log_weights(poses, ranges, angles, mount)
    expected = numpy_weights(map, poses, ranges, angles, mount, params, 10.0)
    model_params = dict(sigma_hit=0.15, z_hit=0.8, z_rand=0.2, range_max=10.0)
    assert_within_levels(got, expected, ranges, params.max_dist, squash=params.squash, **model_params)


def test_an_endpoint_deep_inside_a_solid_block_is_no_hit():
    """A field of every obstacle cell scores an endpoint anywhere in a filled region as a hit."""
    occupied = np.zeros((100, 100), bool)
    occupied[20:80, 40:90] = True  # a solid block 3 m deep
    map = Map.from_occupancy(occupied, 0.05)
    lf = model(map, 10.0, sigma_hit=0.2, squash=1.0)
    pose = np.array([[1.0, 2.5, 0.0]])  # facing the block's face at x = 2.0
    surface, deep = (lf.log_weights(pose, np.array([r]), np.zeros(1), np.zeros(3))[0] for r in (1.0, 2.5))
    p = lf.params

    def log_p(d: float) -> float:
        return float(np.log(p.z_hit * np.exp(-0.5 * (d / p.sigma_hit) ** 2) / (np.sqrt(2 * np.pi) * p.sigma_hit) + p.z_rand / 10.0))

    level = half_level(p.max_dist, sigma_hit=p.sigma_hit, z_hit=p.z_hit, z_rand=p.z_rand, range_max=10.0)
    assert surface == pytest.approx(log_p(0.025), abs=level)  # x = 2.0: a face cell, half a cell deep
    # At x = 3.5 the endpoint's cell (centre 3.525, 2.525) is 0.975 m from the nearest face (the
    # far one, x = 4.5), not 0 as from the cell it lies in.
    assert deep == pytest.approx(log_p(0.975), abs=level) and deep < surface - 5


def test_bad_parameters_are_clear_errors():
    for bad in ({"sigma_hit": -0.1}, {"max_dist": -1.0}, {"z_hit": 0.0, "z_rand": 0.0}, {"squash": 0.0}):
        with pytest.raises(LocalizerError, match="likelihood_field parameter"):
            LikelihoodFieldParams(**bad)
    with pytest.raises(LocalizerError, match="cannot build the likelihood field"):
        model(room_map(), max_dist=100.0)  # 2000 cells: over the field's 255-cell cap


@pytest.mark.parametrize("mode", ["tracking", "global"])
def test_it_localizes_the_room_drive(mode):
    map, truth = room_map(), true_drive(60)
    config = LF if mode == "tracking" else LF.updated({"particles": 4000})
    result = replay(map, drive_records(map, truth), config, initial_pose=truth[0] + [0.2, -0.2, 0.1] if mode == "tracking" else None)
    assert result.converged
    error = np.hypot(*(result.poses[-20:, :2] - truth[-20:, :2]).T)
    assert error.max() < 0.1


@pytest.mark.parametrize("sensor_model", ["beam", "likelihood_field"])
def test_a_cloud_started_in_unknown_space_stays_a_valid_distribution(sensor_model):
    """Particles in cells rays cannot cross (Beluga's beam model collapsed there): finite weights."""
    map = room_map()
    unknown = np.zeros(map.shape, bool)
    unknown[10:40, 150:200] = True
    walled = Map.from_occupancy(map.occupied, map.resolution, map.origin, unknown=unknown)
    pf = ParticleFilter(walled, LF.updated({"sensor_model": sensor_model, "resampling.threshold": 0.0}), range_max=8.0)
    inside = walled.cell_to_world(np.array([[175.0, 25.0]]))[0]
    pf.initialize_pose(np.r_[inside, 0.0], np.diag([0.2, 0.2, 1.0]) ** 2)
    angles = np.linspace(-np.pi / 2, np.pi / 2, 30)
    scan = rangelib.Bresenham(walled.grid, 8.0).calc_range_repeat_angles(np.array([[2.0, 3.0, 0.1]]), angles)[0]
    pf.update(scan, angles, laser_pose=np.zeros(3))
    assert pf.weight_resets == 0 and np.isfinite(pf.weights).all() and pf.weights.sum() == pytest.approx(1.0)
    assert pf.ess > 1.0


def test_the_sensor_model_flag_selects_the_model(tmp_path):
    """``localizer run --sensor-model likelihood_field`` on the room drive: recorded and localized."""
    room, truth = write_drive(tmp_path / "drive.log", scans=40)
    Image.fromarray(np.where(np.flipud(room.occupied), 0, 255).astype(np.uint8)).save(tmp_path / "room.png")
    argv = ["run", "--map", str(tmp_path / "room.png"), "--resolution", "0.05", "--origin", "-1", "-1", "0",
            "--log", str(tmp_path / "drive.log"), "--out", str(tmp_path / "out"), "--sensor-model", "likelihood_field",
            "--initial-pose", "1.5", "3.0", "0.1", "--particles", "500", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["sensor_model"] == "likelihood_field" and summary["parameters"]["sensor_model"] == "likelihood_field"
    assert np.hypot(*(np.array(summary["final_estimate"]["pose"][:2]) - truth[-1, :2])) < 0.15


def test_an_endpoint_in_unknown_space_is_far_only_with_unknown_is_far():
    """Non-blocking unknown cells next to a wall: by its distance (AMCL) or max_dist away."""
    occupied = np.zeros((40, 100), bool)
    occupied[:, 60] = True  # a wall at x = 3.0-3.05
    unknown = np.zeros_like(occupied)
    unknown[:, 50:60] = True  # the 0.5 m before it unknown
    map = Map.from_occupancy(occupied, 0.05, unknown=unknown, unknown_blocks=False)
    pose, angles = np.array([[1.0, 1.0, 0.0]]), np.zeros(1)
    ranges = np.array([1.91])  # the endpoint at x = 2.91 (cell 58), 0.1 m before the wall, in unknown space
    fixed = dict(sigma_hit=0.2, squash=1.0)  # stated here: the default hit width follows the map
    near = model(map, 10.0, **fixed).log_weights(pose, ranges, angles, np.zeros(3))[0]
    far = model(map, 10.0, unknown_is_far=True, **fixed).log_weights(pose, ranges, angles, np.zeros(3))[0]
    p = LikelihoodFieldParams(**fixed)
    terms = dict(sigma_hit=p.sigma_hit, z_hit=p.z_hit, z_rand=p.z_rand, range_max=10.0)
    bound = half_level(p.max_dist, **terms)  # the kernel's quantization of log p, one beam

    # The endpoint's cell (centre x 2.925) is 0.075 m from the wall's face (x = 3.0).
    assert near == pytest.approx(float(lf_log_p(0.075, **terms)), abs=bound)
    assert far == pytest.approx(float(lf_log_p(p.max_dist, **terms)), abs=bound)
