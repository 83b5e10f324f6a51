"""Arguments at the edges of what the ray casters take: None grids, extreme but finite
coordinates, ranges that overflow, sizes that cannot be built, one ray through every call, and
the errors a user reads."""

from __future__ import annotations

import math
import struct
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import rangelib
from rangelib.reference import reference_ranges

ALL_METHODS = [
    ("Bresenham", lambda g, r: rangelib.Bresenham(g, r)),
    ("RayMarching", lambda g, r: rangelib.RayMarching(g, r)),
    ("CDDT", lambda g, r: rangelib.CDDT(g, r, theta_bins=36)),
    ("PCDDT", lambda g, r: rangelib.CDDT(g, r, theta_bins=36, prune=True)),
    ("GiantLUT", lambda g, r: rangelib.GiantLUT(g, r, theta_bins=36)),
]
METHOD_IDS = [name for name, _ in ALL_METHODS]
BUILDERS = [build for _, build in ALL_METHODS]


def every_call(caster, poses: np.ndarray) -> dict[str, np.ndarray]:
    """One range per pose from every kind of call, as float64."""
    n = len(poses)
    return {
        "calc_range": np.array([caster.calc_range(*p) for p in poses]),
        "many": caster.calc_range_many(poses, out=np.empty(n)),
        "many_threads": caster.calc_range_many(poses, out=np.empty(n), threads=3),
        "many_one_by_one": np.array([caster.calc_range_many(p[None], out=np.empty(1))[0] for p in poses]),
        "repeat": caster.calc_range_repeat_angles(poses, [0.0], out=np.empty((n, 1)))[:, 0],
        "repeat_threads": caster.calc_range_repeat_angles(poses, [0.0, 0.0], out=np.empty((n, 2)), threads=2)[:, 1],
    }


def test_bindings_taking_a_grid_refuse_none():
    """In a child process: a null grid dereferenced in a binding ends the process."""
    script = textwrap.dedent("""
        import rangelib
        calls = [
            lambda: rangelib.GiantLUT.build_bytes(None, 10),
            lambda: rangelib.CDDT.build_bytes(None, 10),
            lambda: rangelib.GiantLUT(None, 1.0),
            lambda: rangelib.CDDT(None, 1.0),
            lambda: rangelib.Bresenham(None, 1.0),
            lambda: rangelib.RayMarching(None, 1.0),
            lambda: rangelib.CDDT.load("x.cddt", None),
            lambda: rangelib.GiantLUT.load("x.glt", None),
        ]
        for call in calls:
            try:
                call()
            except (ValueError, TypeError) as e:
                print(type(e).__name__, str(e).splitlines()[0])
    """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == 8 and all("grid" in line for line in lines), lines


@pytest.mark.parametrize("build", BUILDERS, ids=METHOD_IDS)
def test_a_grid_at_the_edge_of_double_range_gives_defined_ranges(build):
    """Origin (-1e308, -1e308): the query (1e308, 1e308) is beyond any range (its cells
    overflow), so it misses; headings whose grid heading overflows give NaN."""
    grid = rangelib.OccupancyGrid(np.ones((3, 3), bool), 1.0, (-1e308, -1e308, 0.0))
    caster = build(grid, 10.0)
    poses = np.array([[1e308, 1e308, 0.3], [1e308, -1e308, 2.0], [-1e308, -1e308, 1.0],
                      [-1e308 + 1.5e292, -1e308, 0.0]])
    for name, got in every_call(caster, poses).items():
        assert got[0] == 10.0 and got[1] == 10.0, name
        assert got[2] == 0.0, name  # the grid's own corner, in an occupied cell
        assert np.isfinite(got[3]), name
    np.testing.assert_array_equal(reference_ranges(grid, 10.0, poses[:2]), [10.0, 10.0])
    # Origin yaw and heading at the edge of double range: the grid heading overflows.
    turned = rangelib.OccupancyGrid(np.ones((3, 3), bool), 1.0, (0.0, 0.0, -1.7e308))
    assert np.isnan(build(turned, 10.0).calc_range_many(np.array([[0.5, 0.5, 1.7e308]]))[0])


@pytest.mark.parametrize("resolution, max_range", [(1e-300, 1e10), (1.0, 1e300), (1e-320, 1.0), (1.0, np.inf)])
@pytest.mark.parametrize("build", BUILDERS, ids=METHOD_IDS)
def test_ranges_that_overflow_are_refused(build, resolution, max_range):
    grid = rangelib.OccupancyGrid(np.zeros((3, 3), bool), resolution)
    with pytest.raises(ValueError, match="max_range"):
        build(grid, max_range)


def test_the_largest_range_fits_a_float32():
    grid = rangelib.OccupancyGrid(np.zeros((3, 3), bool), 1e30)
    caster = rangelib.Bresenham(grid, 3e38)
    assert np.isfinite(caster.calc_range_many(np.array([[0.5, 0.5, 0.0]]))).all()


def test_cddt_refuses_a_bin_count_it_cannot_hold_before_building():
    grid = rangelib.OccupancyGrid(np.zeros((10, 10), bool), 0.1)
    with pytest.raises(ValueError, match=r"CDDT for a 10 x 10 grid at theta_bins = 2147483647 needs at least \d+ MiB"):
        rangelib.CDDT(grid, 1.0, theta_bins=2**31 - 1)
    need = rangelib.CDDT.build_bytes(grid, 1440)
    with pytest.raises(ValueError, match="max_bytes"):
        rangelib.CDDT(grid, 1.0, theta_bins=1440, max_bytes=need - 1)
    assert rangelib.CDDT(grid, 1.0, theta_bins=1440, max_bytes=need).theta_bins == 1440


THETA_BINS_OFFSET = 28  # magic, kind, version, height, width: then theta_bins (structure_file.cpp)


@pytest.mark.parametrize("bins", [2**31 - 1, 10**6, 0, -5])
@pytest.mark.parametrize("kind", ["CDDT", "GiantLUT"])
def test_a_patched_bin_count_is_refused_before_allocating(tmp_path, kind, bins):
    grid = rangelib.OccupancyGrid(np.random.default_rng(0).random((12, 10)) < 0.2, 0.1)
    cls = getattr(rangelib, kind)
    path = tmp_path / "structure.bin"
    cls(grid, 1.0, theta_bins=36).save(path)
    data = bytearray(path.read_bytes())
    assert struct.unpack_from("<i", data, THETA_BINS_OFFSET)[0] == 36
    struct.pack_into("<i", data, THETA_BINS_OFFSET, bins)
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=str(path)):
        cls.load(path, grid)


def test_budget_messages_print_sizes_in_a_fitting_unit():
    grid = rangelib.OccupancyGrid(np.zeros((3, 3), bool))
    with pytest.raises(ValueError, match=r"needs 2\.2 KiB .* more than max_bytes = 1 byte;") as info:
        rangelib.GiantLUT(grid, 1.0, max_bytes=1)
    assert "0 MiB" not in str(info.value)
    with pytest.raises(ValueError, match=r"needs at least \d+ bytes .* more than max_bytes = 0 bytes"):
        rangelib.CDDT(grid, 1.0, theta_bins=2, max_bytes=0)


def test_sensor_model_arguments_of_the_wrong_type_get_one_line_errors():
    grid = rangelib.OccupancyGrid(np.zeros((3, 3), bool))
    caster = rangelib.Bresenham(grid, 1.0)
    args = (np.zeros((1, 3)), [0.0], [0.5], np.ones((4, 4)))
    for name, value in [("metres_per_cell", "a"), ("squash", "b"), ("metres_per_cell", [1.0])]:
        with pytest.raises(TypeError) as info:
            caster.eval_sensor_model(*args, **{name: value})
        message = str(info.value)
        assert "\n" not in message and message.startswith(name), message
    assert np.isfinite(caster.eval_sensor_model(*args, metres_per_cell=np.float32(0.5), squash=1))


@pytest.mark.parametrize("kind", ["CDDT", "GiantLUT"])
def test_loading_or_saving_a_directory_is_an_oserror(tmp_path, kind):
    grid = rangelib.OccupancyGrid(np.zeros((3, 3), bool))
    cls = getattr(rangelib, kind)
    with pytest.raises(IsADirectoryError, match=str(tmp_path)):
        cls.load(tmp_path, grid)
    with pytest.raises(IsADirectoryError):
        cls(grid, 1.0, theta_bins=4).save(tmp_path)
    with pytest.raises(FileNotFoundError, match="cannot open"):
        cls.load(tmp_path / "missing.bin", grid)


def edge_poses(grid: rangelib.OccupancyGrid, rng: np.random.Generator, n: int) -> np.ndarray:
    """Poses on cell edges and corners (lattice points and half points of the grid), any heading."""
    h, w = grid.shape
    uv = np.c_[rng.integers(-1, 2 * w + 2, n) / 2, rng.integers(-1, 2 * h + 2, n) / 2]
    return np.c_[grid.cell_to_world(uv), rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2, 0.3, 2.5], n)]


@pytest.mark.parametrize("build", BUILDERS, ids=METHOD_IDS)
def test_one_ray_gets_one_range_from_every_call(build):
    """The issue's pose, exactly on the top edge of an all-occupied grid, and poses on the cell
    edges of grids of many resolutions and origins: every kind of call, batch size and thread
    count gives the same range, bit for bit (the world-to-grid transform was contracted into
    fused multiply-adds in some call paths and not in others)."""
    grid = rangelib.OccupancyGrid(np.ones((5, 5), bool), 0.05, (1.5, -2.5, 0.7))
    pose = np.array([[1.3771876875548017, -2.2765785688169933, math.pi / 2]])
    for name, got in every_call(build(grid, 1.0), pose).items():
        assert got[0] == 0.0, name
    rng = np.random.default_rng(5)
    for _ in range(24):
        h, w = rng.integers(1, 9, 2)
        origin = (*rng.normal(0, 5, 2), rng.uniform(-4, 4))
        grid = rangelib.OccupancyGrid(rng.random((h, w)) < 0.5, rng.choice([0.05, 0.1, 0.3, 1 / 3]), origin)
        calls = every_call(build(grid, 2.0), edge_poses(grid, rng, 40))
        first = calls.pop("calc_range")
        for name, got in calls.items():
            np.testing.assert_array_equal(got, first, err_msg=name)
