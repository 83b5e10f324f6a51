"""The parameters of occupancy-grid mapping: the inverse sensor model, its bounds, the thresholds."""

from __future__ import annotations

import math
from dataclasses import dataclass

from localizer.core.params import Params, param
from localizer.io.maps import DEFAULT_FREE_THRESH, DEFAULT_OCCUPIED_THRESH


def logit(p: float) -> float:
    """Log-odds ``log(p / (1 - p))`` of a probability in (0, 1)."""
    return math.log(p / (1.0 - p))


@dataclass(frozen=True)
class MappingConfig(Params):
    """Occupancy-grid mapping with known poses (Probabilistic Robotics, section 9.2).

    The log-odds defaults are OctoMap's (a hit 0.7, a miss 0.4, clamped to [0.12, 0.97]); the
    trinary thresholds are map_server's. A cell counts as occupied once one scan has hit it and
    none has passed through it, as free after four scans have passed through it.
    """

    section = "mapping"

    resolution: float = param(0.05, "cell size of the map built, metres")
    l_occ: float = param(logit(0.7), "log-odds of a cell at or just past a reading")
    l_free: float = param(logit(0.4), "log-odds of a cell a beam passes before its reading")
    l_0: float = param(0.0, "prior log-odds of every cell")
    l_min: float = param(-2.0, "log-odds clamped to at least this")
    l_max: float = param(3.5, "log-odds clamped to at most this")
    alpha: float = param(0.0, "thickness past a reading also marked occupied, metres (0: the hit cell only)")
    clear_range: float = param(0.0, "a beam that hits nothing clears this far, metres (0: not at all)")
    occupied_thresh: float = param(DEFAULT_OCCUPIED_THRESH, "occupied when the probability is above")
    free_thresh: float = param(DEFAULT_FREE_THRESH, "free when the probability is below")
    margin: float = param(1.0, "automatic extent: unseen border around the scans, metres")
    threads: int = param(0, "mapping threads (0 = all cores)")

    def problems(self) -> list[str]:
        out = []
        if not self.resolution > 0:
            out.append("resolution must be > 0 metres")
        if not (self.l_min <= self.l_0 <= self.l_max and self.l_occ > self.l_0 > self.l_free):
            out.append("log-odds need l_min <= l_0 <= l_max and l_occ > l_0 > l_free")
        if self.alpha < 0 or self.clear_range < 0 or self.margin < 0:
            out.append("alpha, clear_range and margin must be >= 0 metres")
        if not 0 <= self.free_thresh <= self.occupied_thresh <= 1:
            out.append("thresholds need 0 <= free_thresh <= occupied_thresh <= 1")
        if self.threads < 0:
            out.append("threads must be >= 0")
        return out

    def kernel_params(self) -> dict[str, float]:
        """The keyword arguments of :class:`rangelib.LogOddsGrid`'s model."""
        names = ("l_occ", "l_free", "l_0", "l_min", "l_max", "alpha", "clear_range")
        return {name: float(getattr(self, name)) for name in names}
