"""Broken map and log files give one clear line naming the file (and line where there is one)."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from shared_data import DATA

from localizer.errors import LocalizerError
from localizer.io.cmu_log import read_cmu_log
from localizer.io.maps import load_map


@pytest.mark.parametrize(
    "name, data, message",
    [
        ("maxval0.pgm", b"P5 4 4 0\n" + bytes(16), "maxval"),
        ("maxval70000.pgm", b"P5 4 4 70000\n" + bytes(32), "maxval"),
        ("bomb.pgm", b"P5 200000 200000 255\n" + bytes(100), "image too large"),
        ("text.pgm", b"P2 2 2 255\n1 2 x 4\n", "cannot read image"),
        ("empty.png", b"", "cannot read image"),
    ],
)
def test_broken_images(tmp_path: Path, name: str, data: bytes, message: str) -> None:
    (tmp_path / name).write_bytes(data)
    with pytest.raises(LocalizerError, match=message) as error:
        load_map(tmp_path / name, resolution=0.1)
    assert str(tmp_path / name) in str(error.value) and "\n" not in str(error.value)


def test_a_float_tiff_of_0_to_1_is_read_as_brightness(tmp_path: Path) -> None:
    values = np.ones((10, 20), dtype=np.float32)
    values[:, :5] = 0.0  # a dark (occupied) band on the left
    Image.fromarray(values).save(tmp_path / "f.tif")
    map = load_map(tmp_path / "f.tif", resolution=0.1)
    assert map.occupied[:, :5].all() and map.free[:, 5:].all()


def _yaml(tmp_path: Path, text: str, encoding: str = "utf-8") -> Path:
    Image.fromarray(np.full((4, 4), 254, dtype=np.uint8)).save(tmp_path / "m.png")
    path = tmp_path / "m.yaml"
    path.write_text(text, encoding=encoding)
    return path


BASE = "image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\n"


def test_yaml_in_utf16_reads_and_latin1_names_its_line(tmp_path: Path) -> None:
    assert load_map(_yaml(tmp_path, "# café\n" + BASE, "utf-16")).shape == (4, 4)
    with pytest.raises(LocalizerError, match=r"m\.yaml:4: not UTF-8 text \(byte 0xe9\)"):
        load_map(_yaml(tmp_path, BASE + "# café\n", "latin-1"))


@pytest.mark.parametrize(
    "extra, message",
    [
        ("resolution: 1e308\n", "resolution must be > 0 and at most"),
        ("occupied_thresh: 2\n", "thresholds must satisfy"),
        ("origin: [1e300, 0, 0]\n", "origin"),
    ],
)
def test_yaml_values_out_of_range_name_the_file(tmp_path: Path, extra: str, message: str) -> None:
    text = "\n".join(line for line in BASE.splitlines() if line.split(":")[0] != extra.split(":")[0]) + "\n" + extra
    with pytest.raises(LocalizerError, match=message) as error:
        load_map(_yaml(tmp_path, text))
    assert "m.yaml" in str(error.value)


def _dat(tmp_path: Path, resolution: str = "10", value: str = "0.5") -> Path:
    rows = "\n".join(" ".join([value if (i, j) == (1, 2) else "1.0" for j in range(4)]) for i in range(3))
    path = tmp_path / "m.dat"
    path.write_text(f"robot_specifications->resolution {resolution}\nrobot_specifications->global_mapsize_x 30\n"
                    f"global_map[0]: 4 3\n{rows}\n")
    return path


def test_dat_value_errors_name_their_line(tmp_path: Path) -> None:
    with pytest.raises(LocalizerError, match=r"m\.dat:5: map value 'abc' is not a number"):
        load_map(_dat(tmp_path, value="abc"))
    with pytest.raises(LocalizerError, match=r"m\.dat:1: resolution must be > 0 cm"):
        load_map(_dat(tmp_path, resolution="0"))


def test_a_huge_range_is_a_malformed_line(tmp_path: Path) -> None:
    with gzip.open(DATA / "cmu-wean" / "robotdata1.log.gz", "rt") as log:
        lines = [next(log) for _ in range(40)]
    first_scan = next(i for i, line in enumerate(lines) if line.startswith("L"))
    fields = lines[first_scan].split()
    fields[10] = "1e308"
    lines[first_scan] = " ".join(fields) + "\n"
    (tmp_path / "big.log").write_text("".join(lines))
    with pytest.raises(LocalizerError, match=rf"big\.log:{first_scan + 1}: malformed log line: a range is over"):
        list(read_cmu_log(tmp_path / "big.log"))


def test_a_huge_header_is_refused_even_when_pillow_allows_any_size(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", None)  # as rangelib.bench sets it for the scale maps
    (tmp_path / "bomb.pgm").write_bytes(b"P5 200000 200000 255\n" + bytes(100))
    with pytest.raises(LocalizerError, match=r"bomb\.pgm: image too large: 200000 x 200000 pixels"):
        load_map(tmp_path / "bomb.pgm", resolution=0.1)
