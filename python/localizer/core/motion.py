"""Odometry motion models: SE(2) increments applied to particles, with noise.

Odometry is used as Probabilistic Robotics (Thrun, Burgard, Fox), section 5.4 uses it: only the
*increment* between two odometry poses means anything, expressed in the frame of the first
(:func:`~localizer.core.se2.relative`), and it moves each particle by pose composition
``x_k = x_{k-1} (+) delta`` (:func:`~localizer.core.se2.compose`). Two noise models perturb the
increment per particle, in C++ (``rangelib.FilterCore``: Philox random numbers keyed by seed,
stream and particle, so the moves do not depend on the thread count); each is also the parameter set of its model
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

import rangelib
from localizer.core.params import Params, nonnegative, param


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

    def predict(self, core: rangelib.FilterCore, delta: tuple[float, float, float], threads: int) -> None:
        """Move the particles of ``core`` by noisy copies of ``delta`` (dx, dy, dtheta), in C++."""
        core.predict_gaussian(delta, sigma_x=self.sigma_x, sigma_y=self.sigma_y, sigma_theta=self.sigma_theta,
                              k_trans=self.k_trans, k_rot=self.k_rot, threads=threads)

    def sample(self, delta: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` noisy copies of ``delta`` (3,) -> (n, 3), headings wrapped (:func:`sample_increments`)."""
        return sample_increments(self, delta, n, rng)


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

    def predict(self, core: rangelib.FilterCore, delta: tuple[float, float, float], threads: int) -> None:
        """Move the particles of ``core`` by noisy copies of ``delta`` (dx, dy, dtheta), in C++."""
        core.predict_odometry(delta, alpha1=self.alpha1, alpha2=self.alpha2, alpha3=self.alpha3,
                              alpha4=self.alpha4, threads=threads)

    def sample(self, delta: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` noisy copies of ``delta`` (3,) -> (n, 3), headings wrapped (:func:`sample_increments`)."""
        return sample_increments(self, delta, n, rng)


MotionNoise = Union[GaussianNoise, OdometryNoise]

#: ``motion_model`` name -> its parameter (and noise) class; "none" moves particles exactly.
MOTION_MODELS: dict[str, type[GaussianNoise] | type[OdometryNoise] | None] = {
    "odometry": OdometryNoise,
    "gaussian": GaussianNoise,
    "none": None,
}


def predict(core: rangelib.FilterCore, delta: np.ndarray, noise: MotionNoise | None, threads: int) -> None:
    """Move every particle of ``core`` by a noisy copy of the odometry increment ``delta`` (3,)
    (exactly for ``noise`` None); headings wrapped into ``[-pi, pi)``."""
    # Python floats: pybind11 converts them faster than numpy scalars.
    increment = tuple(np.asarray(delta, dtype=float).reshape(3).tolist())
    if noise is None:
        core.predict(increment, threads=threads)
    else:
        noise.predict(core, increment, threads)


def sample_motion(
    poses: np.ndarray,
    delta: np.ndarray,
    noise: MotionNoise | None,
    rng: np.random.Generator,
) -> np.ndarray:
    """Move every particle by a noisy copy of the odometry increment (the filter's C++ step).

    Parameters
    ----------
    poses : ndarray, shape (N, 3)
        Particles, metres and radians.
    delta : array_like, shape (3,)
        Odometry increment in the robot frame of the previous pose (``relative(odom_prev, odom_now)``).
    noise : GaussianNoise, OdometryNoise or None
        The noise model; None moves every particle exactly (deterministic).
    rng : numpy.random.Generator
        Draws the seed of the counter-based generator.

    Returns
    -------
    ndarray, shape (N, 3)
        Moved particles, heading wrapped into ``[-pi, pi)``.
    """
    core = rangelib.FilterCore(int(rng.integers(2**63)))
    core.set_particles(np.asarray(poses, dtype=float))
    predict(core, delta, noise, threads=1)
    return np.array(core.particles)


def sample_increments(noise: MotionNoise, delta: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` noisy copies of ``delta`` (3,) -> (n, 3): the moves of ``n`` particles at the origin."""
    return sample_motion(np.zeros((n, 3)), delta, noise, rng)
