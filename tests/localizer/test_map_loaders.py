"""load_map against the shared maps (ROS YAML, CMU .dat.gz, plain images) and bad files."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from localizer.errors import LocalizerError
from localizer.io.maps import load_map
from shared_data import DATA

STATA = DATA / "mit-stata"


def image_cell(height: int, image_row: int, col: int) -> tuple[int, int]:
    """Grid cell of an image pixel: the image's top row is the grid's last row."""
    return height - 1 - image_row, col


def test_basement_fixed_yaml():
    m = load_map(STATA / "basement_fixed.map.yaml")
    assert m.shape == (1300, 1300)
    assert m.resolution == 0.0504
    assert m.origin == (25.9, 48.5, 3.14)
    # Pixels looked up in basement_fixed.png: (252, 47) is 0 (black), (253, 48) is 255, (0, 0) is 204.
    assert m.occupied[image_cell(1300, 252, 47)]
    assert m.free[image_cell(1300, 253, 48)]
    assert m.unknown[image_cell(1300, 0, 0)]  # p = 51/255 = 0.2 is between the thresholds


def test_yaw_origin_places_cells_in_the_world():
    m = load_map(STATA / "basement_fixed.map.yaml")
    row, col = image_cell(1300, 253, 48)
    yaw = 3.14
    local = np.array([(col + 0.5) * 0.0504, (row + 0.5) * 0.0504])
    world = np.array([25.9, 48.5]) + np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]) @ local
    rows, cols, inside = m.cell_index(world[None])
    assert inside[0] and (rows[0], cols[0]) == (row, col)
    assert m.is_free(world[None])[0]
    assert world[0] < 25.9 - 2.0 and world[1] < 48.5 - 50.0  # the grid extends towards -x and -y
    corners = m.cell_to_world(np.array([[0.0, 0.0], [1300.0, 1300.0]]))
    side = 1300 * 0.0504
    np.testing.assert_allclose(corners[0], [25.9, 48.5], atol=1e-12)
    far = np.array([25.9 + side * (np.cos(yaw) - np.sin(yaw)), 48.5 + side * (np.sin(yaw) + np.cos(yaw))])
    np.testing.assert_allclose(corners[1], far, atol=1e-9)


def test_test_map_is_flipped():
    m = load_map(STATA / "test_map.yaml")
    assert m.shape == (48, 50) and m.origin == (1.75, 1.25, 3.14)
    # test_map.png: image row 11 is black (0) from column 17 to 25, row 12 there is grey 188
    # (p = 0.26, unknown), rows 1..10 have black columns 24 and 25 only; the top image row is all
    # black, the bottom one is black at column 0 and from column 13 on.
    assert m.occupied[image_cell(48, 11, 17)] and m.occupied[image_cell(48, 11, 25)]
    assert m.unknown[image_cell(48, 12, 20)]
    assert m.free[image_cell(48, 5, 20)] and m.occupied[image_cell(48, 5, 24)]
    assert m.occupied[-1].all()
    np.testing.assert_array_equal(np.flatnonzero(~m.occupied[0]), np.arange(1, 13))
    assert not m.occupied[image_cell(48, 11, 10)]


def test_overrides():
    base = load_map(STATA / "test_map.yaml")
    negated = load_map(STATA / "test_map.yaml", negate=True)
    np.testing.assert_array_equal(negated.free, base.occupied)  # only black pixels: v = 0
    assert np.all(negated.occupied[base.free])
    assert negated.occupied[image_cell(48, 12, 20)]  # grey 188 negated: p = 0.74
    lower = load_map(STATA / "test_map.yaml", occupied_thresh=0.5)  # grey 95 at (24, 18): p = 0.627
    assert lower.occupied[image_cell(48, 24, 18)] and base.unknown[image_cell(48, 24, 18)]
    moved = load_map(STATA / "test_map.yaml", origin=(0.0, 0.0, 0.0), resolution=0.1)
    assert moved.origin == (0.0, 0.0, 0.0) and moved.resolution == 0.1
    passable = load_map(STATA / "test_map.yaml", unknown_blocks=False)
    row, col = image_cell(48, 12, 20)
    assert passable.grid.occupied[row, col] == False and base.grid.occupied[row, col]  # noqa: E712


def test_building_31_grey_levels():
    m = load_map(STATA / "building_31.yaml")
    assert m.shape == (648, 693) and m.resolution == 0.05 and m.origin == (-26.0, -11.0, 0.0)
    grey = np.flipud(np.asarray(Image.open(STATA / "building_31.png")))
    np.testing.assert_array_equal(m.occupied, grey <= 64)  # p(64) = 0.75 > 0.65
    np.testing.assert_array_equal(m.free, grey == 255)  # p(191) = 0.25 is not < 0.196


def test_wean_dat():
    m = load_map(DATA / "cmu-wean" / "wean.dat.gz")
    assert m.shape == (800, 800) and m.resolution == pytest.approx(0.1) and m.origin == (0.0, 0.0, 0.0)
    # Looked up in wean.dat.gz: map line 56, value 417 is 1.000; line 62, value 414 is 0.000;
    # line 52, value 440 is 0.702 (occupancy 0.298: unknown); line 0, value 0 is -1.
    def cell(line, value):
        return m.cell_index(np.array([[(line + 0.5) * 0.1, (value + 0.5) * 0.1]]))

    for (line, value), mask in [((56, 417), m.free), ((62, 414), m.occupied), ((52, 440), m.unknown), ((0, 0), m.unknown)]:
        rows, cols, inside = cell(line, value)
        assert inside[0] and (rows[0], cols[0]) == (value, line) and mask[value, line]


def write_dat(path: Path, values: np.ndarray, header_x=None, announce=None) -> None:
    """A beesoft map with values[i, j] on line i (x), value j (y)."""
    size_x, size_y = values.shape
    lines = [
        f"robot_specifications->global_mapsize_x  {header_x if header_x is not None else size_x * 10}",
        f"robot_specifications->global_mapsize_y  {size_y * 10}",
        "robot_specifications->resolution 10",
        "",
        f"global_map[0]: {announce or f'{size_y} {size_x}'}",
    ] + [" ".join(f"{v:.3f}" for v in row) for row in values]
    path.write_text("\n".join(lines) + "\n")


def test_small_dat_orientation(tmp_path):
    values = np.ones((4, 3))  # 4 lines (x), 3 values each (y)
    values[3, 0] = 0.0  # x = 3, y = 0: occupied
    values[0, 2] = -1.0  # x = 0, y = 2: unknown
    write_dat(tmp_path / "small.dat", values)
    m = load_map(tmp_path / "small.dat")
    assert m.shape == (3, 4)
    assert m.occupied[0, 3] and m.occupied.sum() == 1
    assert m.unknown[2, 0] and m.unknown.sum() == 1
    with gzip.open(tmp_path / "small.dat.gz", "wt") as f:
        f.write((tmp_path / "small.dat").read_text())
    np.testing.assert_array_equal(load_map(tmp_path / "small.dat.gz").occupied, m.occupied)


def test_dat_errors(tmp_path):
    values = np.ones((4, 3))
    write_dat(tmp_path / "header.dat", values, header_x=500)
    with pytest.raises(LocalizerError, match=r"header.dat:1: global_mapsize_x"):
        load_map(tmp_path / "header.dat")
    write_dat(tmp_path / "short.dat", values, header_x=60, announce="3 6")
    with pytest.raises(LocalizerError, match="announces 6 map lines"):
        load_map(tmp_path / "short.dat")
    write_dat(tmp_path / "ragged.dat", values)
    text = (tmp_path / "ragged.dat").read_text().splitlines()
    text[6] += " 1.000"
    (tmp_path / "ragged.dat").write_text("\n".join(text))
    with pytest.raises(LocalizerError, match=r"ragged.dat:7: expected 3 values"):
        load_map(tmp_path / "ragged.dat")
    (tmp_path / "junk.dat").write_text("hello world\n")
    with pytest.raises(LocalizerError, match=r"junk.dat:1"):
        load_map(tmp_path / "junk.dat")


def test_plain_images(tmp_path):
    m = load_map(DATA / "cddt-maps" / "synthetic.map.png", resolution=0.05)
    assert m.shape == (1024, 1024) and m.origin == (0.0, 0.0, 0.0)
    ink = np.flipud(~np.asarray(Image.open(DATA / "cddt-maps" / "synthetic.map.png")))
    np.testing.assert_array_equal(m.occupied, ink)  # a 1-bit image: black pixels occupied
    rgb = np.full((2, 3, 3), 255, np.uint8)
    rgb[0, 0] = (255, 0, 0)  # grey 85: p = 0.67, occupied
    rgb[1, 2] = (0, 255, 255)  # grey 170: p = 0.33, unknown
    Image.fromarray(rgb).save(tmp_path / "colour.png")
    c = load_map(tmp_path / "colour.png", resolution=1.0)
    assert c.occupied[1, 0] and c.occupied.sum() == 1
    assert c.unknown[0, 2] and c.unknown.sum() == 1
    with pytest.raises(LocalizerError, match="needs a resolution"):
        load_map(tmp_path / "colour.png")


def test_yaml_errors(tmp_path):
    with pytest.raises(LocalizerError, match="not found"):
        load_map(tmp_path / "nothing.yaml")
    (tmp_path / "bad.yaml").write_text("image: [unclosed\n")
    with pytest.raises(LocalizerError, match="not valid YAML"):
        load_map(tmp_path / "bad.yaml")
    (tmp_path / "partial.yaml").write_text("image: map.png\n")
    with pytest.raises(LocalizerError, match="resolution, origin"):
        load_map(tmp_path / "partial.yaml")
    (tmp_path / "noimage.yaml").write_text("image: map.png\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(LocalizerError, match="image file not found"):
        load_map(tmp_path / "noimage.yaml")
    Image.fromarray(np.full((4, 4), 255, np.uint8)).save(tmp_path / "map.png")
    for extra, message in [
        ("occupied_thresh: 1.5\n", "thresholds"),
        ("free_thresh: 0.8\n", "thresholds"),
        ("resolution: -1\n", "resolution must be > 0"),
        ("origin: [1, 2]\n", "origin"),
        ("mode: raw\n", "not supported"),
    ]:
        base = {"image": "map.png", "resolution": "0.05", "origin": "[0, 0, 0]"}
        key = extra.split(":")[0]
        base.pop(key, None)
        text = "".join(f"{k}: {v}\n" for k, v in base.items()) + extra
        (tmp_path / "case.yaml").write_text(text)
        with pytest.raises(LocalizerError, match=message):
            load_map(tmp_path / "case.yaml")
    (tmp_path / "good.yaml").write_text("image: map.png\nresolution: 0.05\norigin: [0, 0, 0]\n")
    assert load_map(tmp_path / "good.yaml").free.all()
    (tmp_path / "map.txt").write_text("")
    with pytest.raises(LocalizerError, match="unknown map format"):
        load_map(tmp_path / "map.txt")
