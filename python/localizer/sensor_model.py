"""The beam sensor model (Probabilistic Robotics, section 6.3) as a precomputed table.

``table[z, d]`` is the likelihood of observing range ``z`` when the ray cast from the particle's
laser pose says ``d``, both in table cells (``z_max = W - 1``). The per-particle log-likelihood of a
scan is evaluated by rangelib's fused kernel (ray casting and table look-up in one pass, in C++).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

import rangelib
from localizer.errors import LocalizerError

if TYPE_CHECKING:
    from localizer.filter import FilterConfig

SHORT_MODELS = ("linear", "exponential")
BEAM_SELECTIONS = ("even", "stride", "interpolate")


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
        index = np.round(np.linspace(0, n - 1, beams)).astype(np.intp)
        return ranges[index], angles[index]
    wanted = np.linspace(angles[0], angles[-1], beams)
    return np.interp(wanted, angles, ranges), wanted


class SensorModel:
    """Per-particle log-likelihood of a laser scan under the beam model.

    Parameters
    ----------
    caster : rangelib ray caster
        Any object with rangelib's ``eval_sensor_model`` (``Bresenham``, ``RayMarching``, ...).
    config : FilterConfig
        Reads the sensor fields: table parameters (``table_width``, ``sigma_hit``, ``alpha_*``,
        ``short_model``, ``lambda_short``), ``metres_per_cell``, ``squash``, ``laser_offset``,
        ``beams``, ``beam_selection``, ``drop_max_range``, ``max_range``, ``threads``.

    Attributes
    ----------
    table : ndarray, shape (T, T)
        Likelihoods ``p(z | d)`` indexed ``[z, d]`` in table cells (``beam_model_table``).
    prepared_table : rangelib.SensorTable
        The same table as the kernel uses it, its logs taken once rather than on every scan.
    """

    def __init__(self, caster: Any, config: "FilterConfig") -> None:
        self.caster = caster
        self.config = config
        self.table = np.ascontiguousarray(
            beam_model_table(
                config.table_width,
                config.sigma_hit,
                config.alpha_hit,
                config.alpha_short,
                config.alpha_max,
                config.alpha_rand,
                config.short_model,
                config.lambda_short,
            )
        )
        self.prepared_table = rangelib.SensorTable(self.table)  # its logs, taken once

    def select(self, ranges: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The beams the model uses, ranges (K,) metres with dropped beams NaN, angles (K,) rad."""
        ranges, angles = select_beams(ranges, angles, self.config.beams, self.config.beam_selection)
        if self.config.drop_max_range:
            ranges = np.where(ranges >= self.config.max_range, np.nan, ranges)
        return ranges, angles

    def weights(self, poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Log-weights of each particle given one scan.

        Parameters
        ----------
        poses : ndarray, shape (N, 3)
            Robot-centre poses, metres and radians, world frame.
        ranges : array_like, shape (n,)
            Measured ranges, metres (non-finite = no reading).
        angles : array_like, shape (n,)
            Beam angles relative to the laser heading, radians.
        out : ndarray, shape (N,), float64, optional
            Array to fill.

        Returns
        -------
        ndarray, shape (N,), float64
            ``squash * sum_k log table[z_k, d_k]`` over the selected beams; NaN for a non-finite pose.
        """
        observed, beam_angles = self.select(ranges, angles)
        cfg = self.config
        return self.caster.eval_sensor_model(
            np.ascontiguousarray(poses, dtype=float),
            beam_angles,
            observed,
            self.prepared_table,
            metres_per_cell=cfg.metres_per_cell or None,  # 0: the kernel uses the grid resolution
            sensor_offset=tuple(cfg.laser_offset),
            squash=cfg.squash,
            log=True,
            out=out,
            threads=cfg.threads,
        )
