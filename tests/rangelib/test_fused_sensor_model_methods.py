"""The fused sensor kernel equals casting the fan and looking the table up in numpy, per method.

eval_sensor_model is written once in beam_sensor_model.hpp; this checks that it composes
correctly with every method (the approximate ones included) on random poses, scans and tables.
"""

import dataclasses
import math

import numpy as np
import pytest

import rangelib
from localizer.sim.demo_map import FloorPlan, build_demo_map

from shared_data import CDDT_MAPS, image_grid, random_poses

MAX_RANGE = 10.0


def numpy_model(method, poses, angles, observed, table, metres_per_cell, offset, squash, log):
    """Reference: sensor poses in numpy, ranges from calc_range_repeat_angles, table gathered."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    sensor = np.c_[poses[:, 0] + c * offset[0] - s * offset[1], poses[:, 1] + s * offset[0] + c * offset[1],
                   poses[:, 2] + offset[2]]
    keep = np.isfinite(observed)
    ranges = method.calc_range_repeat_angles(sensor, angles[keep], out=np.empty((len(poses), keep.sum())))
    top = len(table) - 1
    z = np.clip(np.floor(observed[keep] / metres_per_cell + 0.5), 0, top).astype(int)
    d = np.clip(np.floor(ranges / metres_per_cell + 0.5), 0, top).astype(int)
    ll = squash * np.log(table[z[None, :], d]).sum(axis=1)
    return ll if log else np.exp(ll)


@pytest.mark.parametrize("log", [True, False])
def test_fused_kernel_equals_repeat_angles_plus_table_lookup(caster_of, log):
    """Every method of the registry, on a map with a rotated origin."""
    grid = image_grid(CDDT_MAPS / "synthetic.map.png", 0.05, (1.0, -2.0, 0.3))
    method = caster_of(grid, MAX_RANGE, 108)
    rng = np.random.default_rng(7)
    for trial in range(3):
        n, k, t = 300, int(rng.integers(1, 60)), int(rng.integers(2, 250))
        poses = random_poses(grid, n, rng)
        angles = np.sort(rng.uniform(-np.pi, np.pi, k))
        observed = rng.uniform(-0.5, MAX_RANGE * 1.2, k)
        observed[rng.random(k) < 0.1] = np.nan  # skipped beams
        table = rng.uniform(0.05, 1.0, (t, t))
        mpc = float(rng.choice([grid.resolution, 0.08]))
        offset = (0.0, 0.0, 0.0) if trial == 0 else tuple(rng.uniform(-0.3, 0.3, 3))
        squash = 1.0 if trial == 0 else 1 / 2.2
        got = method.eval_sensor_model(poses, angles, observed, table, metres_per_cell=mpc,
                                       sensor_offset=offset, squash=squash, log=log)
        want = numpy_model(method, poses, angles, observed, table, mpc, offset, squash, log)
        prepared = method.eval_sensor_model(poses, angles, observed, rangelib.SensorTable(table),
                                            metres_per_cell=mpc, sensor_offset=offset, squash=squash, log=log)
        np.testing.assert_array_equal(prepared, got)  # the same logs, summed in the same order
        if offset == (0.0, 0.0, 0.0):
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 if not log else 1e-9)
        else:
            # The sensor pose is composed in C++ and in numpy; a beam whose range sits on a
            # table-cell boundary may round either way, so allow a few particles to differ.
            close = np.isclose(got, want, rtol=1e-9, atol=1e-12 if not log else 1e-9)
            assert close.mean() >= 0.98, f"{(~close).sum()} of {n} particles differ"


@pytest.mark.parametrize("method", ["Bresenham", "RayMarching"])
def test_ranges_on_half_cells_round_up_and_clip_to_the_table(method):
    """Exact casters on a quarter-metre grid give ranges of whole cells and a half from cell
    centres: each must take the cell above (round half up, as std::round, not numpy's half to
    even), those beyond the table its last row, and a NaN angle a NaN weight. Seven poses of five
    beams: neither a multiple of the four lanes."""
    occupied = np.zeros((20, 20), bool)
    occupied[:, 0] = occupied[:, 15] = occupied[0, :] = occupied[19, :] = True
    caster = getattr(rangelib, method)(rangelib.OccupancyGrid(occupied, 0.25), 10.0)
    cells = [(1, 3), (2, 4), (3, 5), (4, 6), (5, 7), (6, 8), (7, 9)]
    poses = np.array([[0.25 * c + 0.125, 0.25 * r + 0.125, 0.0] for c, r in cells])
    angles = np.array([0.0, np.pi, np.pi / 2, -np.pi / 2, 0.0])
    in_cells = 4 * caster.calc_range_repeat_angles(poses, angles)
    assert np.all(in_cells % 1 == 0.5)  # the premise: every range on a half cell
    t = 14
    table = np.random.default_rng(3).uniform(0.1, 1.0, (t, t))
    observed = np.array([1.0, 2.0, 3.0, 0.5, 1.5])
    got = caster.eval_sensor_model(poses, angles, observed, table, metres_per_cell=0.25, log=True)
    z = np.minimum(np.floor(observed * 4 + 0.5), t - 1).astype(int)
    d = np.minimum(in_cells + 0.5, t - 1).astype(int)
    np.testing.assert_allclose(got, np.log(table[z[None, :], d]).sum(axis=1), rtol=1e-12)
    half_even = np.minimum(np.round(in_cells), t - 1).astype(int)
    assert not np.allclose(got, np.log(table[z[None, :], half_even]).sum(axis=1))
    angles[2] = np.nan
    assert np.isnan(caster.eval_sensor_model(poses, angles, observed, table, metres_per_cell=0.25)).all()


def test_the_fused_kernel_gives_the_bits_of_its_definition_on_a_generated_floor(caster_of):
    """Another map, laser and table than the shared data's: a procedural floor at 10 cm, a
    360-degree laser of 541 beams, tables of 61-1001 cells of 0.03-0.5 m. Every weight, on one
    thread and two, is the sum in beam order of the logs at the cells std::round gives (round half
    up) of the casters' own double ranges times 1 / metres_per_cell, each log the C library's (as
    the kernel takes it): the same bits, a NaN pose NaN."""
    grid = build_demo_map(seed=3, plan=dataclasses.replace(FloorPlan(), resolution=0.1)).grid
    caster = caster_of(grid, 30.0, 90)
    rng = np.random.default_rng(11)
    angles = np.linspace(-np.pi, np.pi, 541, endpoint=False)
    free = np.argwhere(~np.asarray(grid.occupied))[rng.integers(0, int((~np.asarray(grid.occupied)).sum()), 300)]
    poses = np.c_[grid.cell_to_world(free[:, ::-1] + rng.uniform(0, 1, (300, 2))), rng.uniform(-np.pi, np.pi, 300)]
    poses[5] = np.nan

    def half_up(x):
        whole = np.trunc(x)
        return whole + (x - whole >= 0.5)

    for t, mpc in ((301, 0.1), (61, 0.5), (1001, 0.03)):
        table = rng.uniform(0.01, 1.0, (t, t))
        observed = rng.uniform(0.0, 35.0, 541)
        observed[rng.random(541) < 0.05] = np.nan  # skipped beams
        keep = np.isfinite(observed)
        ranges = caster.calc_range_repeat_angles(poses, angles[keep], out=np.empty((len(poses), keep.sum())))
        d = np.minimum(half_up(ranges * (1.0 / mpc)), t - 1)
        z = np.minimum(half_up(observed[keep] / mpc), t - 1).astype(int)
        cells = np.where(np.isfinite(d), d, 0).astype(int)
        logs = {int(row): np.array([math.log(v) for v in table[row]]) for row in np.unique(z)}
        want = np.zeros(len(poses))
        for j in range(len(z)):  # beam by beam: each pose's sum in beam order
            want = want + logs[int(z[j])][cells[:, j]]
        want[~np.isfinite(d).all(axis=1)] = np.nan
        for threads in (1, 2):
            got = caster.eval_sensor_model(poses, angles, observed, table, metres_per_cell=mpc, log=True, threads=threads)
            np.testing.assert_array_equal(got, want)
