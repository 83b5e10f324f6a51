"""When a replay's particle cloud counts as converged, and when it first settled and stayed.

:class:`Convergence` is the test of one scan's cloud (one tight, dominant cluster);
:func:`settle` reads the per-scan outcomes of that test the way a user reads a run: the robot was
localized at the first scan after which the test held for a sustained stretch, and any later
stretch where it failed is a loss, listed with the scan where it held again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from localizer.core.estimate import Estimate
from localizer.core.params import Params, param


@dataclass(frozen=True)
class Convergence(Params):
    """When a cloud counts as converged (reported in summary.json): one tight, dominant cluster."""

    section = "convergence"

    position_std: float = param(0.5, "converged when the estimate's largest x-y std is below, metres")
    heading_std: float = param(float(np.deg2rad(10.0)), "... and its heading std below, radians")
    min_weight: float = param(0.9, "... and its cluster holds this share of the weight")
    settle_scans: int = param(20, "settled: the test holds for this many scans in a row (or to the end of the log)")

    def problems(self) -> list[str]:
        ok = self.position_std > 0 and self.heading_std > 0 and 0 <= self.min_weight <= 1
        problems = [] if ok else ["position_std and heading_std must be > 0, min_weight in [0, 1]"]
        return problems + ([] if self.settle_scans >= 1 else ["settle_scans must be >= 1"])

    def spread(self, estimate: Estimate) -> tuple[float, float]:
        """(position std m, heading std rad) of an estimate's covariance."""
        cov = estimate.covariance
        position = float(np.sqrt(max(np.linalg.eigvalsh(cov[:2, :2]).max(), 0.0)))
        return position, float(np.sqrt(max(cov[2, 2], 0.0)))

    def holds(self, estimate: Estimate) -> bool:
        position, heading = self.spread(estimate)
        return position < self.position_std and heading < self.heading_std and estimate.weight >= self.min_weight


@dataclass(frozen=True)
class Settling:
    """How the convergence test went over a run (see :func:`settle`).

    Attributes
    ----------
    settled_scan : int or None
        First scan of the first run of at least ``settle_scans`` consecutive scans that pass the
        test (or of a shorter run that lasts to the last scan); None if there is none.
    losses : list of (int, int or None)
        After ``settled_scan``, each maximal run of failing scans as ``(first failing scan,
        first scan passing again)``; the second is None when the test never passed again.
    stable_scan : int or None
        First scan from which the test passes through the last scan (None if the last fails).
    first_scan : int or None
        First scan that passes the test at all.
    """

    settled_scan: int | None
    losses: list[tuple[int, int | None]]
    stable_scan: int | None
    first_scan: int | None


def settle(holds: np.ndarray, settle_scans: int) -> Settling:
    """Read a run's per-scan convergence test as "first settled and stayed", with its losses.

    Parameters
    ----------
    holds : array_like, shape (S,), bool
        Whether scan ``i``'s cloud passed the test (:meth:`Convergence.holds`).
    settle_scans : int
        Length of a run of passing scans that counts as settled (>= 1).

    Returns
    -------
    Settling
    """
    holds = np.asarray(holds, dtype=bool).ravel()
    n = len(holds)
    # Runs of equal values: starts[k] .. ends[k] - 1.
    edges = np.flatnonzero(np.diff(holds.astype(np.int8))) + 1
    starts = np.concatenate([[0], edges]).astype(int) if n else np.zeros(0, dtype=int)
    ends = np.concatenate([edges, [n]]).astype(int) if n else np.zeros(0, dtype=int)
    settled = None
    for start, end in zip(starts, ends):
        if holds[start] and (end - start >= settle_scans or end == n):
            settled = int(start)
            break
    losses: list[tuple[int, int | None]] = []
    if settled is not None:
        for start, end in zip(starts, ends):
            if start > settled and not holds[start]:
                losses.append((int(start), int(end) if end < n else None))
    failing = np.flatnonzero(~holds)
    stable = (int(failing[-1] + 1) if failing.size else 0) if n else None
    return Settling(
        settled_scan=settled,
        losses=losses,
        stable_scan=stable if stable is not None and stable < n else None,
        first_scan=int(np.flatnonzero(holds)[0]) if holds.any() else None,
    )
