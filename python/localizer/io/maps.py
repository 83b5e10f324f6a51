"""Map files -> :class:`~localizer.core.grid_map.Map`.

:func:`load_map` reads ROS map_server YAML + image, CMU beesoft ``.dat`` / ``.dat.gz`` and plain
images (formats and conventions in DESIGN.md, "Map files").
"""

from __future__ import annotations

import gzip
import struct
import zlib
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from localizer.core.grid_map import Map
from localizer.errors import LocalizerError
from localizer.io.yaml_file import read_yaml

# map_server's usual thresholds on occupancy probability (also used for .dat and plain images).
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196
IMAGE_SUFFIXES = (".png", ".pgm", ".ppm", ".bmp", ".jpg", ".jpeg", ".tif", ".tiff")
#: Largest image read, pixels (the 10976 x 10976 gigantic_map is 1.2e8): a header announcing more
#: is refused before any pixel is decoded.
MAX_PIXELS = 4 * 10**8
#: Largest cell, metres, and largest distance of an origin from 0: beyond them no laser or plot
#: makes sense and floats lose the cell size.
MAX_RESOLUTION = 1000.0
MAX_ORIGIN = 1e7


def classify(occupancy: np.ndarray, occupied_thresh: float, free_thresh: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Trinary classification of occupancy probabilities, as map_server's trinary mode.

    Parameters
    ----------
    occupancy : ndarray, shape (H, W), float
        Probability that each cell is occupied, in [0, 1]; NaN for unknown.
    occupied_thresh, free_thresh : float
        A cell is occupied if ``p > occupied_thresh``, free if ``p < free_thresh``, else unknown.

    Returns
    -------
    occupied, free, unknown : ndarray, shape (H, W), bool
    """
    if not (0.0 <= free_thresh <= occupied_thresh <= 1.0):
        raise LocalizerError(
            f"thresholds must satisfy 0 <= free_thresh <= occupied_thresh <= 1, "
            f"got free_thresh={free_thresh}, occupied_thresh={occupied_thresh}"
        )
    with np.errstate(invalid="ignore"):
        occupied = occupancy > occupied_thresh
        free = occupancy < free_thresh
    return occupied, free, ~occupied & ~free


def load_map(
    path: str | Path,
    *,
    resolution: float | None = None,
    origin: tuple[float, float, float] | None = None,
    negate: bool | None = None,
    occupied_thresh: float | None = None,
    free_thresh: float | None = None,
    unknown_blocks: bool = True,
) -> Map:
    """Read a map file; keyword arguments override what the file says.

    Parameters
    ----------
    path : str or Path
        ``.yaml`` / ``.yml``: ROS map_server (image path relative to the YAML file);
        ``.dat`` / ``.dat.gz``: CMU beesoft map (resolution from its header, origin (0, 0, 0));
        an image (``.png``, ``.pgm``, ...): needs ``resolution``, origin (0, 0, 0) by default.
    resolution : float, optional
        Metres per cell.
    origin : (float, float, float), optional
        World pose ``(x, y, yaw)`` of the lower-left corner, metres and radians.
    negate : bool, optional
        Images only: occupancy is ``v / 255`` instead of ``(255 - v) / 255``.
    occupied_thresh, free_thresh : float, optional
        Trinary thresholds on occupancy probability (:func:`classify`); 0.65 and 0.196 by default.
    unknown_blocks : bool
        Whether unknown cells stop rays.

    Raises
    ------
    LocalizerError
        Missing or malformed files, header and data that disagree, parameters out of range.
    """
    path = Path(path)
    if not path.is_file():
        raise LocalizerError(f"map file not found: {path}")
    name = path.name.lower()
    if name.endswith((".yaml", ".yml")):
        info = _read_ros_yaml(path)
        occupancy = _image_occupancy(info["image"], info["negate"] if negate is None else negate)
    elif name.endswith((".dat", ".dat.gz")):
        if negate is not None:
            raise LocalizerError("negate applies to image maps, not to .dat maps")
        occupancy, dat_resolution = _read_cmu_dat(path)
        info = {"resolution": dat_resolution, "origin": (0.0, 0.0, 0.0)}
    elif name.endswith(IMAGE_SUFFIXES):
        if resolution is None:
            raise LocalizerError(f"{path}: a plain image map needs a resolution (metres per cell)")
        occupancy = _image_occupancy(path, bool(negate))
        info = {"resolution": resolution, "origin": (0.0, 0.0, 0.0)}
    else:
        raise LocalizerError(f"{path}: unknown map format (expected .yaml, .dat, .dat.gz or an image)")
    info = {
        "resolution": info["resolution"] if resolution is None else resolution,
        "origin": info["origin"] if origin is None else origin,
        "occupied_thresh": occupied_thresh if occupied_thresh is not None else info.get("occupied_thresh", DEFAULT_OCCUPIED_THRESH),
        "free_thresh": free_thresh if free_thresh is not None else info.get("free_thresh", DEFAULT_FREE_THRESH),
    }
    res = _number(info["resolution"], "resolution", path)
    if not 0 < res <= MAX_RESOLUTION:
        raise LocalizerError(f"{path}: resolution must be > 0 and at most {MAX_RESOLUTION:g} metres per cell, got {res:g}")
    map_origin = _pose(info["origin"], path)
    if max(abs(map_origin[0]), abs(map_origin[1])) > MAX_ORIGIN:
        raise LocalizerError(f"{path}: origin {map_origin[:2]} is over {MAX_ORIGIN:g} m from 0: metres expected")
    try:
        occupied, free, unknown = classify(
            occupancy, _number(info["occupied_thresh"], "occupied_thresh", path), _number(info["free_thresh"], "free_thresh", path)
        )
    except LocalizerError as error:
        raise LocalizerError(f"{path}: {error}") from None
    return Map(occupied, free, unknown, res, map_origin, unknown_blocks)


def _number(value: Any, name: str, path: Path) -> float:
    if isinstance(value, bool):
        raise LocalizerError(f"{path}: {name} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise LocalizerError(f"{path}: {name} must be a number, got {value!r}") from None
    if not np.isfinite(number):
        raise LocalizerError(f"{path}: {name} must be finite, got {value!r}")
    return number


def _pose(value: Any, path: Path) -> tuple[float, float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise LocalizerError(f"{path}: origin must be [x, y, yaw], got {value!r}")
    x, y, yaw = (_number(v, "origin", path) for v in value)
    return (x, y, yaw)


def _read_ros_yaml(path: Path) -> dict[str, Any]:
    """The fields of a map_server YAML file, image as a path resolved against the YAML's folder."""
    info = read_yaml(path, "map")
    if not isinstance(info, dict):
        raise LocalizerError(f"{path}: expected a YAML mapping with image, resolution, origin")
    missing = [key for key in ("image", "resolution", "origin") if key not in info]
    if missing:
        raise LocalizerError(f"{path}: missing key(s): {', '.join(missing)}")
    mode = info.get("mode", "trinary")
    if mode not in ("trinary", "scale"):  # scale differs only in the probabilities, not the masks
        raise LocalizerError(f"{path}: map mode {mode!r} is not supported (trinary or scale)")
    negate = info.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise LocalizerError(f"{path}: negate must be 0 or 1, got {negate!r}")
    image = path.parent / str(info["image"])
    if not image.is_file():
        raise LocalizerError(f"{path}: image file not found: {image}")
    return {**info, "image": image, "negate": bool(negate)}


def _image_occupancy(path: Path, negate: bool) -> np.ndarray:
    """Occupancy probability (H, W) of an image map, row 0 at the bottom (smallest y).

    Colour is averaged to grey as map_server does; alpha is ignored. ``p = (255 - v) / 255``, or
    ``v / 255`` when ``negate``.
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # large maps are expected
            with Image.open(path) as image:
                width, height = image.size
                if width * height > MAX_PIXELS:
                    raise LocalizerError(f"{path}: image too large: {width} x {height} pixels, over the {MAX_PIXELS:.0e} "
                                         "pixels a map may have (a corrupt header?)")
                grey = _grey(image, path)
    except LocalizerError:
        raise
    except Image.DecompressionBombError as error:
        raise LocalizerError(f"{path}: image too large: {error}") from None
    except (OSError, ValueError, SyntaxError, EOFError, IndexError, TypeError, struct.error, MemoryError) as error:
        # Pillow's plugins report corrupt files with any of these (a PGM with maxval 0 or a
        # non-number: ValueError); the message is theirs.
        raise LocalizerError(f"{path}: cannot read image: {str(error).splitlines()[0] if str(error) else type(error).__name__}") from None
    occupancy = grey if negate else np.float32(1) - grey
    return np.flipud(occupancy)


def _grey(image: Image.Image, path: Path) -> np.ndarray:
    """An image's brightness in [0, 1], (H, W) float32: colour averaged, alpha dropped, 16-bit
    and float images scaled by their own range (a float TIFF of 0..1 stays 0..1)."""
    if image.mode in ("F", "I", "I;16", "I;16B", "I;16L", "I;16N"):
        values = np.asarray(image, dtype=np.float32)
        if not np.all(np.isfinite(values)):
            raise LocalizerError(f"{path}: the image has non-finite pixel values")
        top = float(values.max()) if values.size else 0.0
        if image.mode == "F" and top <= 1.0:
            scale = 1.0
        elif top <= 255 and not image.mode.startswith("I;16"):
            scale = 255.0
        elif top <= 65535:
            scale = 65535.0
        else:
            raise LocalizerError(f"{path}: pixel values up to {top:g}: expected 0..1, 0..255 or 0..65535")
        if float(values.min()) < 0:
            raise LocalizerError(f"{path}: negative pixel values: expected 0..1, 0..255 or 0..65535")
        return values / np.float32(scale)
    mode = image.mode if image.mode in ("L", "LA", "RGB", "RGBA") else ("RGBA" if image.mode == "P" else "L")
    pixels = np.asarray(image.convert(mode))
    colour_channels = {"L": 0, "LA": 1, "RGB": 3, "RGBA": 3}[mode]  # alpha dropped
    grey = pixels[..., :colour_channels].mean(axis=2, dtype=np.float32) if colour_channels else pixels.astype(np.float32)
    return grey / np.float32(255)


def _read_cmu_dat(path: Path) -> tuple[np.ndarray, float]:
    """Occupancy (H, W) and resolution (metres) of a CMU beesoft map.

    After the header, ``global_map[0]: SIZE_Y SIZE_X`` (as bee-map.c reads it) and ``SIZE_X``
    lines of ``SIZE_Y`` values: line ``i`` is ``x = i * res``, value ``j`` is ``y = j * res``. A
    value in [0, 1] is the probability that the cell is free; -1 (any negative) is unknown.
    """
    try:
        opener = gzip.open if path.name.lower().endswith(".gz") else open
        with opener(path, "rt") as stream:
            lines = stream.read().splitlines()
    except (OSError, EOFError, UnicodeDecodeError, zlib.error) as error:
        raise LocalizerError(f"{path}: cannot read: {str(error).splitlines()[0] if str(error) else type(error).__name__}") from None
    header: dict[str, tuple[int, str]] = {}  # key -> (line number, value)
    start = None
    for number, line in enumerate(lines, start=1):
        if line.startswith("robot_specifications->"):
            key, _, value = line[len("robot_specifications->"):].partition(" ")
            header[key] = (number, value.strip())
        elif line.startswith("global_map[0]:"):
            start = number
            break
        elif line.strip():
            raise LocalizerError(f"{path}:{number}: expected a header line or 'global_map[0]: SIZE_Y SIZE_X', got {line[:60]!r}")
    if start is None:
        raise LocalizerError(f"{path}: no 'global_map[0]: SIZE_Y SIZE_X' line")
    try:
        size_y, size_x = (int(v) for v in lines[start - 1].split(":", 1)[1].split())
    except ValueError:
        raise LocalizerError(f"{path}:{start}: expected 'global_map[0]: SIZE_Y SIZE_X', got {lines[start - 1]!r}") from None
    if size_x <= 0 or size_y <= 0:
        raise LocalizerError(f"{path}:{start}: map size must be positive, got {size_y} x {size_x}")
    if "resolution" not in header:
        raise LocalizerError(f"{path}: header has no robot_specifications->resolution")
    res_line, res_text = header["resolution"]
    res_cm = _number(res_text, f"line {res_line}: resolution", path)
    if not res_cm > 0:
        raise LocalizerError(f"{path}:{res_line}: resolution must be > 0 cm, got {res_text}")
    # Some beesoft writers swap global_mapsize_x and _y, so each may match either data size.
    data_sizes_cm = np.array([size_x, size_y]) * res_cm
    for key in ("global_mapsize_x", "global_mapsize_y"):
        if key in header:
            number, text = header[key]
            if not np.isclose(_number(text, f"line {number}: {key}", path), data_sizes_cm, atol=0.5 * res_cm).any():
                raise LocalizerError(
                    f"{path}:{number}: {key} {text} cm disagrees with the data size {size_y} x {size_x} cells "
                    f"of {res_cm:g} cm announced on line {start}"
                )
    body = lines[start : start + size_x]
    if len(body) < size_x:
        raise LocalizerError(f"{path}: header line {start} announces {size_x} map lines, the file has {len(body)}")
    rows = [line.split() for line in body]
    for number, values in enumerate(rows, start=start + 1):
        if len(values) != size_y:
            raise LocalizerError(f"{path}:{number}: expected {size_y} values (header line {start}), got {len(values)}")
    try:
        free_probability = np.array(rows, dtype=float)
    except ValueError:
        for number, values in enumerate(rows, start=start + 1):
            for value in values:
                try:
                    float(value)
                except ValueError:
                    raise LocalizerError(f"{path}:{number}: map value {value[:20]!r} is not a number") from None
        raise LocalizerError(f"{path}: a map value is not a number") from None
    if np.any(free_probability > 1.0) or not np.all(np.isfinite(free_probability)):
        bad = int(np.argwhere(~(free_probability <= 1.0))[0, 0])
        raise LocalizerError(f"{path}:{start + 1 + bad}: map values must be -1 or in [0, 1]")
    occupancy = np.where(free_probability < 0.0, np.nan, 1.0 - free_probability)
    return occupancy.T, res_cm / 100.0  # [x, y] -> [row = y, col = x]
