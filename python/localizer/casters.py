"""Ray-casting method names of the configuration -> rangelib classes."""

from __future__ import annotations

from typing import Any

import rangelib

from localizer.errors import LocalizerError

# name -> (rangelib class name, keyword arguments)
DISCRETIZED = ("cddt", "pcddt", "glt")  # methods with a theta_bins parameter
METHODS: dict[str, tuple[str, dict[str, Any]]] = {
    "bl": ("Bresenham", {}),
    "rm": ("RayMarching", {}),
    "cddt": ("CDDT", {}),
    "pcddt": ("CDDT", {"prune": True}),
    "glt": ("GiantLUT", {}),
}


def make_caster(grid: rangelib.OccupancyGrid, method: str, max_range: float, theta_bins: int = 0) -> Any:
    """The rangelib ray caster for ``method`` on ``grid``, capped at ``max_range`` metres.

    ``theta_bins`` > 0 sets the heading discretization of CDDT / PCDDT / GLT (0: the class default).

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
    if theta_bins > 0 and method in DISCRETIZED:
        kwargs = {**kwargs, "theta_bins": int(theta_bins)}
    return cls(grid, float(max_range), **kwargs)
