"""Fuzzed inputs of every reader: arbitrary and corrupted bytes and fields raise LocalizerError
(one line naming the file) or read; never another exception, a warning, or a hang."""

from __future__ import annotations

import io
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from bags import write_scan_bag
from hypothesis import HealthCheck, given, settings, strategies as st
from PIL import Image

from localizer.errors import LocalizerError
from localizer.io.cmu_log import read_cmu_log
from localizer.io.maps import load_map
from localizer.io.ros_bag import BagReader

FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _image_bytes(format: str) -> bytes:
    pixels = np.full((6, 8), 254, dtype=np.uint8)
    pixels[2:4, 3:6] = 0
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format=format)
    return buffer.getvalue()


DAT = (b"robot_specifications->resolution 10\nrobot_specifications->global_mapsize_x 30\n"
       b"global_map[0]: 4 3\n1 1 0.5 -1\n1 0 1 1\n0.2 1 1 1\n")
LOG = (b"O -94.2 -139.0 -1.34 0.025\n"
       b"L -94.2 -139.0 -1.34 -88.6 -163.5 -1.34 " + b" ".join([b"66"] * 180) + b" 0.03\n"
       b"O -94.3 -139.0 -1.34 0.1\n")


def _corrupt(seed: bytes) -> st.SearchStrategy[bytes]:
    """Arbitrary bytes, or ``seed`` with some bytes replaced, some inserted, and/or truncated."""

    @st.composite
    def mutated(draw: Callable[..., Any]) -> bytes:
        data = bytearray(seed)
        for _ in range(draw(st.integers(0, 6))):
            at = draw(st.integers(0, max(len(data) - 1, 0)))
            if draw(st.booleans()) and data:
                data[at] = draw(st.integers(0, 255))
            else:
                data[at:at] = draw(st.binary(min_size=1, max_size=8))
        cut = draw(st.integers(0, len(data)))
        return bytes(data[:cut]) if draw(st.booleans()) else bytes(data)

    return st.one_of(st.binary(max_size=300), mutated())


def _check(path: Path, read: Callable[[Path], object]) -> None:
    try:
        read(path)
    except LocalizerError as error:
        message = str(error)
        assert "\n" not in message, message
        assert path.name in message, message


def _in_file(name: str, data: bytes, read: Callable[[Path], object]) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        path.write_bytes(data)
        Path(folder, "m.png").write_bytes(_image_bytes("PNG"))  # what a fuzzed YAML may point at
        _check(path, read)


@FUZZ
@given(_corrupt(_image_bytes("PNG")))
def test_png(data: bytes) -> None:
    _in_file("map.png", data, lambda path: load_map(path, resolution=0.05))


@FUZZ
@given(_corrupt(b"P5 8 6 255\n" + bytes(range(48))))
def test_pgm(data: bytes) -> None:
    _in_file("map.pgm", data, lambda path: load_map(path, resolution=0.05))


@FUZZ
@given(_corrupt(DAT))
def test_dat(data: bytes) -> None:
    _in_file("map.dat", data, load_map)


_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30), st.floats(allow_nan=True),
                     st.text(max_size=12), st.just("m.png"))
_FIELDS = st.dictionaries(
    st.sampled_from(["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode", "x"]),
    st.one_of(_SCALARS, st.lists(_SCALARS, max_size=4)),
)


@FUZZ
@given(st.one_of(_FIELDS.map(lambda fields: yaml.safe_dump(fields).encode()),
                 _corrupt(b"image: m.png\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n")))
def test_map_yaml(data: bytes) -> None:
    _in_file("map.yaml", data, load_map)


@FUZZ
@given(_corrupt(LOG))
def test_cmu_log(data: bytes) -> None:
    _in_file("robot.log", data, lambda path: list(read_cmu_log(path)))


def _bag_bytes() -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        path = write_scan_bag(Path(folder) / "b.bag", [1.0, 2.0, 3.0], angle_min=-0.1, increment=0.1, range_min=0.1,
                              range_max=10.0, ros=1)
        return path.read_bytes()


BAG = _bag_bytes()


@FUZZ
@given(_corrupt(BAG))
def test_ros1_bag(data: bytes) -> None:
    def read(path: Path) -> None:
        with BagReader(path) as reader:
            list(reader)

    _in_file("drive.bag", data, read)
