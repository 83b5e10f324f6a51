"""CDDT / GiantLUT: answers on hand-made grids, arguments, memory budget, structure files."""

import numpy as np
import pytest

import rangelib
from rangelib.reference import reference_ranges

from shared_data import CDDT_MAPS, image_grid, random_poses

FAST = [
    ("CDDT", lambda g, r, b=108: rangelib.CDDT(g, r, b)),
    ("PCDDT", lambda g, r, b=108: rangelib.CDDT(g, r, b, prune=True)),
    ("GiantLUT", lambda g, r, b=108: rangelib.GiantLUT(g, r, b)),
]
IDS = [name for name, _ in FAST]


def wall_grid():
    """20 x 30 cells of 0.1 m, a vertical wall in columns 20-21 for rows 5-14."""
    occ = np.zeros((20, 30), bool)
    occ[5:15, 20:22] = True
    return rangelib.OccupancyGrid(occ, 0.1)


@pytest.mark.parametrize("make", [m for _, m in FAST], ids=IDS)
def test_headings_on_a_bin_centre_hit_a_wall_exactly(make):
    grid = wall_grid()
    m = make(grid, 5.0, 8)  # bins every 45 degrees
    # From cell centres toward the wall along +x (bin 0): the wall face is at x = 2.0 m.
    for x in (0.55, 1.05, 1.85):
        assert m.calc_range(x, 1.05, 0.0) == pytest.approx(2.0 - x, abs=1e-3)
    assert m.calc_range(2.05, 1.05, 0.0) == 0.0  # inside the wall
    assert m.calc_range(2.45, 1.05, np.pi) == pytest.approx(2.45 - 2.2, abs=1e-3)  # the wall's far face
    # Leaving the grid without a hit gives the maximum range: away from the wall, and below it.
    assert m.calc_range(1.05, 1.05, np.pi) == pytest.approx(5.0)
    assert m.calc_range(1.05, 0.25, 0.0) == pytest.approx(5.0)
    assert m.calc_range(-30.0, 1.05, 0.0) == pytest.approx(5.0)  # the wall is 32 m away
    assert m.calc_range(-1.0, 1.05, 0.0) == pytest.approx(3.0, abs=1e-3)  # from outside the grid
    # Headings within half a bin of 0 take bin 0.
    assert m.calc_range(1.05, 1.05, 0.3) == pytest.approx(0.95, abs=1e-3)


@pytest.mark.parametrize("make", [m for _, m in FAST], ids=IDS)
def test_empty_full_and_tiny_grids(make):
    rng = np.random.default_rng(0)
    empty = rangelib.OccupancyGrid(np.zeros((7, 5), bool), 0.5)
    poses = random_poses(empty, 500, rng)
    np.testing.assert_allclose(make(empty, 2.0).calc_range_many(poses), 2.0)
    full = rangelib.OccupancyGrid(np.ones((7, 5), bool), 0.5)
    inside = np.c_[rng.uniform(0.01, 2.49, 200), rng.uniform(0.01, 3.49, 200), rng.uniform(-9, 9, 200)]
    np.testing.assert_array_equal(make(full, 2.0).calc_range_many(inside), 0.0)
    one = rangelib.OccupancyGrid(np.ones((1, 1), bool), 1.0)
    assert make(one, 10.0).calc_range(-2.5, 0.5, 0.0) == pytest.approx(2.5, abs=1e-3)


@pytest.mark.parametrize("make", [m for _, m in FAST], ids=IDS)
def test_non_finite_and_far_queries(make):
    grid = wall_grid()
    m = make(grid, 5.0)
    poses = np.array([[np.nan, 1, 0], [1, np.inf, 0], [1, 1, np.nan], [1e9, 1e9, 1.0], [-1e300, 0, 1e300], [1, 1, 1e18]])
    out = m.calc_range_many(poses, out=np.empty(len(poses)))
    assert np.isnan(out[:3]).all()
    assert np.isfinite(out[3:]).all() and (out[3:] >= 0).all() and (out[3:] <= 5.0).all()
    # A start a million kilometres off reaches nothing within the 5 m range: the reference's max range.
    np.testing.assert_array_equal(out[3:5], reference_ranges(grid, 5.0, poses[3:5]))
    np.testing.assert_array_equal(out[3:5], 5.0)


@pytest.mark.parametrize("make", [m for _, m in FAST], ids=IDS)
@pytest.mark.parametrize("n", [1, 63, 64, 65, 127, 129, 300])
def test_batches_of_any_length_answer_as_single_calls(make, n):
    """Batches are cast a block of 64 queries at a time (two blocks in flight for the lookup
    table): every length around the block, with invalid and outside queries mixed in."""
    grid = wall_grid()
    m = make(grid, 5.0)
    rng = np.random.default_rng(n)
    poses = random_poses(grid, n, rng, margin=0.5)
    poses[rng.random(n) < 0.1, rng.integers(0, 3)] = np.nan
    single = np.array([m.calc_range(*p) for p in poses], np.float32)
    np.testing.assert_array_equal(m.calc_range_many(poses, threads=1), single)


@pytest.mark.parametrize("make", [m for _, m in FAST], ids=IDS)
def test_results_do_not_depend_on_the_thread_count(make):
    grid = image_grid(CDDT_MAPS / "synthetic.map.png", 0.05)
    m = make(grid, 25.0)
    poses = random_poses(grid, 30000, np.random.default_rng(1))
    np.testing.assert_array_equal(m.calc_range_many(poses, threads=1), m.calc_range_many(poses, threads=2))


def test_bad_arguments_raise_value_error():
    grid = wall_grid()
    for bins in (0, -3):
        with pytest.raises(ValueError, match="theta_bins"):
            rangelib.CDDT(grid, 1.0, bins)
        with pytest.raises(ValueError, match="theta_bins"):
            rangelib.GiantLUT(grid, 1.0, bins)
    for max_range in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError, match="max_range"):
            rangelib.CDDT(grid, max_range)
        with pytest.raises(ValueError, match="max_range"):
            rangelib.GiantLUT(grid, max_range)
    with pytest.raises(ValueError, match="free"):
        rangelib.CDDT(grid, 1.0, 8).prune(np.ones((3, 3), bool))


def test_properties_report_the_structure():
    grid = wall_grid()
    cddt = rangelib.CDDT(grid, 3.0, 16)
    assert cddt.theta_bins == 16 and cddt.max_range == 3.0 and not cddt.pruned
    assert cddt.intervals > 0 and cddt.memory_bytes > 4 * cddt.intervals
    assert rangelib.CDDT(grid, 3.0).theta_bins == 1440  # the accurate default
    lut = rangelib.GiantLUT(grid, 3.0, 16)
    assert lut.theta_bins == 16 and lut.memory_bytes >= 20 * 30 * 16 * 2
    assert rangelib.GiantLUT.build_bytes(grid, 16) >= 20 * 30 * 16 * 2


def test_a_solid_block_is_one_interval_per_line_through_it():
    # The build leaves out cells whose neighbours are all occupied and closes the gaps they
    # leave; the merged intervals must be those of every cell: one per line crossing a solid
    # block (2 lines per cell of its width across each of the 18 directions), where a hollow
    # block has two.
    occ = np.zeros((100, 120), bool)
    occ[20:80, 30:100] = True
    solid = rangelib.CDDT(rangelib.OccupancyGrid(occ, 0.05), 10.0, 36)
    a = 2 * np.pi * np.arange(18) / 36
    crossing = np.sum(2 * (70 * np.abs(np.sin(a)) + 60 * np.abs(np.cos(a))))
    assert abs(solid.intervals - crossing) <= 18
    occ[23:77, 33:97] = False
    assert rangelib.CDDT(rangelib.OccupancyGrid(occ, 0.05), 10.0, 36).intervals > 1.8 * solid.intervals


def test_giant_lut_refuses_a_table_over_budget_before_allocating():
    grid = wall_grid()
    need = rangelib.GiantLUT.build_bytes(grid, 108)
    with pytest.raises(ValueError, match="max_bytes"):
        rangelib.GiantLUT(grid, 3.0, 108, max_bytes=need - 1)
    rangelib.GiantLUT(grid, 3.0, 108, max_bytes=need)


@pytest.mark.slow
def test_giant_lut_refuses_the_gigantic_map():
    """10976^2 cells x 108 bins x 2 bytes = 26 GB: refused at once, not after trying."""
    from rangelib.bench import load_image_grid

    grid = load_image_grid(CDDT_MAPS / "gigantic_map.png", 0.05)
    assert grid.shape == (10976, 10976)
    with pytest.raises(ValueError, match=r"GiantLUT for a 10976 x 10976 grid .* needs \d+ MiB"):
        rangelib.GiantLUT(grid, 25.0, 108)


# Structure files.

def built(kind, grid):
    if kind == "GiantLUT":
        return rangelib.GiantLUT(grid, 2.5, 36)
    return rangelib.CDDT(grid, 2.5, 36, prune=kind == "PCDDT")


def load(kind, path, grid):
    return (rangelib.GiantLUT if kind == "GiantLUT" else rangelib.CDDT).load(path, grid)


@pytest.mark.parametrize("kind", IDS)
def test_save_load_round_trip_answers_identically(kind, tmp_path):
    grid = wall_grid()
    m = built(kind, grid)
    path = tmp_path / "structure.bin"
    m.save(path)
    again = load(kind, str(path), grid)
    assert again.theta_bins == m.theta_bins and again.max_range == m.max_range
    assert again.memory_bytes == m.memory_bytes
    if kind != "GiantLUT":
        assert again.pruned == m.pruned and again.intervals == m.intervals
    poses = random_poses(grid, 5000, np.random.default_rng(2))
    np.testing.assert_array_equal(again.calc_range_many(poses), m.calc_range_many(poses))
    # The same cells in a new grid object load too.
    twin = rangelib.OccupancyGrid(grid.occupied, grid.resolution, grid.origin)
    np.testing.assert_array_equal(load(kind, path, twin).calc_range_many(poses), m.calc_range_many(poses))


@pytest.mark.parametrize("kind", IDS)
def test_load_refuses_a_file_built_for_another_grid(kind, tmp_path):
    grid = wall_grid()
    path = tmp_path / "structure.bin"
    built(kind, grid).save(path)
    occ = grid.occupied
    moved = occ.copy()
    moved[0, 0] = True
    others = {
        "shape": rangelib.OccupancyGrid(occ[:, :-1], 0.1),
        "resolution": rangelib.OccupancyGrid(occ, 0.05),
        "origin": rangelib.OccupancyGrid(occ, 0.1, (0.0, 0.0, 0.1)),
        "content": rangelib.OccupancyGrid(moved, 0.1),
    }
    for what, other in others.items():
        with pytest.raises(ValueError, match=what):
            load(kind, path, other)


def test_load_refuses_other_files(tmp_path):
    grid = wall_grid()
    cddt_path, lut_path, junk = tmp_path / "c.bin", tmp_path / "l.bin", tmp_path / "junk.bin"
    rangelib.CDDT(grid, 1.0, 8).save(cddt_path)
    rangelib.GiantLUT(grid, 1.0, 8).save(lut_path)
    junk.write_bytes(b"not a structure file at all" * 10)
    with pytest.raises(ValueError, match="not a CDDT"):
        rangelib.CDDT.load(lut_path, grid)
    with pytest.raises(ValueError, match="not a GIANTLUT"):
        rangelib.GiantLUT.load(cddt_path, grid)
    with pytest.raises(ValueError, match="not a rangelib structure file"):
        rangelib.CDDT.load(junk, grid)
    truncated = tmp_path / "short.bin"
    truncated.write_bytes(cddt_path.read_bytes()[:-10])
    with pytest.raises(ValueError, match="truncated|corrupt"):
        rangelib.CDDT.load(truncated, grid)
    with pytest.raises(OSError, match="cannot open"):
        rangelib.CDDT.load(tmp_path / "missing.bin", grid)
    with pytest.raises(OSError):
        rangelib.CDDT(grid, 1.0, 8).save(tmp_path / "no_such_dir" / "x.bin")
