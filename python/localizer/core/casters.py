"""Ray casting for the sensor models: method names -> rangelib classes, and their parameters."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import rangelib

from localizer.core.params import Params, failed, param
from localizer.errors import LocalizerError

# name -> (rangelib class, keyword arguments)
DISCRETIZED = ("cddt", "pcddt", "glt")  # methods with a theta_bins parameter
EXACT = ("bl", "rm")  # methods whose ranges are the exact cast (tested against rangelib.reference)
METHODS: dict[str, tuple[type, dict[str, Any]]] = {
    "bl": (rangelib.Bresenham, {}),
    "rm": (rangelib.RayMarching, {}),
    "cddt": (rangelib.CDDT, {}),
    "pcddt": (rangelib.CDDT, {"prune": True}),
    "glt": (rangelib.GiantLUT, {}),
}


@dataclass(frozen=True)
class RayCasting(Params):
    """How the sensor models that cast rays cast them (rangelib)."""

    section = "ray_casting"

    method: str = param("cddt", f"ray-casting method, one of {list(METHODS)} (cddt: 96% of rays within a cell; bl, rm: exact)")
    theta_bins: int = param(0, "heading bins of cddt / pcddt / glt, 0 = rangelib's default")
    threads: int = param(0, "worker threads of the sensor kernels, 0 = all cores")

    def __post_init__(self) -> None:
        # Method names are case-insensitive (``CDDT`` as the papers write it).
        if isinstance(self.method, str):
            object.__setattr__(self, "method", self.method.lower())
        super().__post_init__()

    def problems(self) -> list[str]:
        return failed(
            (self.method in METHODS, f"method must be one of {list(METHODS)}"),
            (self.theta_bins >= 0, "theta_bins must be >= 0"),
            (self.threads >= 0, "threads must be >= 0"),
        )

    def make_caster(self, grid: rangelib.OccupancyGrid, max_range: float) -> Any:
        """The caster of :attr:`method` on ``grid``, capped at ``max_range`` metres."""
        return make_caster(grid, self.method, max_range, self.theta_bins)


def make_caster(grid: rangelib.OccupancyGrid, method: str, max_range: float, theta_bins: int = 0) -> Any:
    """The rangelib ray caster for ``method`` on ``grid``, capped at ``max_range`` metres.

    ``theta_bins`` > 0 sets the heading discretization of CDDT / PCDDT / GLT (0: the class default).

    Raises
    ------
    LocalizerError
        For an unknown method name, or a structure rangelib refuses to build (a lookup table
        over its memory budget, say).
    """
    method = method.lower()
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
