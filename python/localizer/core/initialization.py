"""Where particles start, and where random ones go: a Gaussian around a pose, or the roomy free space."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rangelib

from localizer.core.grid_map import Map
from localizer.core.params import Params, nonnegative, param
from localizer.errors import LocalizerError


@dataclass(frozen=True)
class InitParams(Params):
    """How the cloud starts (AMCL initial_cov_xx / initial_cov_aa as standard deviations)."""

    section = "initialization"

    sigma_xy: float = param(0.5, "std of x and y around an initial pose, metres")
    sigma_theta: float = param(0.4, "std of the heading around an initial pose, radians")
    clearance: float = param(0.25, "global initialization only where the nearest wall or unknown cell is this far, metres")

    def problems(self) -> list[str]:
        return nonnegative(self, "sigma_xy", "sigma_theta", "clearance")

    def covariance(self) -> np.ndarray:
        """The default covariance of an initial pose (3, 3): m^2, m^2, rad^2 on the diagonal."""
        return np.diag([self.sigma_xy**2, self.sigma_xy**2, self.sigma_theta**2])


class SpawnRegion:
    """The free cells where a random particle may go, and uniform poses over them.

    Those at least ``clearance`` metres from every cell that is not free (occupied or unknown),
    where the robot fits; all free cells if none is that far.

    Raises
    ------
    LocalizerError
        For a map without a free cell.
    """

    def __init__(self, map: Map, clearance: float) -> None:
        self.map = map
        free = map.free
        distance = rangelib.OccupancyGrid(~free).distance_transform() * map.resolution  # to the nearest non-free cell
        roomy = free & (distance >= clearance)
        self.cells = np.flatnonzero(roomy if roomy.any() else free)
        if len(self.cells) == 0:
            raise LocalizerError("the map has no free cell to put particles in")

    def random_poses(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` poses (count, 3) uniform over :attr:`cells`, any heading."""
        cells = self.cells[rng.integers(len(self.cells), size=count)]
        rows, cols = np.divmod(cells, self.map.shape[1])
        uv = np.stack([cols, rows], axis=-1) + rng.random((count, 2))
        return np.column_stack([self.map.cell_to_world(uv), rng.uniform(-np.pi, np.pi, count)])


def gaussian_cloud(pose: np.ndarray, covariance: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` poses (count, 3) drawn from N(``pose`` (3,), ``covariance`` (3, 3)).

    Raises
    ------
    LocalizerError
        For a pose or covariance that is not finite.
    """
    pose = np.asarray(pose, dtype=float).reshape(3)
    covariance = np.asarray(covariance, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(pose)) or not np.all(np.isfinite(covariance)):
        raise LocalizerError("initial pose and covariance must be finite")
    return rng.multivariate_normal(pose, covariance, size=count, method="eigh")
