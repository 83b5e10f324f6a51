"""Maps -> files: ROS map_server YAML + PGM (what ``map_saver`` writes), and occupancy pictures.

:func:`save_map` writes the trinary image map_saver writes (occupied 0, free 254, unknown 205)
and its YAML with map_server's thresholds, so that :func:`localizer.io.maps.load_map` (and
map_server, Nav2, AMCL) read back the same three masks, resolution and origin.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from PIL import Image

from localizer.core.grid_map import Map
from localizer.errors import LocalizerError
from localizer.io.maps import DEFAULT_FREE_THRESH, DEFAULT_OCCUPIED_THRESH

# map_saver's grey levels: p = (255 - v) / 255 is 1 (> occupied_thresh), 0.004 (< free_thresh)
# and 0.196 (just above free_thresh 0.196: unknown).
OCCUPIED_VALUE, FREE_VALUE, UNKNOWN_VALUE = 0, 254, 205


def save_map(map: Map, path: str | Path, image: str | None = None) -> Path:
    """Write ``map`` as a map_server YAML file and its trinary PGM image.

    Parameters
    ----------
    map : Map
    path : str or Path
        The YAML file (``.yaml``); its folder is created.
    image : str, optional
        The image's file name, beside the YAML; ``<stem>.pgm`` by default.

    Returns
    -------
    Path
        The YAML file.
    """
    path = Path(path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise LocalizerError(f"{path}: a map_server map is written as a .yaml file")
    image_name = image or path.with_suffix(".pgm").name
    pixels = np.full(map.shape, UNKNOWN_VALUE, dtype=np.uint8)
    pixels[map.occupied] = OCCUPIED_VALUE
    pixels[map.free] = FREE_VALUE
    info = {
        "image": image_name,
        "mode": "trinary",
        "resolution": float(map.resolution),
        "origin": [float(v) for v in map.origin],
        "negate": 0,
        "occupied_thresh": DEFAULT_OCCUPIED_THRESH,
        "free_thresh": DEFAULT_FREE_THRESH,
    }
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(np.flipud(pixels)).save(path.parent / image_name)  # top row = largest y
        path.write_text(yaml.safe_dump(info, sort_keys=False))
    except OSError as error:
        raise LocalizerError(f"cannot write map {path}: {error.strerror or error}") from None
    return path


def save_occupancy_image(path: str | Path, occupancy: np.ndarray) -> Path:
    """Write occupancy probabilities as a grey picture: black occupied, white free, top row = largest y.

    Parameters
    ----------
    path : str or Path
        The image (``.png``).
    occupancy : ndarray, shape (H, W), float
        Probability of each cell being occupied, in [0, 1].
    """
    path = Path(path)
    grey = np.round(255.0 * (1.0 - np.clip(np.asarray(occupancy, dtype=float), 0.0, 1.0))).astype(np.uint8)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(np.flipud(grey)).save(path)
    except OSError as error:
        raise LocalizerError(f"cannot write image {path}: {error.strerror or error}") from None
    return path
