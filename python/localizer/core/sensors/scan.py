"""Which readings of a scan the sensor models see: beam selection and the range limits.

Shared by every sensor model: a scan of ``n`` readings is cut to ``K`` beams (AMCL's
``laser_max_beams``), readings below the laser's ``range_min`` become NaN (no reading, REP 117's
"too close"), and the model's maximum range is the laser's ``range_max`` unless overridden
(AMCL's ``laser_max_range``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from localizer.core.params import Params, failed, param
from localizer.errors import LocalizerError

BEAM_SELECTIONS = ("even", "stride", "interpolate")


@dataclass(frozen=True)
class ScanParams(Params):
    """The beams a sensor model evaluates, and its range cap."""

    section = "scan"

    beams: int = param(60, "beams used per scan, 0 = all (AMCL laser_max_beams)")
    beam_selection: str = param("even", f"how beams are picked, one of {list(BEAM_SELECTIONS)}")
    max_range: float = param(0.0, "range cap of the sensor model, metres; 0 = the laser's range_max (AMCL laser_max_range)")
    drop_max_range: bool = param(False, "ignore readings at or beyond the range cap instead of scoring them")

    def problems(self) -> list[str]:
        return failed(
            (self.beams >= 0, "beams must be >= 0"),
            (self.beam_selection in BEAM_SELECTIONS, f"beam_selection must be one of {list(BEAM_SELECTIONS)}"),
            (self.max_range >= 0, "max_range must be >= 0 (0 = the laser's)"),
        )

    def range_cap(self, laser_range_max: float) -> float:
        """The sensor model's maximum range, metres: :attr:`max_range`, or the laser's."""
        cap = self.max_range or float(laser_range_max)
        if not (np.isfinite(cap) and cap > 0):
            raise LocalizerError(f"the laser's range_max must be finite and > 0, got {laser_range_max}")
        return cap

    def select(
        self, ranges: np.ndarray, angles: np.ndarray, range_min: float, range_cap: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The beams the model uses: ranges (K,) metres, NaN where there is no reading; angles (K,) rad.

        Readings below ``range_min`` are no readings; so are those at or beyond ``range_cap``
        (metres) with :attr:`drop_max_range`.
        """
        ranges, angles = select_beams(ranges, angles, self.beams, self.beam_selection)
        if range_min > 0:
            ranges = np.where(ranges < range_min, np.nan, ranges)
        if self.drop_max_range:
            ranges = np.where(ranges >= range_cap, np.nan, ranges)
        return ranges, angles


@lru_cache(maxsize=64)
def even_index(n: int, beams: int) -> np.ndarray:
    """The indices (beams,) of ``beams`` evenly spread beams of ``n``, ``round(linspace(0, n - 1, beams))``
    (read-only: kept for the next scan of the same laser, as a linspace costs as much as the selection)."""
    index = np.round(np.linspace(0, n - 1, beams)).astype(np.intp)
    index.flags.writeable = False
    return index


def select_beams(
    ranges: np.ndarray, angles: np.ndarray, beams: int, mode: str = "even"
) -> tuple[np.ndarray, np.ndarray]:
    """Pick the beams of a scan the sensor model evaluates.

    Parameters
    ----------
    ranges, angles : array_like, shape (n,)
        The full scan: ranges in metres, angles in radians relative to the laser heading, in order.
    beams : int
        ``K``, how many beams to keep; 0 (or >= n) keeps all of them.
    mode : {"even", "stride", "interpolate"}
        "even": the K beams at evenly spread indices ``round(linspace(0, n - 1, K))``;
        "stride": every k-th beam from the first, ``k = ceil(n / K)``;
        "interpolate": K angles evenly over the field of view, ranges linearly interpolated
        between neighbouring beams (a neighbour's non-finite range makes the beam NaN).

    Returns
    -------
    ranges, angles : ndarray, shape (K,), float64
    """
    ranges = np.asarray(ranges, dtype=float).reshape(-1)
    angles = np.asarray(angles, dtype=float).reshape(-1)
    n = len(ranges)
    if len(angles) != n:
        raise LocalizerError(f"a scan has {n} ranges but {len(angles)} angles")
    if mode not in BEAM_SELECTIONS:
        raise LocalizerError(f"beam_selection must be one of {BEAM_SELECTIONS}, got {mode!r}")
    if beams < 0:
        raise LocalizerError(f"beams must be >= 0, got {beams}")
    if beams == 0 or beams >= n:
        return ranges, angles
    if mode == "stride":
        index = np.arange(0, n, int(np.ceil(n / beams)))
        return ranges[index], angles[index]
    if mode == "even":
        index = even_index(n, beams)
        return ranges[index], angles[index]
    wanted = np.linspace(angles[0], angles[-1], beams)
    return np.interp(wanted, angles, ranges), wanted
