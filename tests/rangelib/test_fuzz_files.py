"""Fuzzing the structure files: a saved CDDT or GiantLUT, truncated, its bytes or header fields
patched, junk appended. Loading it either works, and the loaded structure answers with defined
ranges, or raises OSError / ValueError naming the file: never a crash, a hang or a huge
allocation first."""

from __future__ import annotations

import struct
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rangelib

HEADER = 88  # bytes: magic, kind, version, shape, theta_bins, resolution, origin, range, hash, flags
INT32_FIELDS = [16, 20, 24, 28, 80]  # version, height, width, theta_bins, flags
DOUBLE_FIELDS = [32, 40, 48, 56, 64]  # resolution, origin x, y, theta, max_range
KINDS = {"CDDT": (rangelib.CDDT, 2), "GiantLUT": (rangelib.GiantLUT, 2)}  # class, element bytes


@lru_cache(maxsize=None)
def grid() -> rangelib.OccupancyGrid:
    occupied = np.random.default_rng(11).random((9, 13)) < 0.2
    return rangelib.OccupancyGrid(occupied, 0.1, (0.5, -0.25, 0.3))


@lru_cache(maxsize=None)
def saved(kind: str, tmp: str) -> bytes:
    from pathlib import Path

    path = Path(tmp) / f"original.{kind}"
    KINDS[kind][0](grid(), 1.0, theta_bins=24).save(path)
    return path.read_bytes()


def array_length_offsets(data: bytes, kind: str) -> list[int]:
    """Where the files' arrays store their lengths (uint64 before each array)."""
    first = HEADER
    if kind == "GiantLUT":
        return [first]
    (n,) = struct.unpack_from("<Q", data, first)
    return [first, first + 8 + 4 * n]  # CDDT: line offsets (uint32), then coordinates


@st.composite
def corruptions(draw, data: bytes, kind: str) -> bytes:
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        how = draw(st.sampled_from(["truncate", "bytes", "int32", "double", "length", "append"]))
        if how == "truncate":
            del out[draw(st.integers(0, max(0, len(out) - 1))):]
        elif how == "bytes":
            for _ in range(draw(st.integers(1, 8))):
                at = draw(st.one_of(st.integers(0, HEADER + 16), st.integers(0, len(data) - 1)))
                if at < len(out):
                    out[at] = draw(st.integers(0, 255))
        elif how == "int32" and len(out) >= HEADER:
            value = draw(st.one_of(st.sampled_from([0, -1, 1, 2**31 - 1, -(2**31), 10**6, 24, 48]),
                                   st.integers(-(2**31), 2**31 - 1)))
            struct.pack_into("<i", out, draw(st.sampled_from(INT32_FIELDS)), value)
        elif how == "double" and len(out) >= HEADER:
            value = draw(st.one_of(st.sampled_from([0.0, -1.0, float("nan"), float("inf"), 1e308, 1e-300, 5.0]),
                                   st.floats()))
            struct.pack_into("<d", out, draw(st.sampled_from(DOUBLE_FIELDS)), value)
        elif how == "length":
            offsets = [o for o in array_length_offsets(data, kind) if o + 8 <= len(out)]
            if offsets:
                value = draw(st.one_of(st.sampled_from([0, 1, 2**63, 2**64 - 1, 2**32]), st.integers(0, 2**64 - 1)))
                struct.pack_into("<Q", out, draw(st.sampled_from(offsets)), value)
        else:
            out += draw(st.binary(min_size=1, max_size=64))
    return bytes(out)


def check_load(kind: str, path, data: bytes) -> None:
    path.write_bytes(data)
    try:
        loaded = KINDS[kind][0].load(path, grid())
    except (OSError, ValueError) as e:
        assert str(path) in str(e), f"{type(e).__name__} does not name the file: {e}"
        return
    rng = np.random.default_rng(0)
    poses = np.c_[rng.uniform(0.0, 1.8, (50, 2)), rng.uniform(-4, 4, 50)]
    ranges = loaded.calc_range_many(poses, out=np.empty(50))
    assert np.all((ranges >= 0) & (ranges <= loaded.max_range))
    fan = loaded.calc_range_repeat_angles(poses, np.linspace(-1, 1, 7), out=np.empty((50, 7)))
    assert np.all((fan >= 0) & (fan <= loaded.max_range))


FAST = settings(max_examples=150, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
THOROUGH = settings(max_examples=1500, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@pytest.mark.parametrize("kind", KINDS)
@FAST
@given(data=st.data())
def test_corrupt_structure_files_are_refused_by_name(kind, tmp_path, data):
    original = saved(kind, str(tmp_path.parent))
    check_load(kind, tmp_path / f"corrupt.{kind}", data.draw(corruptions(original, kind)))


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
@THOROUGH
@given(data=st.data())
def test_corrupt_structure_files_are_refused_by_name_thoroughly(kind, tmp_path, data):
    original = saved(kind, str(tmp_path.parent))
    check_load(kind, tmp_path / f"corrupt.{kind}", data.draw(corruptions(original, kind)))


@pytest.mark.parametrize("kind", KINDS)
def test_an_intact_file_loads(kind, tmp_path):
    path = tmp_path / "intact"
    path.write_bytes(saved(kind, str(tmp_path.parent)))
    loaded = KINDS[kind][0].load(path, grid())
    assert loaded.theta_bins == 24 and loaded.max_range == 1.0
