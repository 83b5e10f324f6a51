"""The batched API shared by every method: shapes, dtypes, out=, threads, bad input."""

import numpy as np
import pytest

import rangelib
from rangelib.reference import reference_ranges

from shared_data import CDDT_MAPS, EXACT_METHODS, image_grid, random_poses



@pytest.fixture(scope="module")
def basement():
    return image_grid(CDDT_MAPS / "basement_hallways_5cm.png", 0.05)


@pytest.fixture(params=EXACT_METHODS, ids=lambda m: m.__name__)
def method(request, basement):
    return request.param(basement, 25.0)


def test_grid_properties_and_conversions():
    occ = np.zeros((3, 5), np.uint8)
    occ[1, 4] = 7
    grid = rangelib.OccupancyGrid(np.asfortranarray(occ), resolution=0.5, origin=(1.0, -2.0, np.pi / 2))
    assert grid.shape == (3, 5) and grid.resolution == 0.5 and grid.origin == (1.0, -2.0, np.pi / 2)
    assert grid.occupied.dtype == bool and grid.occupied[1, 4] and grid.occupied.sum() == 1
    # Grid +x is world +y: the centre of cell (row 1, col 4) is 2.25 m along world y, 0.75 m along -x.
    np.testing.assert_allclose(grid.cell_to_world(np.array([4.5, 1.5])), [1.0 - 0.75, -2.0 + 2.25], atol=1e-12)
    pts = np.random.default_rng(0).normal(size=(10, 2))
    np.testing.assert_allclose(grid.cell_to_world(grid.world_to_cell(pts)), pts, atol=1e-12)


@pytest.mark.parametrize(
    "occupied, error",
    [(np.zeros((0, 4), bool), ValueError), (np.zeros(5, bool), ValueError), (np.zeros((2, 2, 2), bool), ValueError),
     (np.zeros((2, 2)), TypeError), (np.array([["a"]]), TypeError)],
)
def test_bad_grids_are_refused(occupied, error):
    with pytest.raises(error, match="occupied"):
        rangelib.OccupancyGrid(occupied)


@pytest.mark.parametrize("resolution", [0.0, -1.0, np.nan, np.inf])
def test_bad_resolution_is_refused(resolution):
    with pytest.raises(ValueError, match="resolution"):
        rangelib.OccupancyGrid(np.zeros((2, 2), bool), resolution)


@pytest.mark.parametrize("cls", EXACT_METHODS)
@pytest.mark.parametrize("max_range", [0.0, -1.0, np.nan, np.inf])
def test_bad_max_range_is_refused(cls, max_range):
    with pytest.raises(ValueError, match="max_range"):
        cls(rangelib.OccupancyGrid(np.zeros((2, 2), bool)), max_range)


def test_tiny_and_degenerate_grids_work():
    for occ in (np.zeros((1, 1), bool), np.ones((1, 1), bool), np.ones((4, 9), bool), np.zeros((9, 4), bool)):
        grid = rangelib.OccupancyGrid(occ, 0.1)
        for cls in EXACT_METHODS:
            poses = random_poses(grid, 200, np.random.default_rng(1), margin=2.0)
            r = cls(grid, 3.0).calc_range_many(poses)
            # Exact casters: the numpy reference's ranges (float32 of metres), not only within [0, max].
            np.testing.assert_allclose(r, reference_ranges(grid, 3.0, poses), rtol=0, atol=1e-5)
            if not occ.any():
                assert np.all(r == np.float32(3.0))


def test_batched_calls_agree_with_single_calls(method, basement):
    poses = random_poses(basement, 300, np.random.default_rng(2))
    many = method.calc_range_many(poses)
    single = np.array([method.calc_range(*p) for p in poses], np.float32)
    np.testing.assert_array_equal(many, single)
    angles = np.linspace(-1.5, 1.5, 7)
    fan = method.calc_range_repeat_angles(poses, angles)
    rotated = np.repeat(poses, 7, axis=0)
    rotated[:, 2] += np.tile(angles, 300)
    np.testing.assert_allclose(fan.ravel(), method.calc_range_many(rotated), atol=1e-4)


def test_dtypes_and_out(method, basement):
    poses = random_poses(basement, 1000, np.random.default_rng(3))
    r32 = method.calc_range_many(poses)
    assert r32.dtype == np.float32 and r32.shape == (1000,)
    np.testing.assert_array_equal(method.calc_range_many(poses.astype(np.float32)), method.calc_range_many(poses.astype(np.float32).astype(float)))
    out = np.empty(1000)
    assert method.calc_range_many(poses, out=out) is out
    np.testing.assert_allclose(out, r32, rtol=1e-6)
    out2 = np.empty((1000, 3), np.float32)
    assert method.calc_range_repeat_angles(poses, [0, 1, 2], out=out2) is out2
    strided = np.asfortranarray(poses)
    np.testing.assert_array_equal(method.calc_range_many(strided), r32)
    assert method.calc_range_many(np.empty((0, 3))).shape == (0,)
    assert method.calc_range_repeat_angles(poses, np.empty(0)).shape == (1000, 0)


@pytest.mark.parametrize(
    "call, error, name",
    [
        (lambda m: m.calc_range_many(np.zeros((4, 2))), ValueError, "poses"),
        (lambda m: m.calc_range_many(np.zeros(3)), ValueError, "poses"),
        (lambda m: m.calc_range_many(np.array([["a", "b", "c"]])), TypeError, "poses"),
        (lambda m: m.calc_range_many(np.zeros((4, 3)), out=np.zeros(5)), ValueError, "out"),
        (lambda m: m.calc_range_many(np.zeros((4, 3)), out=np.zeros(4, np.int32)), TypeError, "out"),
        (lambda m: m.calc_range_many(np.zeros((4, 3)), out=np.zeros(8)[::2]), ValueError, "out"),
        (lambda m: m.calc_range_many(np.zeros((4, 3)), threads=-1), ValueError, "threads"),
        (lambda m: m.calc_range_repeat_angles(np.zeros((4, 3)), np.zeros((2, 2))), ValueError, "angles"),
        (lambda m: m.eval_sensor_model(np.zeros((4, 3)), np.zeros(3), np.zeros(2), np.ones((5, 5))), ValueError, "observed"),
        (lambda m: m.eval_sensor_model(np.zeros((4, 3)), np.zeros(3), np.zeros(3), np.ones((5, 4))), ValueError, "table"),
        (lambda m: m.eval_sensor_model(np.zeros((4, 3)), np.zeros(3), np.zeros(3), -np.ones((5, 5))), ValueError, "table"),
        (lambda m: m.eval_sensor_model(np.zeros((4, 3)), np.zeros(3), np.zeros(3), np.full((5, 5), np.nan)), ValueError, "table"),
        (lambda m: m.eval_sensor_model(np.zeros((4, 3)), np.zeros(3), np.zeros(3), "table"), TypeError, "table"),
        (lambda m: m.eval_sensor_model(np.zeros((4, 3)), np.zeros(3), np.zeros(3), np.ones((5, 5)), squash=0), ValueError, "squash"),
        (lambda m: m.eval_sensor_model(np.zeros((4, 3)), np.zeros(3), np.zeros(3), np.ones((5, 5)), metres_per_cell=-1), ValueError, "metres_per_cell"),
    ],
)
def test_bad_arguments_name_the_argument(method, call, error, name):
    with pytest.raises(error, match=name):
        call(method)


@pytest.mark.parametrize(
    "table, error",
    [(np.ones((5, 4)), ValueError), (np.ones((0, 0)), ValueError), (np.ones(5), ValueError),
     (-np.ones((3, 3)), ValueError), (np.full((3, 3), np.inf), ValueError), ("table", TypeError)],
)
def test_a_sensor_table_refuses_what_is_not_a_table_of_likelihoods(table, error):
    with pytest.raises(error, match="table"):
        rangelib.SensorTable(table)


def test_a_sensor_table_keeps_no_reference_to_its_array(method):
    """It copies (as logs) what it is given: changing the array afterwards changes nothing."""
    table = np.random.default_rng(3).uniform(0.1, 1.0, (30, 30))
    prepared = rangelib.SensorTable(table)
    assert prepared.size == 30
    poses, angles, observed = np.array([[10.0, 10.0, 0.3]]), np.linspace(-1, 1, 5), np.full(5, 0.6)
    before = method.eval_sensor_model(poses, angles, observed, prepared, log=True)
    table[:] = 1.0
    np.testing.assert_array_equal(method.eval_sensor_model(poses, angles, observed, prepared, log=True), before)
    assert method.eval_sensor_model(poses, angles, observed, table, log=True)[0] == 0.0


def test_extreme_queries_never_crash(method):
    huge = rangelib.Bresenham(method.grid, 1e12)  # huge max range
    poses = np.array([[1e300, -1e300, 0.3], [-1e9, 20.0, 0.0], [30.0, 1e9, -np.pi / 2], [30.0, 30.0, 1e12],
                      [np.nan, 0, 0], [0, np.inf, 0], [0, 0, -np.inf]])
    for m in (method, huge):
        r = m.calc_range_many(poses)
        assert np.isnan(r[4:]).all() and np.isfinite(r[:4]).all()
    # Far outside heading away: max range; far outside heading in: enters and hits something.
    assert huge.calc_range(-1e9, 20.0, np.pi) == pytest.approx(1e12)
    assert 1e9 - 1 < huge.calc_range(-1e9, 20.0, 0.0) < 1e9 + 61


def test_threads_do_not_change_results(method, basement):
    poses = random_poses(basement, 5000, np.random.default_rng(4))
    angles = np.linspace(-np.pi, np.pi, 11)
    ref = method.calc_range_repeat_angles(poses, angles, threads=1)
    for t in (0, 2, 3, 7):
        np.testing.assert_array_equal(method.calc_range_repeat_angles(poses, angles, threads=t), ref)


def test_sensor_model_equals_cast_then_lookup(method, basement):
    rng = np.random.default_rng(5)
    poses = random_poses(basement, 500, rng, margin=0.0)
    angles = np.linspace(-np.pi / 2, np.pi / 2, 13)
    observed = rng.uniform(0, 12.0, 13)
    observed[3] = np.nan  # skipped
    table = rng.uniform(0.01, 1.0, (201, 201))
    offset = (0.25, -0.1, 0.2)
    squash = 1 / 2.2
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    sensor = np.c_[poses[:, 0] + c * 0.25 + s * 0.1, poses[:, 1] + s * 0.25 - c * 0.1, poses[:, 2] + 0.2]
    ranges = method.calc_range_repeat_angles(sensor, angles, out=np.empty((500, 13)))
    d = np.clip(np.round(ranges / 0.05), 0, 200).astype(int)
    z = np.clip(np.round(observed / 0.05), 0, 200)
    keep = np.isfinite(z)
    expected = squash * np.log(table[z[keep].astype(int), d[:, keep]]).sum(axis=1)
    got = method.eval_sensor_model(poses, angles, observed, table, sensor_offset=offset, squash=squash, log=True)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(
        method.eval_sensor_model(poses, angles, observed, table, sensor_offset=offset, squash=squash), np.exp(expected), rtol=1e-9
    )
    # Another table scale: 0.1 m per table cell.
    d2 = np.clip(np.round(ranges / 0.1), 0, 200).astype(int)
    z2 = np.clip(np.round(observed / 0.1), 0, 200)
    exp2 = np.log(table[z2[keep].astype(int), d2[:, keep]]).sum(axis=1)
    got2 = method.eval_sensor_model(poses, angles, observed, table, metres_per_cell=0.1, sensor_offset=offset, log=True)
    np.testing.assert_allclose(got2, exp2, rtol=1e-9)
    bad = method.eval_sensor_model(np.array([[np.nan, 0, 0]]), angles, observed, table, log=True)
    assert np.isnan(bad).all()
