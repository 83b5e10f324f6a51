"""The map loaders' refusals: every malformed input is a LocalizerError that names the file, the
line when there is one, and what is wrong; and the images read as the pixels say."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from localizer.errors import LocalizerError
from localizer.io.maps import load_map

GOOD_YAML = "image: m.png\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\n"


@pytest.fixture()
def image_dir(tmp_path: Path) -> Path:
    """A folder with a 4 x 6 grey image ``m.png``: left half black (occupied), right half white."""
    pixels = np.full((4, 6), 255, np.uint8)
    pixels[:, :3] = 0
    Image.fromarray(pixels).save(tmp_path / "m.png")
    return tmp_path


@pytest.mark.parametrize(
    "text, message",
    [
        ("image: m.png\nresolution: true\norigin: [0, 0, 0]\n", r"resolution must be a number, got True"),
        ("image: m.png\nresolution: [1]\norigin: [0, 0, 0]\n", r"resolution must be a number"),
        ("image: m.png\nresolution: .nan\norigin: [0, 0, 0]\n", r"resolution must be finite"),
        ("image: m.png\nresolution: 0.1\norigin: [0, 0]\n", r"origin must be \[x, y, yaw\]"),
        ("image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 2\n", r"negate must be 0 or 1, got 2"),
        ("image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\nmode: raw\n", r"map mode 'raw' is not supported"),
        ("image: m.png\nresolution: 0.1\n", r"missing key\(s\): origin"),
        ("- image\n- m.png\n", r"expected a YAML mapping"),
        ("image: other.png\nresolution: 0.1\norigin: [0, 0, 0]\n", r"image file not found"),
        ("image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\noccupied_thresh: high\n", r"occupied_thresh must be a number"),
        ("image: m.png\nresolution: 0.1\norigin: [1.0e9, 0, 0]\n", r"origin .* from 0: metres expected"),
        ("image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\n" + "x: " + "[" * 2000 + "]" * 2000 + "\n",
         r"not valid YAML: nested too deeply"),
    ],
)
def test_a_malformed_yaml_map_is_refused_with_its_reason(image_dir: Path, text: str, message: str) -> None:
    (image_dir / "m.yaml").write_text(text)
    with pytest.raises(LocalizerError, match=message) as error:
        load_map(image_dir / "m.yaml")
    assert "m.yaml" in str(error.value)


def test_a_yaml_map_reads_as_its_pixels(image_dir: Path) -> None:
    (image_dir / "m.yaml").write_text(GOOD_YAML)
    map = load_map(image_dir / "m.yaml")
    assert map.occupied[:, :3].all() and map.free[:, 3:].all() and map.resolution == 0.1
    (image_dir / "n.yaml").write_text(GOOD_YAML + "negate: 1\n")
    negated = load_map(image_dir / "n.yaml")  # light pixels occupied
    np.testing.assert_array_equal(negated.occupied, map.free)


def test_an_unreadable_yaml_file_is_refused(image_dir: Path) -> None:
    (image_dir / "dir.yaml").mkdir()
    with pytest.raises(LocalizerError, match="map file not found"):
        load_map(image_dir / "dir.yaml")


def test_negate_is_for_image_maps_only(tmp_path: Path) -> None:
    (tmp_path / "m.dat").write_text("robot_specifications->resolution 10\nglobal_map[0]: 1 1\n1\n")
    with pytest.raises(LocalizerError, match="negate applies to image maps"):
        load_map(tmp_path / "m.dat", negate=True)


def float_image(path: Path, values: np.ndarray) -> Path:
    Image.fromarray(values.astype(np.float32), mode="F").save(path)
    return path


@pytest.mark.parametrize(
    "values, message",
    [
        (np.array([[0.0, np.nan]]), "non-finite pixel values"),
        (np.array([[0.0, 70000.0]]), "pixel values up to 70000"),
        (np.array([[-1.0, 0.5]]), "negative pixel values"),
    ],
)
def test_a_float_image_out_of_every_range_is_refused(tmp_path: Path, values: np.ndarray, message: str) -> None:
    with pytest.raises(LocalizerError, match=message):
        load_map(float_image(tmp_path / "m.tif", values), resolution=0.1)


@pytest.mark.parametrize("top, scale", [(1.0, 1.0), (200.0, 255.0), (1000.0, 65535.0)])
def test_a_float_image_is_scaled_by_its_own_range(tmp_path: Path, top: float, scale: float) -> None:
    # A float image of 0..1 stays 0..1, of up to 255 is 8-bit, else 16-bit: pixel 0 is black
    # (occupied), the brightest pixel is free only when it is near white on that scale.
    values = np.array([[0.0, top]])
    map = load_map(float_image(tmp_path / "m.tif", values), resolution=0.1)
    assert map.occupied[0, 0]
    assert map.free[0, 1] == (top / scale > 1 - 0.196)


def test_an_image_too_large_for_pillow_is_refused(tmp_path: Path, monkeypatch) -> None:
    Image.fromarray(np.zeros((64, 64), np.uint8)).save(tmp_path / "m.png")
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 1000)  # Pillow's bomb limit: twice this errors
    with pytest.raises(LocalizerError, match="image too large"):
        load_map(tmp_path / "m.png", resolution=0.1)


DAT_HEADER = "robot_specifications->resolution 10\n"


@pytest.mark.parametrize(
    "text, message",
    [
        (DAT_HEADER + "global_map[0]: two 2\n0 0\n0 0\n", r"m.dat:2: expected 'global_map\[0\]: SIZE_Y SIZE_X'"),
        (DAT_HEADER + "global_map[0]: 0 2\n", r"m.dat:2: map size must be positive"),
        ("global_map[0]: 2 2\n0 0\n0 0\n", r"header has no robot_specifications->resolution"),
        ("robot_specifications->resolution 0\nglobal_map[0]: 1 1\n1\n", r"m.dat:1: resolution must be > 0 cm"),
        (DAT_HEADER + "global_map[0]: 2 2\n0 0\n0 1e999\n", r"m.dat:4: map values must be -1 or in \[0, 1\]"),
        (DAT_HEADER + "global_map[0]: 2 2\n0 0\n0 1.5\n", r"m.dat:4: map values must be -1 or in \[0, 1\]"),
        (DAT_HEADER + "global_map[0]: 2 2\n0 0\n0 x\n", r"m.dat:4: map value 'x' is not a number"),
    ],
)
def test_a_malformed_dat_map_is_refused_at_its_line(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "m.dat").write_text(text)
    with pytest.raises(LocalizerError, match=message):
        load_map(tmp_path / "m.dat")
