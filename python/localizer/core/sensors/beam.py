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


@dataclass(frozen=True)
class BeamParams(Params):
    """Parameters of the beam model (``sensor_model: beam``), Probabilistic Robotics section 6.3.

    Ranges enter the table in cells of ``metres_per_cell``; the table spans cells
    ``0 .. table_width - 1``, the last being ``z_max``, where max-range readings land.
    """

    section = "beam"

    table_width: int = param(410, "table size W (cells 0..W-1, z_max = W-1; 410 x 0.2 m covers 81.83 m)")
    sigma_hit: float = param(5.0, "std of the hit Gaussian, table cells (5 = 1 m at 0.2 m per cell)")
    alpha_hit: float = param(0.74, "mixture weight of hits (AMCL z_hit)")
    alpha_short: float = param(0.07, "mixture weight of short readings (AMCL z_short)")
    alpha_max: float = param(0.07, "mixture weight of max-range readings (AMCL z_max)")
    alpha_rand: float = param(0.12, "mixture weight of random readings (AMCL z_rand)")
    short_model: str = param("linear", f"short-reading model, one of {list(SHORT_MODELS)}")
    lambda_short: float = param(0.05, "rate of the exponential short model, per table cell")
    metres_per_cell: float = param(0.2, "metres per table cell; 0 = the map resolution")
    squash: float = param(0.1, "exponent on each beam's likelihood (overconfidence guard; chosen on the Wean logs)")

    def problems(self) -> list[str]:
        return failed(
            (self.table_width >= 2, "table_width must be >= 2"),
            (self.sigma_hit > 0, "sigma_hit must be > 0 table cells"),
            (self.short_model in SHORT_MODELS, f"short_model must be one of {list(SHORT_MODELS)}"),
            (self.lambda_short > 0, "lambda_short must be > 0 per table cell"),
            (self.squash > 0, "squash must be > 0"),
            (self.metres_per_cell >= 0, "metres_per_cell must be >= 0 (0 = the map resolution)"),
            (
                min(self.alpha_hit, self.alpha_short, self.alpha_max, self.alpha_rand) >= 0
                and self.alpha_hit + self.alpha_short + self.alpha_max + self.alpha_rand > 0,
                "alpha_* must be >= 0 and not all zero",
            ),
        )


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
        metres_per_cell = params.metres_per_cell or map.resolution
        reach = (params.table_width - 1) * metres_per_cell
        if reach < self.max_range - metres_per_cell / 2:  # a max reading must round into z_max
            raise LocalizerError(
                f"the beam table reaches {reach:g} m ({params.table_width} cells of {metres_per_cell:g} m) but the "
                f"max range is {self.max_range:g} m: raise beam.table_width or beam.metres_per_cell"
            )
        self.caster = caster if caster is not None else ray_casting.make_caster(map.grid, self.max_range)
        self.table = np.ascontiguousarray(
            beam_model_table(
                params.table_width,
                params.sigma_hit,
                params.alpha_hit,
                params.alpha_short,
                params.alpha_max,
                params.alpha_rand,
                params.short_model,
                params.lambda_short,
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
            metres_per_cell=self.params.metres_per_cell or None,  # 0: the kernel uses the grid resolution
            sensor_offset=tuple(float(v) for v in laser_pose),
            squash=self.params.squash,
            log=True,
            out=out,
            threads=self.threads,
        )
