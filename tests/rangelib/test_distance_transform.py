"""OccupancyGrid.distance_transform: the exact Euclidean distance transform, against scipy's."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy import ndimage

import rangelib


@settings(max_examples=60, deadline=None)
@given(arrays(np.bool_, st.tuples(st.integers(1, 40), st.integers(1, 40)), elements=st.booleans()))
def test_it_is_scipys_exact_transform(occupied):
    if not occupied.any():
        occupied[0, 0] = True  # scipy has no answer for a grid without one
    ours = rangelib.OccupancyGrid(occupied, 0.05).distance_transform()
    assert ours.shape == occupied.shape and ours.dtype == np.float32
    np.testing.assert_allclose(ours, ndimage.distance_transform_edt(~occupied), rtol=1e-6)


def test_it_is_in_cells_whatever_the_resolution():
    occupied = np.zeros((7, 9), bool)
    occupied[3, 0] = True
    d = rangelib.OccupancyGrid(occupied, resolution=0.25, origin=(1.0, -2.0, 0.3)).distance_transform()
    assert d[3, 0] == 0.0 and d[3, 8] == 8.0 and d[0, 4] == pytest.approx(5.0)


def test_a_grid_without_an_obstacle_is_infinitely_far_from_one():
    assert np.all(np.isinf(rangelib.OccupancyGrid(np.zeros((3, 4), bool)).distance_transform()))
