"""The procedural demo floor."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from localizer.sim.demo_map import FloorPlan, build_demo_map


def test_same_seed_same_floor_other_seed_other_floor():
    a, b, c = build_demo_map(7), build_demo_map(7), build_demo_map(8)
    np.testing.assert_array_equal(a.occupied, b.occupied)
    assert (a.occupied != c.occupied).mean() > 0.01


def test_size_resolution_and_closed_outline():
    plan = FloorPlan()
    m = build_demo_map(0)
    assert m.resolution == plan.resolution
    assert m.shape == (round(plan.height / plan.resolution), round(plan.width / plan.resolution))
    assert m.origin == (0.0, 0.0, 0.0)
    assert not m.unknown.any()
    # Closed: the border is wall all round.
    assert m.occupied[0].all() and m.occupied[-1].all() and m.occupied[:, 0].all() and m.occupied[:, -1].all()


def test_free_space_is_one_drivable_region_of_rooms():
    for seed in range(3):
        m = build_demo_map(seed)
        clearance = ndimage.distance_transform_edt(m.free) * m.resolution
        # A robot 0.35 m in radius can reach almost all of the floor (doors >= 1 m, gaps >= 0.9 m).
        labels, count = ndimage.label(clearance >= 0.35, structure=np.ones((3, 3)))
        sizes = np.bincount(labels.ravel())[1:]
        assert sizes.max() > 0.98 * sizes.sum()
        # Rooms: at 0.8 m of clearance the doors (1 to 1.4 m wide) close and the floor falls apart.
        _, rooms = ndimage.label(clearance >= 0.8)
        assert rooms >= 12
        # Walls and furniture, but mostly free.
        assert 0.04 < m.occupied.mean() < 0.2


def test_rooms_differ():
    """No two places look alike: the occupancy of the left and right halves differ, as do top and bottom."""
    m = build_demo_map(0)
    h, w = m.shape
    assert (m.occupied[:, : w // 2] != np.fliplr(m.occupied[:, w - w // 2 :])).mean() > 0.05
    assert (m.occupied[: h // 2] != np.flipud(m.occupied[h - h // 2 :])).mean() > 0.05
