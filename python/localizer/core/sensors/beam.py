"""The beam sensor model (Probabilistic Robotics, section 6.3) as a precomputed table.

``table[z, d]`` is the likelihood of observing range ``z`` when the ray cast from the particle's
laser pose says ``d``, both in table cells (``z_max = W - 1``). The per-particle log-likelihood of a
scan is evaluated by rangelib's fused kernel (ray casting and table look-up in one pass, in C++).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

import rangelib
from localizer.core.casters import RayCasting
from localizer.core.grid_map import Map
from localizer.core.params import Params, failed, param
from localizer.errors import LocalizerError

SHORT_MODELS = ("linear", "exponential")


#: The largest table a derived resolution makes (cells per axis, 32 MiB of float64): a finer map
#: than ``max_range / (MAX_DERIVED_WIDTH - 1)`` gets coarser table cells instead of a larger table.
MAX_DERIVED_WIDTH = 2048


def derived_sigma_hit(range_noise: float, map_resolution: float, metres_per_cell: float = 0.0) -> float:
    """The hit width a model derives when ``sigma_hit`` is 0, metres (the rule of :class:`BeamParams`).

    ``sqrt(range_noise^2 + map_resolution^2 + metres_per_cell^2 / 6)``: the laser's own noise; the
    map's, one cell (a wall lies anywhere within its boundary cell, std ``r / sqrt(12)`` along its
    normal, growing as ``1 / cos`` of the incidence along an oblique ray, and a mapped wall is placed
    to about a cell: one cell covers both); and the rounding of the reading and of the cast range
    to table cells, ``c^2 / 12`` each (0 for a model without a table).
    """
    return float(np.sqrt(range_noise**2 + map_resolution**2 + metres_per_cell**2 / 6.0))


@dataclass(frozen=True)
class BeamParams(Params):
    """Parameters of the beam model (``sensor_model: beam``), Probabilistic Robotics section 6.3.

    Ranges enter the table in cells of ``metres_per_cell``; the table spans cells
    ``0 .. table_width - 1``, the last being ``z_max``, where max-range readings land. Unless set,
    the table and the hit width follow from the map and the laser (:meth:`resolved`):

    - ``metres_per_cell`` = the map's resolution ``r`` (a finer table cannot say more than the
      map), coarsened to ``max_range / (MAX_DERIVED_WIDTH - 1)`` if the table would be larger;
    - ``table_width`` = ``ceil(max_range / metres_per_cell) + 1``: ``z_max`` at the range cap;
    - ``sigma_hit`` = ``sqrt(range_noise^2 + r^2 + metres_per_cell^2 / 6)`` metres
      (:func:`derived_sigma_hit`: the laser's noise, one map cell, and the rounding of both the
      reading and the cast range to a table cell).

    Maps that misfit their scans by more than that (the CMU Wean map, 15-25 cm) need a wider hit
    model: ``localizer run --profile cmu-wean``.
    """

    section = "beam"

    table_width: int = param(0, "table size W (cells 0..W-1, z_max = W-1); 0 = spanning the range cap")
    sigma_hit: float = param(0.0, "std of the hit Gaussian, metres; 0 = sqrt(range_noise^2 + r^2 + metres_per_cell^2 / 6), r the map resolution")
    range_noise: float = param(0.03, "the laser's range noise std, metres (SICK LMS / Hokuyo UTM class: 1-3 cm); only for a derived sigma_hit")
    alpha_hit: float = param(0.74, "mixture weight of hits (AMCL z_hit)")
    alpha_short: float = param(0.07, "mixture weight of short readings (AMCL z_short)")
    alpha_max: float = param(0.07, "mixture weight of max-range readings (AMCL z_max)")
    alpha_rand: float = param(0.12, "mixture weight of random readings (AMCL z_rand)")
    short_model: str = param("linear", f"short-reading model, one of {list(SHORT_MODELS)}")
    lambda_short: float = param(0.25, "rate of the exponential short model, per metre")
    metres_per_cell: float = param(0.0, "metres per table cell; 0 = the map resolution (coarser if the table would pass 2048 cells)")
    squash: float = param(1 / 2.2, "exponent on each beam's likelihood (overconfidence guard for correlated beams; the MIT RSS lab's 1/2.2)")

    def problems(self) -> list[str]:
        return failed(
            (self.table_width == 0 or self.table_width >= 2, "table_width must be >= 2 (or 0: spanning the range cap)"),
            (self.sigma_hit >= 0, "sigma_hit must be >= 0 metres (0 = derived)"),
            (self.range_noise >= 0, "range_noise must be >= 0 metres"),
            (self.short_model in SHORT_MODELS, f"short_model must be one of {list(SHORT_MODELS)}"),
            (self.lambda_short > 0, "lambda_short must be > 0 per metre"),
            (self.squash > 0, "squash must be > 0"),
            (self.metres_per_cell >= 0, "metres_per_cell must be >= 0 (0 = the map resolution)"),
            (
                min(self.alpha_hit, self.alpha_short, self.alpha_max, self.alpha_rand) >= 0
                and self.alpha_hit + self.alpha_short + self.alpha_max + self.alpha_rand > 0,
                "alpha_* must be >= 0 and not all zero",
            ),
        )

    def resolved(self, map_resolution: float, max_range: float) -> tuple[float, int, float]:
        """(metres_per_cell, table_width, sigma_hit metres) for a map and range cap: the set values,
        the derived ones (the class docstring's rules) where they are 0."""
        metres_per_cell = self.metres_per_cell
        if not metres_per_cell:
            metres_per_cell = max(map_resolution, max_range / (MAX_DERIVED_WIDTH - 1))
        width = self.table_width or int(np.ceil(max_range / metres_per_cell - 1e-9)) + 1
        sigma = self.sigma_hit or derived_sigma_hit(self.range_noise, map_resolution, metres_per_cell)
        return metres_per_cell, max(width, 2), sigma


def beam_model_table(
    width: int = 201,
    sigma_hit: float = 8.0,
    alpha_hit: float = 0.74,
    alpha_short: float = 0.07,
    alpha_max: float = 0.07,
    alpha_rand: float = 0.12,
    short_model: str = "linear",
    lambda_short: float = 0.05,
) -> np.ndarray:
    """The beam model mixture tabulated over table cells, Probabilistic Robotics section 6.3.

    With ``z`` the observed and ``d`` the expected range, both in table cells ``0..W-1``:

    - ``p_hit[z, d] = exp(-(z - d)^2 / (2 sigma_hit^2)) / sqrt(2 pi sigma_hit^2)``, each column
      ``d`` then divided by its sum over ``z``;
    - ``p_short[z, d]``: ``short_model="linear"`` (the MIT RSS lab): ``(2 / d) (1 - z / d)`` for
      ``z <= d``, ``d > 0``, else 0; ``short_model="exponential"`` (Probabilistic Robotics
      eq. 6.7, the CMU 16-833 report): ``lambda e^{-lambda z} / (1 - e^{-lambda d})`` for
      ``z <= d``, ``d > 0``, else 0;
    - ``p_max[z, d] = 1`` where ``z == z_max``, else 0;
    - ``p_rand[z, d] = 1 / z_max``;
    - ``table = alpha_hit p_hit + alpha_short p_short + alpha_max p_max + alpha_rand p_rand``,
      each column ``d`` then divided by its sum over ``z``.

    The defaults are the MIT lab's table.

    Parameters
    ----------
    width : int
        ``W``, number of table cells per axis (``z_max = W - 1``), at least 2.
    sigma_hit : float
        Standard deviation of the hit Gaussian, table cells, > 0.
    alpha_hit, alpha_short, alpha_max, alpha_rand : float
        Mixture weights, >= 0, not all zero.
    short_model : {"linear", "exponential"}
    lambda_short : float
        Rate of the exponential short-reading model, per table cell, > 0 (ignored for "linear").

    Returns
    -------
    ndarray, shape (W, W), float64
        ``table[z, d]``; every column sums to 1.
    """
    if int(width) != width or width < 2:
        raise LocalizerError(f"table width must be an integer >= 2, got {width}")
    if not sigma_hit > 0:
        raise LocalizerError(f"sigma_hit must be > 0 table cells, got {sigma_hit}")
    alphas = np.array([alpha_hit, alpha_short, alpha_max, alpha_rand], dtype=float)
    if np.any(alphas < 0) or not alphas.sum() > 0:
        raise LocalizerError(f"mixture weights must be >= 0 and not all zero, got {alphas.tolist()}")
    if short_model not in SHORT_MODELS:
        raise LocalizerError(f"short_model must be one of {SHORT_MODELS}, got {short_model!r}")
    if short_model == "exponential" and not lambda_short > 0:
        raise LocalizerError(f"lambda_short must be > 0 per table cell, got {lambda_short}")

    width = int(width)
    z_max = width - 1
    z = np.arange(width, dtype=float)[:, None]
    d = np.arange(width, dtype=float)[None, :]

    p_hit = np.exp(-((z - d) ** 2) / (2.0 * sigma_hit**2)) / np.sqrt(2.0 * np.pi * sigma_hit**2)
    p_hit /= p_hit.sum(axis=0, keepdims=True)

    short_support = (z <= d) & (d > 0)
    d_safe = np.where(d > 0, d, 1.0)  # 0/0 = 0: the d = 0 column has no short support
    if short_model == "linear":
        p_short = np.where(short_support, (2.0 / d_safe) * (1.0 - z / d_safe), 0.0)
    else:
        eta = 1.0 / -np.expm1(-lambda_short * d_safe)
        p_short = np.where(short_support, eta * lambda_short * np.exp(-lambda_short * z), 0.0)

    p_max = np.broadcast_to(z == z_max, (width, width)).astype(float)
    p_rand = np.full((width, width), 1.0 / z_max)

    table = alpha_hit * p_hit + alpha_short * p_short + alpha_max * p_max + alpha_rand * p_rand
    return table / table.sum(axis=0, keepdims=True)


class BeamModel:
    """Per-particle log-likelihood of a laser scan under the beam model.

    Parameters
    ----------
    map : Map
    params : BeamParams
    max_range : float
        The model's range cap, metres: rays are cast that far, and readings at or beyond it are
        max-range readings. The table must reach it (``(table_width - 1) * metres_per_cell``).
    ray_casting : RayCasting
        Method and threads of the fused ray-casting kernel.
    caster : rangelib ray caster, optional
        A caster already built on ``map.grid`` to share (else one is made from ``ray_casting``).

    Attributes
    ----------
    metres_per_cell, sigma_hit : float
        The table's cell and the hit width in metres, as set or derived (:meth:`BeamParams.resolved`).
    table : ndarray, shape (T, T)
        Likelihoods ``p(z | d)`` indexed ``[z, d]`` in table cells (``beam_model_table``).
    prepared_table : rangelib.SensorTable
        The same table as the kernel uses it, its logs taken once rather than on every scan.
    """

    def __init__(self, map: Map, params: BeamParams, *, max_range: float, ray_casting: RayCasting, caster: Any = None) -> None:
        self.params = params
        self.max_range = float(max_range)
        self.threads = ray_casting.threads
        self.squash = params.squash
        self.metres_per_cell, width, self.sigma_hit = params.resolved(map.resolution, self.max_range)
        reach = (width - 1) * self.metres_per_cell
        if reach < self.max_range - self.metres_per_cell / 2:  # a max reading must round into z_max
            raise LocalizerError(
                f"the beam table reaches {reach:g} m ({width} cells of {self.metres_per_cell:g} m) but the "
                f"max range is {self.max_range:g} m: raise beam.table_width or beam.metres_per_cell (or set 0)"
            )
        self.caster = caster if caster is not None else ray_casting.make_caster(map.grid, self.max_range)
        self.table = np.ascontiguousarray(
            beam_model_table(
                width,
                self.sigma_hit / self.metres_per_cell,
                params.alpha_hit,
                params.alpha_short,
                params.alpha_max,
                params.alpha_rand,
                params.short_model,
                params.lambda_short * self.metres_per_cell,
            )
        )
        self.prepared_table = rangelib.SensorTable(self.table)  # its logs, taken once

    def log_weights(
        self, poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray, laser_pose: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Log-weights of each particle given one scan.

        Parameters
        ----------
        poses : ndarray, shape (N, 3)
            Robot-centre poses, metres and radians, world frame.
        ranges : array_like, shape (K,)
            Measured ranges, metres (non-finite = no reading).
        angles : array_like, shape (K,)
            Beam angles relative to the laser heading, radians.
        laser_pose : array_like, shape (3,)
            The laser's mount pose in the robot frame, metres and radians.
        out : ndarray, shape (N,), float64, optional
            Array to fill.

        Returns
        -------
        ndarray, shape (N,), float64
            ``squash * sum_k log table[z_k, d_k]`` over the beams; NaN for a non-finite pose.
        """
        return self.caster.eval_sensor_model(
            np.ascontiguousarray(poses, dtype=float),
            angles,
            ranges,
            self.prepared_table,
            metres_per_cell=self.metres_per_cell,
            sensor_offset=tuple(np.asarray(laser_pose, dtype=float).tolist()),
            squash=self.params.squash,
            log=True,
            out=out,
            threads=self.threads,
        )
