"""When a replay's particle cloud counts as converged, and when it first settled and stayed.

:class:`Convergence` is the test of one scan's cloud (one tight, dominant cluster), and
:meth:`Convergence.posterior` says what a cloud holds: its modes (the clusters of
:func:`~localizer.core.estimate.cluster_labels`, the buckets the estimate and the resampler's
kept modes use) with their weights, and whether it is "converged" (one tight mode holds at least
``min_weight`` of the weight: the filter's own odds that the robot is anywhere else are at most
``1 - min_weight``, 1 in 10 by default), "ambiguous" (no mode does, but a few tight modes hold that
much together: the posterior names several places, and no single one is reported as the answer),
or "not converged" (the weight is spread). :func:`settle` reads the per-scan outcomes of that
test the way a user reads a run: the robot was localized at the first scan after which the test
held for a sustained stretch, and any later stretch where it failed is a loss, listed with the
scan where it held again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from localizer.core.estimate import Estimate, cluster_labels, estimate_pose
from localizer.core.params import Params, param

@dataclass(frozen=True)
class Mode:
    """One mode of the posterior: a cluster of particles.

    Attributes
    ----------
    weight : float
        Its share of the total weight, in [0, 1].
    pose : ndarray, shape (3,)
        Its weighted mean pose, metres and radians.
    position_std, heading_std : float
        Its spread: largest x-y std (m) and heading std (rad).
    """

    weight: float
    pose: np.ndarray
    position_std: float
    heading_std: float

    def to_dict(self) -> dict:
        x, y, theta = (float(v) for v in self.pose)
        return {"weight": self.weight, "pose": [x, y, theta], "position_std_m": self.position_std,
                "heading_std_rad": self.heading_std}


@dataclass(frozen=True)
class Posterior:
    """What a cloud holds (see :meth:`Convergence.posterior`): its state ("converged", "ambiguous" or
    "not converged") and its modes, heaviest first."""

    state: str
    modes: list[Mode]

    def to_dict(self) -> dict:
        return {"state": self.state, "modes": [m.to_dict() for m in self.modes]}

    def text(self) -> str:
        """One line for a report: the state, and the modes' weights and places when ambiguous."""
        if self.state != "ambiguous":
            return self.state
        places = ", ".join(f"{m.weight:.2f} at ({m.pose[0]:.2f}, {m.pose[1]:.2f}, {np.degrees(m.pose[2]):.0f} deg)"
                           for m in self.modes)
        return f"ambiguous between {len(self.modes)} places: {places}"


@dataclass(frozen=True)
class Convergence(Params):
    """When a cloud counts as converged (reported in summary.json): one tight, dominant cluster."""

    section = "convergence"

    position_std: float = param(0.5, "converged when the estimate's largest x-y std is below, metres")
    heading_std: float = param(float(np.deg2rad(10.0)), "... and its heading std below, radians")
    min_weight: float = param(0.9, "... and its cluster holds this share of the weight")
    settle_scans: int = param(20, "settled: the test holds for this many scans in a row (or to the end of the log)")
    mode_weight: float = param(0.01, "summary.json lists the clusters holding at least this share of the weight as modes")
    max_modes: int = param(16, "... at most this many (the resampler's default keep_modes); ambiguous only among these")

    def problems(self) -> list[str]:
        ok = self.position_std > 0 and self.heading_std > 0 and 0 <= self.min_weight <= 1
        problems = [] if ok else ["position_std and heading_std must be > 0, min_weight in [0, 1]"]
        problems += [] if 0 <= self.mode_weight <= 1 and self.max_modes >= 1 else ["mode_weight must be in [0, 1], max_modes >= 1"]
        return problems + ([] if self.settle_scans >= 1 else ["settle_scans must be >= 1"])

    def spread(self, estimate: Estimate) -> tuple[float, float]:
        """(position std m, heading std rad) of an estimate's covariance."""
        cov = estimate.covariance
        position = float(np.sqrt(max(np.linalg.eigvalsh(cov[:2, :2]).max(), 0.0)))
        return position, float(np.sqrt(max(cov[2, 2], 0.0)))

    def holds(self, estimate: Estimate) -> bool:
        position, heading = self.spread(estimate)
        return position < self.position_std and heading < self.heading_std and estimate.weight >= self.min_weight

    def posterior(self, particles: np.ndarray, weights: np.ndarray, cells: tuple[float, float]) -> Posterior:
        """The modes of a cloud and its state (the module docstring's rule).

        Parameters
        ----------
        particles : ndarray, shape (N, 3)
            Poses, metres and radians.
        weights : ndarray, shape (N,)
            Weights (any positive scale).
        cells : (float, float)
            The clusters' bucket, metres and radians (``estimate`` section's ``cells``).

        Returns
        -------
        Posterior
            The clusters holding at least ``mode_weight`` of the weight, heaviest first, at most
            ``max_modes`` (at least the heaviest); "converged" when the heaviest is tight and holds
            ``min_weight``, "ambiguous" when it does not but the tight listed modes hold
            ``min_weight`` together, else "not converged".
        """
        weights = np.asarray(weights, dtype=float) / np.sum(weights)
        labels = cluster_labels(particles, *cells)
        mass = np.bincount(labels, weights=weights)
        order = np.argsort(mass)[::-1][: self.max_modes]
        modes = []
        for k, cluster in enumerate(order):
            if k > 0 and mass[cluster] < self.mode_weight:
                break
            members = labels == cluster
            mean = estimate_pose(particles[members], weights[members], "mean")
            modes.append(Mode(float(mass[cluster]), mean.pose, *self.spread(mean)))
        tight = [m for m in modes if m.position_std < self.position_std and m.heading_std < self.heading_std]
        if tight and tight[0] is modes[0] and modes[0].weight >= self.min_weight:
            state = "converged"
        elif len(tight) > 1 and sum(m.weight for m in tight) >= self.min_weight:
            state = "ambiguous"
        else:
            state = "not converged"
        return Posterior(state, modes)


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
