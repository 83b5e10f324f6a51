"""Ray-casting method names of the configuration -> rangelib classes."""

from __future__ import annotations

from typing import Any

import rangelib

from localizer.errors import LocalizerError

# name -> (rangelib class, keyword arguments)
DISCRETIZED = ("cddt", "pcddt", "glt")  # methods with a theta_bins parameter
METHODS: dict[str, tuple[type, dict[str, Any]]] = {
    "bl": (rangelib.Bresenham, {}),
    "rm": (rangelib.RayMarching, {}),
    "cddt": (rangelib.CDDT, {}),
    "pcddt": (rangelib.CDDT, {"prune": True}),
    "glt": (rangelib.GiantLUT, {}),
}


def make_caster(grid: rangelib.OccupancyGrid, method: str, max_range: float, theta_bins: int = 0) -> Any:
    """The rangelib ray caster for ``method`` on ``grid``, capped at ``max_range`` metres.

    ``theta_bins`` > 0 sets the heading discretization of CDDT / PCDDT / GLT (0: the class default).

    Raises
    ------
    LocalizerError
        For an unknown method name, or a structure rangelib refuses to build (a lookup table
        over its memory budget, say).
    """
    if method not in METHODS:
        raise LocalizerError(f"unknown ray-casting method {method!r}; choose one of {list(METHODS)}")
    cls, kwargs = METHODS[method]
    if theta_bins > 0 and method in DISCRETIZED:
        kwargs = {**kwargs, "theta_bins": int(theta_bins)}
    try:
        return cls(grid, float(max_range), **kwargs)
    except ValueError as error:
        hint = " (method cddt needs far less memory)" if method == "glt" else ""
        raise LocalizerError(f"cannot build the {method} ray caster: {error}{hint}") from None
