"""The cache of built ray casters: hit the second time with identical answers, keyed by everything
the structure depends on, and an entry that is corrupt, stale or built for another grid is built
again, never used."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import rangelib

from localizer import caster_cache
from localizer.caster_cache import cached_caster, default_directory, entry_key
from localizer.core.grid_map import Map

MAX_RANGE = 12.0


def room(shift: int = 0) -> Map:
    """A 6 x 4 m room at 5 cm with a table (moved by ``shift`` cells), origin (-1, -1, 0)."""
    occupied = np.zeros((80, 120), dtype=bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    occupied[20:30, 40 + shift : 60 + shift] = True
    return Map.from_occupancy(occupied, 0.05, (-1.0, -1.0, 0.0))


def rays(count: int = 2000) -> np.ndarray:
    """Random rays (count, 3) from inside the room: x, y metres, heading radians."""
    rng = np.random.default_rng(5)
    return np.column_stack([rng.uniform(-0.9, 4.9, count), rng.uniform(-0.9, 2.9, count), rng.uniform(-np.pi, np.pi, count)])


def ranges(caster) -> np.ndarray:
    return np.asarray(caster.calc_range_many(rays()))


def entry(directory: Path) -> tuple[Path, Path]:
    (data,) = directory.glob("*.bin")
    return data, data.with_suffix(".json")


@pytest.mark.parametrize("method", ["cddt", "pcddt", "glt"])
def test_the_second_build_is_read_from_the_cache_and_answers_the_same(tmp_path: Path, method: str) -> None:
    grid = room().grid
    built, hit = cached_caster(grid, method, MAX_RANGE, 90, tmp_path)
    assert not hit and len(list(tmp_path.glob("*.bin"))) == 1
    loaded, hit = cached_caster(grid, method, MAX_RANGE, 90, tmp_path)
    assert hit and type(loaded) is type(built)
    assert loaded.theta_bins == 90 and loaded.max_range == MAX_RANGE
    assert getattr(loaded, "pruned", False) == (method == "pcddt")
    np.testing.assert_array_equal(ranges(loaded), ranges(built))


def test_exact_methods_are_built_and_not_stored(tmp_path: Path) -> None:
    caster, hit = cached_caster(room().grid, "bl", MAX_RANGE, 0, tmp_path)
    assert isinstance(caster, rangelib.Bresenham) and not hit
    assert not tmp_path.exists() or not any(tmp_path.iterdir())


def test_the_key_changes_with_every_input_of_the_build() -> None:
    grid = room().grid
    key = entry_key(grid, "cddt", 90, MAX_RANGE)
    assert entry_key(room().grid, "cddt", 90, MAX_RANGE) == key  # the same inputs, another object
    others = [
        entry_key(room(shift=1).grid, "cddt", 90, MAX_RANGE),  # other cells
        entry_key(Map.from_occupancy(room().occupied, 0.05, (-1.0, -0.5, 0.0)).grid, "cddt", 90, MAX_RANGE),
        entry_key(Map.from_occupancy(room().occupied, 0.1, (-1.0, -1.0, 0.0)).grid, "cddt", 90, MAX_RANGE),
        entry_key(grid, "pcddt", 90, MAX_RANGE),
        entry_key(grid, "cddt", 91, MAX_RANGE),
        entry_key(grid, "cddt", 90, MAX_RANGE + 1e-9),
    ]
    assert len({key, *others}) == 1 + len(others)


def test_a_corrupt_structure_file_is_built_again(tmp_path: Path) -> None:
    grid = room().grid
    built, _ = cached_caster(grid, "cddt", MAX_RANGE, 90, tmp_path)
    data, _ = entry(tmp_path)
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2] ^= 0x40  # one bit in the table: the file's structure stays valid
    data.write_bytes(bytes(raw))
    again, hit = cached_caster(grid, "cddt", MAX_RANGE, 90, tmp_path)
    assert not hit
    np.testing.assert_array_equal(ranges(again), ranges(built))
    assert cached_caster(grid, "cddt", MAX_RANGE, 90, tmp_path)[1]  # the rebuilt entry is good


@pytest.mark.parametrize("damage", ["truncated", "no checksum", "bad checksum file", "empty"])
def test_a_damaged_entry_is_built_again(tmp_path: Path, damage: str) -> None:
    grid = room().grid
    built, _ = cached_caster(grid, "cddt", MAX_RANGE, 90, tmp_path)
    data, meta = entry(tmp_path)
    if damage == "truncated":
        data.write_bytes(data.read_bytes()[:-100])
    elif damage == "no checksum":
        meta.unlink()
    elif damage == "bad checksum file":
        meta.write_text("{not json")
    else:
        data.write_bytes(b"")
    again, hit = cached_caster(grid, "cddt", MAX_RANGE, 90, tmp_path)
    assert not hit
    np.testing.assert_array_equal(ranges(again), ranges(built))


def test_an_intact_file_of_another_grid_under_this_key_is_refused(tmp_path: Path) -> None:
    # A file whose checksum holds but that rangelib built for other cells (as a stale entry
    # would be): loading refuses it, and the structure is built for this grid.
    other, here = room(shift=20).grid, room().grid
    cached_caster(other, "cddt", MAX_RANGE, 90, tmp_path)
    data, meta = entry(tmp_path)
    key = entry_key(here, "cddt", 90, MAX_RANGE)
    data.rename(tmp_path / f"{key}.bin")
    meta.rename(tmp_path / f"{key}.json")
    caster, hit = cached_caster(here, "cddt", MAX_RANGE, 90, tmp_path)
    assert not hit
    np.testing.assert_array_equal(ranges(caster), ranges(rangelib.CDDT(here, MAX_RANGE, 90)))


def test_an_entry_with_other_parameters_under_this_key_is_refused(tmp_path: Path) -> None:
    grid = room().grid
    cached_caster(grid, "cddt", MAX_RANGE + 5, 90, tmp_path)  # another range cap: another key
    data, meta = entry(tmp_path)
    key = entry_key(grid, "cddt", 90, MAX_RANGE)
    data.rename(tmp_path / f"{key}.bin")
    meta.rename(tmp_path / f"{key}.json")
    caster, hit = cached_caster(grid, "cddt", MAX_RANGE, 90, tmp_path)
    assert not hit and caster.max_range == MAX_RANGE


def test_a_cache_that_cannot_be_written_still_gives_the_caster(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    caster, hit = cached_caster(room().grid, "cddt", MAX_RANGE, 90, blocker / "casters")
    assert not hit and caster.theta_bins == 90


def test_the_least_recently_used_entries_go_past_the_budget(tmp_path: Path, monkeypatch) -> None:
    grids = [room(shift=s).grid for s in (0, 10, 20)]
    for i, grid in enumerate(grids[:2]):
        cached_caster(grid, "cddt", MAX_RANGE, 90, tmp_path)
        os.utime(tmp_path / f"{entry_key(grid, 'cddt', 90, MAX_RANGE)}.json", (1000.0 + i, 1000.0 + i))
    stale = tmp_path / "abandoned.bin0123.partial"
    stale.write_bytes(b"x")
    os.utime(stale, (1000.0, 1000.0))
    size = max(p.stat().st_size for p in tmp_path.glob("*.bin"))
    monkeypatch.setattr(caster_cache, "MAX_TOTAL_BYTES", 2 * size + size // 2)  # room for two entries
    cached_caster(grids[2], "cddt", MAX_RANGE, 90, tmp_path)
    kept = {p.stem for p in tmp_path.glob("*.bin")}
    assert kept == {entry_key(g, "cddt", 90, MAX_RANGE) for g in grids[1:]}  # the oldest went
    assert not (tmp_path / f"{entry_key(grids[0], 'cddt', 90, MAX_RANGE)}.json").exists()
    assert not stale.exists()
    assert json.loads(next(tmp_path.glob("*.json")).read_text())["theta_bins"] == 90


def test_the_directory_follows_xdg_cache_home(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert default_directory() == tmp_path / "localizer" / "casters"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/dir")  # invalid by the specification: ignored
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_directory() == tmp_path / "home" / ".cache" / "localizer" / "casters"
