"""Odometry motion models: SE(2) increments applied to particles, with noise.

Odometry is used as Probabilistic Robotics (Thrun, Burgard, Fox), section 5.4 uses it: only the
*increment* between two odometry poses means anything, expressed in the frame of the first
(:func:`~localizer.core.se2.relative`), and it moves each particle by pose composition
``x_k = x_{k-1} (+) delta`` (:func:`~localizer.core.se2.compose`). Two noise models perturb the
increment per particle, vectorized; each is also the parameter set of its model
(``motion_model`` in the configuration, :data:`MOTION_MODELS`):

- :class:`GaussianNoise`: Gaussian noise on ``(dx, dy, dtheta)`` in the robot frame, with
  per-axis scales and terms proportional to the distance and angle moved (MIT RSS lab style).
- :class:`OdometryNoise`: ``sample_motion_model_odometry`` of Probabilistic Robotics table 5.6
  (rotate, translate, rotate, each with noise), parameters ``alpha1..alpha4``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from localizer.core.params import Params, nonnegative, param
from localizer.core.se2 import compose, wrap_angle

# Below this translation (metres) the direction of travel is undefined; treat it as a turn in place.
_MIN_TRANSLATION = 1e-6


@dataclass(frozen=True)
class GaussianNoise(Params):
    """Gaussian noise on the odometry increment, in the robot frame (MIT RSS lab style).

    Each particle's increment is ``delta + e`` with independent zero-mean Gaussian ``e`` of
    standard deviations

    - along x and y: ``sigma_x + k_trans * |t|`` and ``sigma_y + k_trans * |t|``,
    - of heading: ``sigma_theta + k_rot * |dtheta|``,

    where ``t = hypot(dx, dy)`` is the distance moved (metres) and ``dtheta`` the turn (radians).

    Attributes
    ----------
    sigma_x, sigma_y : float
        Per-update standard deviation in metres (robot frame: forward, left).
    sigma_theta : float
        Per-update standard deviation in radians.
    k_trans : float
        Metres of standard deviation per metre moved.
    k_rot : float
        Radians of standard deviation per radian turned.
    """

    section = "gaussian"

    sigma_x: float = param(0.01, "forward std per update, metres")
    sigma_y: float = param(0.01, "sideways std per update, metres")
    sigma_theta: float = param(0.01, "heading std per update, radians")
    k_trans: float = param(0.1, "x and y std per metre moved, m/m")
    k_rot: float = param(0.1, "heading std per radian turned, rad/rad")

    def problems(self) -> list[str]:
        return nonnegative(self, "sigma_x", "sigma_y", "sigma_theta", "k_trans", "k_rot")

    def sample(self, delta: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` noisy copies of ``delta`` (3,) -> (n, 3)."""
        t = float(np.hypot(delta[0], delta[1]))
        scale = np.array(
            [self.sigma_x + self.k_trans * t, self.sigma_y + self.k_trans * t, self.sigma_theta + self.k_rot * abs(delta[2])]
        )
        return delta + rng.standard_normal((n, 3)) * scale


@dataclass(frozen=True)
class OdometryNoise(Params):
    """``sample_motion_model_odometry``, Probabilistic Robotics table 5.6.

    The increment is split into a rotation ``rot1`` towards the direction of travel, a translation
    ``trans`` and a final rotation ``rot2``; each is perturbed by zero-mean Gaussian noise of
    variance

    - ``rot1``: ``alpha1 * rot1**2 + alpha2 * trans**2``
    - ``trans``: ``alpha3 * trans**2 + alpha4 * (rot1**2 + rot2**2)``
    - ``rot2``: ``alpha1 * rot2**2 + alpha2 * trans**2``

    Units: translations in **metres**, rotations in radians. ``alpha1`` and ``alpha3`` are
    dimensionless; ``alpha2`` is rad^2 per m^2 and ``alpha4`` is m^2 per rad^2, so values tuned for
    centimetres (the CMU 16-833 report's 0.0005, 0.0005, 0.001, 0.001) convert with
    :meth:`from_centimetres` (``alpha2 * 1e4``, ``alpha4 * 1e-4``).

    A backward move (direction of travel more than 90 degrees off the heading) is modelled as a
    negative translation, so reversing does not look like two half turns.
    """

    section = "odometry"

    alpha1: float = param(0.05, "rotation variance per rotation^2 (rad^2/rad^2)")
    alpha2: float = param(0.05, "rotation variance per translation^2 (rad^2/m^2)")
    alpha3: float = param(0.05, "translation variance per translation^2 (m^2/m^2)")
    alpha4: float = param(0.01, "translation variance per rotation^2 (m^2/rad^2)")

    def problems(self) -> list[str]:
        return nonnegative(self, "alpha1", "alpha2", "alpha3", "alpha4")

    @classmethod
    def from_centimetres(cls, alpha1: float, alpha2: float, alpha3: float, alpha4: float) -> "OdometryNoise":
        """The same model from alphas tuned with translations in centimetres."""
        return cls(alpha1, alpha2 * 1e4, alpha3, alpha4 * 1e-4)

    def sample(self, delta: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` noisy copies of ``delta`` (3,) -> (n, 3), increments in the robot frame."""
        trans = float(np.hypot(delta[0], delta[1]))
        rot1 = float(np.arctan2(delta[1], delta[0])) if trans > _MIN_TRANSLATION else 0.0
        if abs(rot1) > np.pi / 2:  # moving backwards
            rot1 = float(wrap_angle(rot1 + np.pi))
            trans = -trans
        rot2 = float(wrap_angle(delta[2] - rot1))
        std = np.sqrt(
            [
                self.alpha1 * rot1**2 + self.alpha2 * trans**2,
                self.alpha3 * trans**2 + self.alpha4 * (rot1**2 + rot2**2),
                self.alpha1 * rot2**2 + self.alpha2 * trans**2,
            ]
        )
        rot1_hat, trans_hat, rot2_hat = (np.array([rot1, trans, rot2]) + rng.standard_normal((n, 3)) * std).T
        return np.stack([trans_hat * np.cos(rot1_hat), trans_hat * np.sin(rot1_hat), rot1_hat + rot2_hat], axis=-1)


MotionNoise = Union[GaussianNoise, OdometryNoise]

#: ``motion_model`` name -> its parameter (and noise) class; "none" moves particles exactly.
MOTION_MODELS: dict[str, type[GaussianNoise] | type[OdometryNoise] | None] = {
    "odometry": OdometryNoise,
    "gaussian": GaussianNoise,
    "none": None,
}


def sample_motion(
    poses: np.ndarray,
    delta: np.ndarray,
    noise: MotionNoise | None,
    rng: np.random.Generator,
) -> np.ndarray:
    """Move every particle by a noisy copy of the odometry increment.

    Parameters
    ----------
    poses : ndarray, shape (N, 3)
        Particles, metres and radians.
    delta : array_like, shape (3,)
        Odometry increment in the robot frame of the previous pose (``relative(odom_prev, odom_now)``).
    noise : GaussianNoise, OdometryNoise or None
        The noise model; None moves every particle exactly (deterministic).
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (N, 3)
        Moved particles, heading wrapped into ``[-pi, pi)``.
    """
    delta = np.asarray(delta, dtype=float).reshape(3)
    deltas = delta if noise is None else noise.sample(delta, len(poses), rng)
    moved = compose(poses, deltas)
    moved[:, 2] = wrap_angle(moved[:, 2])
    return moved
