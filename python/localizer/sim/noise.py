"""The simulator's noise: wheel odometry that drifts, laser readings from the beam model's mixture.

Noise levels (``NOISE_LEVELS``; "none", "some", "more"), per odometry increment of distance
``d`` (m) and rotation ``r`` (rad) and per laser reading:

======================  ======  ======  ======
parameter               none    some    more
======================  ======  ======  ======
sigma_trans  m/sqrt(m)  0       0.02    0.05
sigma_lateral m/sqrt(m) 0       0.01    0.03
sigma_rot    rad/sqrt(rad) 0    0.03    0.08
sigma_rot_per_m rad/sqrt(m) 0   0.01    0.03
scale_bias              0       0.01    0.03
rotation_bias           0       0.01    0.03
range sigma  m          0       0.02    0.05
short / max / random    0       .03/.01/.01  .06/.03/.03
======================  ======  ======  ======
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from localizer.errors import LocalizerError


@dataclass(frozen=True)
class OdometryNoise:
    """Drift of simulated wheel odometry.

    Each true increment ``(dx, dy, dtheta)`` (robot frame of the previous pose), of distance
    ``d = hypot(dx, dy)``, is reported as::

        dx'     = (1 + scale_bias) dx + N(0, sigma_trans^2 d)
        dy'     = (1 + scale_bias) dy + N(0, sigma_lateral^2 d)
        dtheta' = (1 + rotation_bias) dtheta + N(0, sigma_rot^2 |dtheta| + sigma_rot_per_m^2 d)

    Variances grow in proportion to the motion, so the error is a random walk in the distance
    and angle travelled (independent slips), the same at any odometry rate; the biases (a wheel
    radius and a wheel base off by a fraction) make it drift systematically.

    Attributes
    ----------
    sigma_trans, sigma_lateral : float
        m / sqrt(m).
    sigma_rot : float
        rad / sqrt(rad).
    sigma_rot_per_m : float
        rad / sqrt(m).
    scale_bias, rotation_bias : float
        Relative errors of distance and rotation.
    """

    sigma_trans: float = 0.0
    sigma_lateral: float = 0.0
    sigma_rot: float = 0.0
    sigma_rot_per_m: float = 0.0
    scale_bias: float = 0.0
    rotation_bias: float = 0.0

    def apply(self, deltas: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy increments from true ones, both shape (M, 3), robot frame, metres and radians."""
        deltas = np.asarray(deltas, dtype=float).reshape(-1, 3)
        d = np.hypot(deltas[:, 0], deltas[:, 1])
        r = np.abs(deltas[:, 2])
        noise = rng.standard_normal(deltas.shape)
        return np.column_stack(
            [
                (1 + self.scale_bias) * deltas[:, 0] + self.sigma_trans * np.sqrt(d) * noise[:, 0],
                (1 + self.scale_bias) * deltas[:, 1] + self.sigma_lateral * np.sqrt(d) * noise[:, 1],
                (1 + self.rotation_bias) * deltas[:, 2]
                + np.sqrt(self.sigma_rot**2 * r + self.sigma_rot_per_m**2 * d) * noise[:, 2],
            ]
        )


@dataclass(frozen=True)
class ScanNoise:
    """Laser noise drawn from the beam model's mixture (Probabilistic Robotics, section 6.3).

    Each reading is, independently: with probability ``short_rate`` a short reading (an unmapped
    obstacle) drawn from the linear ``p_short(z) = 2 (1 - z/d) / d`` on ``[0, d]``; with
    ``max_rate`` a dropout reading ``max_range``; with ``random_rate`` uniform on
    ``[0, max_range]``; otherwise the exact range ``d`` plus ``N(0, sigma^2)`` (a beam that hits
    nothing reads ``max_range``). Readings are clipped to ``[0, max_range]``.

    Attributes
    ----------
    sigma : float
        Metres.
    short_rate, max_rate, random_rate : float
        Probabilities per reading.
    """

    sigma: float = 0.0
    short_rate: float = 0.0
    max_rate: float = 0.0
    random_rate: float = 0.0

    def __post_init__(self) -> None:
        rates = (self.short_rate, self.max_rate, self.random_rate)
        if self.sigma < 0 or min(rates) < 0 or sum(rates) > 1:
            raise LocalizerError(f"scan noise needs sigma >= 0 and rates >= 0 summing to <= 1, got {self}")

    def apply(self, exact: np.ndarray, max_range: float, rng: np.random.Generator) -> np.ndarray:
        """Noisy readings from exact ranges, any shape, metres."""
        exact = np.asarray(exact, dtype=float)
        hit = exact < max_range
        z = np.where(hit, exact + self.sigma * rng.standard_normal(exact.shape), max_range)
        u = rng.random(exact.shape)
        short = u < self.short_rate
        dropout = (u >= self.short_rate) & (u < self.short_rate + self.max_rate)
        rand = (u >= self.short_rate + self.max_rate) & (u < self.short_rate + self.max_rate + self.random_rate)
        # Inverse CDF of the linear p_short on [0, d]: z = d (1 - sqrt(v)).
        z = np.where(short & hit, exact * (1.0 - np.sqrt(rng.random(exact.shape))), z)
        z = np.where(dropout, max_range, z)
        z = np.where(rand, rng.uniform(0.0, max_range, exact.shape), z)
        return np.clip(z, 0.0, max_range)


NOISE_LEVELS: dict[str, tuple[OdometryNoise, ScanNoise]] = {
    "none": (OdometryNoise(), ScanNoise()),
    "some": (
        OdometryNoise(0.02, 0.01, 0.03, 0.01, 0.01, 0.01),
        ScanNoise(0.02, 0.03, 0.01, 0.01),
    ),
    "more": (
        OdometryNoise(0.05, 0.03, 0.08, 0.03, 0.03, 0.03),
        ScanNoise(0.05, 0.06, 0.03, 0.03),
    ),
}
