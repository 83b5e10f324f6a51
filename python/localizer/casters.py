"""Ray-casting method names of the configuration -> rangelib classes."""

from __future__ import annotations

from typing import Any

import rangelib

from localizer.errors import LocalizerError

# name -> (rangelib class name, keyword arguments)
METHODS: dict[str, tuple[str, dict[str, Any]]] = {
    "bl": ("Bresenham", {}),
    "rm": ("RayMarching", {}),
    "cddt": ("CDDT", {}),
    "pcddt": ("CDDT", {"prune": True}),
    "glt": ("GiantLUT", {}),
}


def make_caster(grid: rangelib.OccupancyGrid, method: str, max_range: float) -> Any:
    """The rangelib ray caster for ``method`` on ``grid``, capped at ``max_range`` metres.

    Raises
    ------
    LocalizerError
        For an unknown method name, or one whose class this rangelib build does not have.
    """
    if method not in METHODS:
        raise LocalizerError(f"unknown ray-casting method {method!r}; choose one of {list(METHODS)}")
    class_name, kwargs = METHODS[method]
    cls = getattr(rangelib, class_name, None)
    if cls is None:
        raise LocalizerError(f"method {method!r} needs rangelib.{class_name}, which this rangelib build does not have")
    return cls(grid, float(max_range), **kwargs)
