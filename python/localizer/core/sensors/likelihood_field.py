"""The likelihood field sensor model (Probabilistic Robotics section 6.4; AMCL's ``likelihood_field``).

Each beam's endpoint, seen from the particle, is scored by the distance ``d`` of its cell to the
obstacles' surface: ``p = z_hit N(d; 0, sigma_hit) + z_rand / range_max``, ``d`` capped at
``max_dist``; readings at or beyond the range cap are skipped. No ray is cast: rangelib's
:class:`rangelib.LikelihoodField` stores the exact (Euclidean) distance field and evaluates the
scan in one fused, threaded pass, through each cell's ``log p`` quantized to 65536 levels (off
by at most 1/131070 of the span from ``log p(0)`` to ``log p(max_dist)`` per beam). The
obstacles are those rays stop at (``Map.grid``: occupied cells, and unknown ones when the map's
unknown cells block, its default), so that the field and the beam model see one world.

The surface is the boundary between obstacle cells and cells rays cross (the world outside the
grid counts as crossable): a free cell's ``d`` is from its centre to the nearest obstacle cell's
square, an obstacle cell's from its centre to the nearest free cell's square. A beam that ends on
a wall's face, where a ray stops, scores the same (half a cell) whether it ends just before or
just behind the face, so the likelihood is symmetric about the true pose. AMCL and Beluga
measure between cell centres to the nearest occupied cell instead: 0 inside a wall cell, a cell
in the free cell before it, so the best fit puts the endpoints inside the walls, off the truth
by up to a cell wherever walls face one way more than the other (on the simulation table,
3.8-7.2 cm on 5-10 cm cells with noiseless readings; 0.8-6.2 cm to the surface). And an endpoint
deep inside a solid region (a block of unknown space, a filled obstacle) is as far from a surface
as it is deep, where a field of every obstacle cell would score it a perfect hit. As in AMCL, an
endpoint off the map is ``max_dist`` from everything, and an endpoint in an unknown cell that
does not block is scored by its distance like any other (``unknown_is_far`` scores it as
``max_dist`` instead). The weight is the book's product over beams with a ``squash`` exponent
(AMCL and Beluga sum ``p^3`` instead, a heuristic).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

import rangelib
from localizer.core.casters import RayCasting
from localizer.core.grid_map import Map
from localizer.core.params import Params, failed, param
from localizer.core.sensors.beam import derived_sigma_hit
from localizer.errors import LocalizerError


@dataclass(frozen=True)
class LikelihoodFieldParams(Params):
    """Parameters of the likelihood field model (``sensor_model: likelihood_field``), AMCL's names in brackets.

    Unless set, ``sigma_hit`` follows from the map and the laser as the beam model's does
    (:func:`~localizer.core.sensors.beam.derived_sigma_hit` without a table):
    ``sqrt(range_noise^2 + r^2)``, ``r`` the map resolution.
    """

    section = "likelihood_field"

    sigma_hit: float = param(0.0, "std of the endpoint's distance to the nearest obstacle, metres; 0 = sqrt(range_noise^2 + r^2), r the map resolution (laser_sigma_hit)")
    range_noise: float = param(0.03, "the laser's range noise std, metres (SICK LMS / Hokuyo UTM class: 1-3 cm); only for a derived sigma_hit")
    z_hit: float = param(0.95, "weight of the hit Gaussian (laser_z_hit)")
    z_rand: float = param(0.05, "weight of the uniform random reading, over the range cap (laser_z_rand)")
    max_dist: float = param(2.0, "distances are capped here, metres (laser_likelihood_max_dist)")
    squash: float = param(1 / 2.2, "exponent on each beam's likelihood (overconfidence guard for correlated beams; the MIT RSS lab's 1/2.2)")
    unknown_is_far: bool = param(False, "score an endpoint in a (non-blocking) unknown cell as max_dist away (AMCL: by its distance)")

    def problems(self) -> list[str]:
        return failed(
            (self.sigma_hit >= 0, "sigma_hit must be >= 0 metres (0 = derived)"),
            (self.range_noise >= 0, "range_noise must be >= 0 metres"),
            (self.z_hit >= 0 and self.z_rand >= 0 and self.z_hit + self.z_rand > 0, "z_hit and z_rand must be >= 0, not both 0"),
            (self.max_dist > 0, "max_dist must be > 0 metres"),
            (self.squash > 0, "squash must be > 0"),
        )


class LikelihoodFieldModel:
    """Per-particle log-likelihood of a laser scan under the likelihood field.

    Parameters
    ----------
    map : Map
        Distances are to the surface of the cells of ``map.grid`` (what rays stop at).
    params : LikelihoodFieldParams
    max_range : float
        The model's range cap, metres: readings at or beyond it are skipped; ``z_rand`` is
        spread over ``[0, max_range]``.
    ray_casting : RayCasting
        Only its ``threads`` are read (the model casts no rays).
    caster : ignored
        Accepted for the registry's common signature.

    Attributes
    ----------
    sigma_hit : float
        The hit width, metres, as set or derived.
    """

    def __init__(self, map: Map, params: LikelihoodFieldParams, *, max_range: float, ray_casting: RayCasting, caster: Any = None) -> None:
        self.params = params
        self.max_range = float(max_range)
        self.threads = ray_casting.threads
        self.squash = params.squash
        self.sigma_hit = params.sigma_hit or derived_sigma_hit(params.range_noise, map.resolution)
        try:
            self.field = rangelib.LikelihoodField(
                map.grid, params.max_dist, unknown=map.unknown if params.unknown_is_far else None
            )
        except ValueError as error:
            raise LocalizerError(f"cannot build the likelihood field: {error}") from None

    def log_weights(
        self, poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray, laser_pose: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Log-weights of each particle given one scan.

        Parameters
        ----------
        poses : ndarray, shape (N, 3)
            Robot-centre poses, metres and radians, world frame.
        ranges : array_like, shape (K,)
            Measured ranges, metres (NaN = no reading; at or beyond the cap: skipped).
        angles : array_like, shape (K,)
            Beam angles relative to the laser heading, radians.
        laser_pose : array_like, shape (3,)
            The laser's mount pose in the robot frame, metres and radians.
        out : ndarray, shape (N,), float64, optional
            Array to fill.

        Returns
        -------
        ndarray, shape (N,), float64
            ``squash * sum_k log p_k``; NaN for a non-finite pose.
        """
        return self._evaluate(poses, ranges, angles, laser_pose, out)

    def _evaluate(
        self, poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray, laser_pose: np.ndarray, out: np.ndarray | None, **extra: Any
    ) -> np.ndarray:
        """The kernel's call of :meth:`log_weights`, with ``extra`` keyword arguments (beam skipping's)."""
        p = self.params
        return self.field.eval_sensor_model(
            np.ascontiguousarray(poses, dtype=float),
            np.ascontiguousarray(angles, dtype=float),
            np.ascontiguousarray(ranges, dtype=float),
            sigma_hit=self.sigma_hit,
            z_hit=p.z_hit,
            z_rand=p.z_rand,
            range_max=self.max_range,
            laser_pose=tuple(np.asarray(laser_pose, dtype=float).tolist()),
            squash=p.squash,
            log=True,
            threads=self.threads,
            out=out,
            **extra,
        )
