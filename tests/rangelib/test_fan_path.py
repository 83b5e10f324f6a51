"""The fan path (batch.hpp, has_fan) answers exactly as the same rays one by one.

CDDT, PCDDT and GiantLUT cast the beams of a pose from inside the grid together (the pose
converted once, each beam only its heading bin and lookup). With an unrotated grid origin the
beam heading pose.theta + angle is the same double either way, so those answers must be
identical, bit for bit in float32, to calc_range_many on the expanded rays (in float64 within a
few ulps: the compiler fuses multiply-adds differently where the same helper is inlined in two
loops; main's fan path differed from calc_range_many in the same way). Poses outside the grid
take the general queries, whose beam directions are composed from the pose's and the beam's
sines and cosines: they agree to rounding.
"""

import numpy as np
import pytest

import rangelib

from localizer.core.casters import make_caster
from shared_data import CDDT_MAPS, image_grid, random_poses

# The methods with a fan path, at their usual and at odd heading bins: name -> (method, range, bins).
FANS = {
    "CDDT": ("cddt", 10.0, 108),
    "CDDT-1440": ("cddt", 25.0, 1440),
    "CDDT-odd": ("cddt", 7.0, 107),
    "PCDDT": ("pcddt", 10.0, 108),
    "GiantLUT": ("glt", 25.0, 108),
    "GiantLUT-odd": ("glt", 5.0, 37),
}


@pytest.fixture(scope="module")
def grid() -> rangelib.OccupancyGrid:
    return image_grid(CDDT_MAPS / "synthetic3.png", 0.05, (-3.0, 2.0, 0.0))


def fan_poses(grid: rangelib.OccupancyGrid, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Poses inside and outside the grid, on cell corners and the grid's edges, in occupied
    cells, non-finite, and with headings many turns away; and which start outside the grid."""
    h, w = grid.shape
    poses = random_poses(grid, 2000, rng, 0.15)
    corners = np.c_[rng.integers(0, w + 1, 300), rng.integers(0, h + 1, 300)].astype(float)
    poses[:300, :2] = grid.cell_to_world(corners)
    poses[300:304, :2] = grid.cell_to_world(np.array([[0.0, 0.0], [w, h], [w, 0.0], [0.0, h]]))
    rows, cols = np.nonzero(grid.occupied)
    pick = rng.integers(0, len(rows), 200)
    poses[304:504, :2] = grid.cell_to_world(np.c_[cols[pick] + rng.random(200), rows[pick] + rng.random(200)])
    x, y = grid.cell_to_world(np.array([[w / 2, h / 2]]))[0]
    poses[504:510] = [[np.nan, y, 0], [x, np.inf, 0], [x, y, np.nan], [x, y, -np.inf], [x, y, 1e16], [x, y, 1e308]]
    cells = grid.world_to_cell(poses[:, :2])
    with np.errstate(invalid="ignore"):
        outside = ~((cells >= 0) & (cells <= [w, h])).all(axis=1) & np.isfinite(poses).all(axis=1)
    return poses, outside


@pytest.mark.parametrize("name", FANS)
def test_fans_equal_the_expanded_rays_bit_for_bit(grid, name):
    method = make_caster(grid, *FANS[name])
    rng = np.random.default_rng(11)
    poses, outside = fan_poses(grid, rng)
    assert 100 < outside.sum() < 1000
    for angles in (np.linspace(-np.pi / 2, np.pi / 2, 100), np.sort(rng.uniform(-4, 4, 37)),
                   np.array([0.0, np.nan, 1.0, np.inf, -np.inf, 1e308, 2.0])):
        k = len(angles)
        rays = np.repeat(poses, k, axis=0)
        with np.errstate(invalid="ignore", over="ignore"):
            rays[:, 2] = rays[:, 2] + np.tile(angles, len(poses))
        want = method.calc_range_many(rays, out=np.empty(len(rays))).reshape(-1, k)
        # Beam angles many turns away lose the pose's heading in the sum, not in the composition.
        near = np.abs(np.nan_to_num(angles, posinf=0, neginf=0)) < 10
        for dtype in (np.float64, np.float32):
            for threads in (1, 2):
                got = method.calc_range_repeat_angles(poses, angles, out=np.empty((len(poses), k), dtype),
                                                      threads=threads)
                if dtype == np.float32:
                    np.testing.assert_array_equal(got[~outside], want[~outside].astype(dtype))
                else:
                    np.testing.assert_allclose(got[~outside], want[~outside], rtol=4e-15, atol=1e-12)
                np.testing.assert_allclose(got[outside][:, near], want[outside][:, near].astype(dtype),
                                           rtol=0, atol=1e-5)
