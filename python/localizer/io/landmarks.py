"""Landmark map files: a YAML list of ``{id, x, y}``, metres in the map frame.

::

    - {id: 0, x: 1.5, y: 2.0}
    - {id: 7, x: -3.25, y: 0.5}

Ids are distinct non-negative integers; positions finite numbers. Every error names the file
(and the entry).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from localizer.core.landmarks import LandmarkMap
from localizer.errors import LocalizerError
from localizer.io.yaml_file import read_yaml

KEYS = ("id", "x", "y")


def _entry(path: Path, k: int, item: Any) -> tuple[int, float, float]:
    """Entry ``k`` of the list as (id, x m, y m)."""
    where = f"{path}: landmark {k + 1}"
    if not isinstance(item, dict):
        raise LocalizerError(f"{where}: expected a mapping {{id, x, y}}, got {item!r}")
    missing = [key for key in KEYS if key not in item]
    if missing:
        raise LocalizerError(f"{where}: missing key(s) {', '.join(missing)}")
    extra = sorted(str(key) for key in set(item) - set(KEYS))
    if extra:
        raise LocalizerError(f"{where}: unknown key(s) {', '.join(extra)} (a landmark has id, x, y)")
    id_, x, y = (item[key] for key in KEYS)
    if isinstance(id_, bool) or not isinstance(id_, int) or id_ < 0:
        raise LocalizerError(f"{where}: id must be an integer >= 0, got {id_!r}")
    for name, value in (("x", x), ("y", y)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise LocalizerError(f"{where}: {name} must be a finite number (metres), got {value!r}")
    return id_, float(x), float(y)


def read_landmarks(path: str | Path) -> LandmarkMap:
    """Read a landmark map file.

    Raises
    ------
    LocalizerError
        Naming the file: missing or unreadable, not YAML, not a non-empty list, an entry without
        ``id``, ``x`` or ``y`` or with other keys, a non-integer id, a non-number position,
        duplicate ids.
    """
    path = Path(path)
    items = read_yaml(path, "landmark")
    if not isinstance(items, list) or not items:
        raise LocalizerError(f"{path}: a landmark file is a non-empty YAML list of {{id, x, y}}")
    entries = [_entry(path, k, item) for k, item in enumerate(items)]
    seen: dict[int, int] = {}
    for k, (id_, _, _) in enumerate(entries):
        if id_ in seen:
            raise LocalizerError(f"{path}: landmark {k + 1}: duplicate id {id_} (also landmark {seen[id_] + 1})")
        seen[id_] = k
    return LandmarkMap(np.array([e[0] for e in entries]), np.array([e[1:] for e in entries]))


def write_landmarks(path: str | Path, landmarks: LandmarkMap) -> None:
    """Write a landmark map file that :func:`read_landmarks` reads back exactly (repr of floats)."""
    items = [{"id": int(i), "x": float(x), "y": float(y)} for i, (x, y) in zip(landmarks.ids, landmarks.xy)]
    # One flow mapping per line; PyYAML writes floats so that they read back (1.0e-05, not 1e-05).
    Path(path).write_text(yaml.safe_dump(items, default_flow_style=None, sort_keys=False), encoding="utf-8")
