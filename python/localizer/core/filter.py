"""The particle filter (Monte Carlo Localization, Probabilistic Robotics sections 4.3 and 8.3).

State: particles (N, 3) and normalized weights (N,), numpy arrays owned by the filter. A step is
``predict(odometry increment)`` (the motion model, :mod:`localizer.core.motion`) then
``update(scan)`` (the selected sensor model, :mod:`localizer.core.sensors`; weights accumulated
in log space and normalized after subtracting the maximum; resampling when the effective sample
size drops below ``resampling.threshold * N``, :mod:`localizer.core.resampling`).
``update_landmarks(...)`` weighs them the same way by range-bearing landmark observations
(:mod:`localizer.core.landmarks`) when the filter was given a landmark map.

The state and the step are C++ (``rangelib.FilterCore``): the particles and weights stay there
between steps (``particles`` and ``weights`` are read-only views), the motion noise, the
weighing, resampling with KLD-sampling's count and the kept modes, and the estimate run on the
ray casters' thread pool with the GIL released, and the sensor kernel writes its log-likelihoods
straight into the core's scratch. Their random numbers are keyed by (seed, stream, particle), so
a run repeats exactly for a seed whatever the thread count. Python keeps the configuration, the
initialization and augmented MCL's injection (numpy, from ``rng``). Nothing loops over
particles or beams in Python.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from localizer.core.config import FilterConfig
import rangelib
from localizer.core.estimate import Estimate, check_estimator
from localizer.core.grid_map import Map
from localizer.core.initialization import SpawnRegion, gaussian_cloud
from localizer.core.landmarks import LandmarkMap, LandmarkModel
from localizer.core.motion import predict
from localizer.core.recovery import RecoveryRule
from localizer.core.resampling import kld_count, resampler, should_resample
from localizer.core.sensors import SENSOR_MODELS
from localizer.core.tempering import weighted_log_mean
from localizer.errors import LocalizerError


class ParticleFilter:
    """Monte Carlo Localization on a :class:`~localizer.core.grid_map.Map`.

    Parameters
    ----------
    map : Map
    config : FilterConfig, optional
        Defaults to ``FilterConfig()``.
    range_max : float or None
        The laser's maximum range, metres (readings at or beyond it hit nothing); the sensor
        model's cap unless ``scan.max_range`` overrides it. ``None``: not known yet (a stream
        that starts with landmarks), to be given by :meth:`set_range_max` before a scan.
    caster : rangelib ray caster, optional
        Share a caster that is already built (on ``map.grid``, capped at the sensor model's
        range) with a sensor model that casts rays.
    landmarks : LandmarkMap, optional
        Known landmarks, for :meth:`update_landmarks` (the ``landmarks`` section's model).

    Attributes
    ----------
    particles : ndarray, shape (N, 3)
        ``(x, y, theta)``, metres and radians, heading in ``[-pi, pi)``: a read-only view of the
        core's state at the time (a later step never changes it; copy to edit). Setting it
        copies the poses in and makes the weights uniform.
    weights : ndarray, shape (N,)
        Normalized weights, a read-only view likewise; setting it normalizes a copy.
    core : rangelib.FilterCore
        The C++ state and step.
    rng : numpy.random.Generator
        The generator of the initialization and of augmented MCL's injected poses.
    ess : float
        Effective sample size after the last update (before its resampling).
    weight_resets : int
        How many updates found no particle with a finite, positive weight and reset the weights
        to uniform.
    resamples : int
        How many updates resampled.
    recovery : RecoveryRule
        Augmented MCL's likelihood averages (``recovery`` section).
    injected : int
        How many random particles augmented MCL has injected.
    beta : float
        The exponent of the last update's likelihood, 1 when untempered (``tempering`` section,
        :mod:`localizer.core.tempering`).
    sensor_model
        The selected sensor model (``log_weights``), built on first use (a run of landmarks
        alone never builds it).
    landmark_model : LandmarkModel or None
        The landmark model, when the filter has a landmark map.
    """

    def __init__(
        self, map: Map, config: FilterConfig | None = None, *, range_max: float | None, caster: Any = None,
        landmarks: LandmarkMap | None = None,
    ) -> None:  # fmt: skip
        self.map = map
        self.config = config if config is not None else FilterConfig()
        cfg = self.config
        n = cfg.particles
        self.rng = np.random.default_rng(cfg.seed)
        self.core = rangelib.FilterCore(int(cfg.seed) % 2**64)
        self.threads = cfg.ray_casting.threads
        self.max_range = cfg.scan.range_cap(range_max) if range_max is not None else None
        self._caster = caster
        self._sensor_model: Any = None
        self.landmark_model = LandmarkModel(landmarks, cfg.landmarks) if landmarks is not None else None
        resampler(cfg.resampler)  # raises for an unknown one
        res, (cell_xy, cell_theta) = cfg.resampling, cfg.estimate.cells
        # How the core resamples, built once (the step is short enough for lookups to show); an update
        # without augmented MCL resamples inside the core call that weighs (core.update).
        self._plan = rangelib.ResamplePlan(
            cfg.resampler, threshold=res.threshold, cell_xy=cell_xy, cell_theta=cell_theta, epsilon=res.kld_epsilon,
            z=res.kld_z, low=cfg.particles, high=cfg.max_particles, keep_modes=res.keep_modes,
            mode_particles=res.mode_particles, wanted=cfg.particles, log_floor=res.mode_log_floor,
        )  # fmt: skip
        self.core.set_particles(np.zeros((n, 3)))
        self.weight_resets = 0
        self.resamples = 0
        self.injected = 0
        self.beta = 1.0
        self.recovery = RecoveryRule(cfg.recovery)
        self._spawn: SpawnRegion | None = None

    @property
    def sensor_model(self) -> Any:
        """The selected laser sensor model (built on first use: a caster or a distance field)."""
        if self._sensor_model is None:
            if self.max_range is None:
                raise LocalizerError("the laser's range_max is not known: ParticleFilter.set_range_max before a scan")
            cfg = self.config
            self._sensor_model = SENSOR_MODELS[cfg.sensor_model].build(
                self.map, cfg.sensor, max_range=self.max_range, ray_casting=cfg.ray_casting, caster=self._caster
            )
        return self._sensor_model

    def set_range_max(self, range_max: float) -> None:
        """Give the laser's maximum range (metres) to a filter made without it, before its first scan."""
        if self._sensor_model is not None:
            raise LocalizerError("the sensor model is built: its range cannot change")
        self.max_range = self.config.scan.range_cap(range_max)

    @property
    def n(self) -> int:
        """Number of particles (KLD-sampling changes it at each resampling)."""
        return self.core.size

    @property
    def particles(self) -> np.ndarray:
        """Particles (N, 3), a read-only view of the core's state (see the class)."""
        return self.core.particles

    @particles.setter
    def particles(self, poses: np.ndarray) -> None:
        self.core.set_particles(poses)

    @property
    def weights(self) -> np.ndarray:
        """Normalized weights (N,), a read-only view of the core's state."""
        return self.core.weights

    @weights.setter
    def weights(self, weights: np.ndarray) -> None:
        self.core.set_weights(weights)

    @property
    def ess(self) -> float:
        """Effective sample size ``1 / sum(w^2)`` after the last update (before its resampling)."""
        return self.core.ess

    def _set(self, particles: np.ndarray) -> None:
        self.core.set_particles(particles)

    @property
    def spawn_region(self) -> SpawnRegion:
        """Where random particles go (built on first use: a distance transform of the map)."""
        if self._spawn is None:
            self._spawn = SpawnRegion(self.map, self.config.initialization.clearance)
        return self._spawn

    def random_poses(self, count: int) -> np.ndarray:
        """``count`` poses (count, 3) uniform over the :attr:`spawn_region`, any heading."""
        return self.spawn_region.random_poses(count, self.rng)

    def initialize_global(self) -> None:
        """``max_particles`` particles uniform over the free space where the robot fits, any heading."""
        self._set(self.random_poses(self.config.max_particles))

    def initialize_pose(self, pose: np.ndarray, cov: np.ndarray | None = None) -> None:
        """Particles Gaussian around ``pose`` (3,) with covariance ``cov`` (3, 3).

        The default covariance is ``initialization``'s (:meth:`InitParams.covariance`).
        """
        cov = self.config.initialization.covariance() if cov is None else cov
        self._set(gaussian_cloud(pose, cov, self.n, self.rng))

    def predict(self, delta: np.ndarray) -> None:
        """Move the particles by the odometry increment ``delta`` (3,), ``relative(odom_prev, odom_now)``."""
        predict(self.core, delta, self.config.motion, self.threads)

    def update(self, ranges: np.ndarray, angles: np.ndarray, *, laser_pose: np.ndarray, range_min: float = 0.0) -> None:
        """Weigh the particles by a scan, then resample if the ESS is low.

        Parameters
        ----------
        ranges : array_like, shape (n,)
            Measured ranges, metres (non-finite = no reading).
        angles : array_like, shape (n,)
            Beam angles relative to the laser heading, radians.
        laser_pose : array_like, shape (3,)
            The laser's mount pose in the robot frame, metres and radians.
        range_min : float
            Readings below it are no readings, metres.
        """
        model = self.sensor_model  # raises without a range_max
        observed, beam_angles = self.config.scan.select(ranges, angles, range_min, self.max_range)
        out = self.core.log_likelihoods()  # the kernel writes into the core's scratch
        log_w = model.log_weights(self.core.particles, observed, beam_angles, laser_pose, out=out)
        readings = 0
        if self.recovery.enabled:  # only augmented MCL's averages need the readings
            # The beams the weights are products over: a model that skips beams says how many it kept.
            beams = getattr(model, "beams_weighed", None)
            readings = int(np.isfinite(observed).sum()) if beams is None else beams
        self._weigh(log_w, out, readings, model.squash)

    def update_landmarks(
        self, ranges: np.ndarray, bearings: np.ndarray, ids: np.ndarray, *, sensor_pose: np.ndarray = np.zeros(3)
    ) -> None:
        """Weigh the particles by range-bearing landmark observations, then resample if the ESS is low.

        Parameters
        ----------
        ranges : array_like, shape (M,)
            Distances to the landmarks, metres.
        bearings : array_like, shape (M,)
            Their directions relative to the sensor heading, radians.
        ids : array_like, shape (M,), int
            The landmark of each observation, -1 unknown (see :class:`LandmarkModel`).
        sensor_pose : array_like, shape (3,)
            The sensor's mount pose in the robot frame, metres and radians.

        Raises
        ------
        LocalizerError
            When the filter has no landmark map, or for an id not in it.
        """
        if self.landmark_model is None:
            raise LocalizerError("landmark observations need a landmark map (ParticleFilter(landmarks=...), --landmarks FILE)")
        log_w = self.landmark_model.log_weights(self.core.particles, ranges, bearings, ids, sensor_pose)
        # No readings for augmented MCL: its averages are of per-beam laser likelihoods, another scale.
        self._weigh(log_w, self.core.log_likelihoods(), 0, self.landmark_model.squash)

    def _weigh(self, log_w: np.ndarray, out: np.ndarray, readings: int, squash: float) -> None:
        """Multiply the weights by a measurement's likelihoods (log (N,), of ``readings`` readings
        each raised to ``squash``; in the core's scratch ``out`` or copied there, and tempered there),
        normalise in C++ (NaN counts as zero likelihood; no finite weight resets them to uniform),
        and resample if the ESS is low."""
        if log_w is not out:
            out[:] = log_w
        # Tempering: L^beta when the full likelihood would collapse a spread cloud (core/tempering.py).
        self.beta = self.config.tempering.temper(out, self.core.weights, spread=self.n > self.config.particles)
        if self.recovery.enabled:  # a rule that injects reads the averages before the resampling
            # Its averages are of the full likelihood: a tempered one reads lower (Jensen), which
            # would keep it injecting, the cloud spread and the updates tempered.
            full_mean = None if self.beta == 1.0 else weighted_log_mean(out / self.beta, self.core.weights)
            log_mean = self.core.weigh(threads=self.threads)
            if log_mean is not None:
                self.recovery.observe(log_mean if full_mean is None else full_mean, readings, squash)
            if should_resample(self.core.ess, self.core.size, self._plan.threshold):
                self.resample()
        else:  # the weighing, the decision, KLD-sampling's count and the resampling: one core call
            log_mean, resampled = self.core.update(self._plan, threads=self.threads)
            self.resamples += resampled
        if log_mean is None:
            self.weight_resets += 1

    @property
    def injection_probability(self) -> float:
        """Augmented MCL's share of random particles at the next resampling (:class:`RecoveryRule`)."""
        return self.recovery.injection_probability

    def resample(self) -> None:
        """Draw a new particle set with the configured resampler (in C++).

        The count is KLD-sampling's when ``initial_particles_factor`` exceeds 1: the bins (the
        cluster buckets) of a ``max_particles`` draw with augmented MCL's share injected, so that
        a lost filter searches with up to ``max_particles`` (Fox 2003 counts the bins of the new
        sample, random particles included). Light clusters are then topped up (the kept modes,
        ``resampling.keep_modes``: the one case where the new weights are not all equal; every
        cluster's particles share its weight, so that the cloud represents the same distribution
        while a hypothesis the recent scans disfavour survives until later scans decide, as in
        clustered particle filtering, Milstein et al. 2002), and augmented MCL replaces an
        ``injection_probability`` share of the drawn particles by random free-space poses.
        """
        self.resamples += 1
        if self.injection_probability <= 0:  # the bins a draw fills are those of the particles it picked
            self.core.resample_by(self._plan, threads=self.threads)
            return
        cfg, res = self.config, self.config.resampling
        count = self.n
        if cfg.max_particles > cfg.particles:  # Fox 2003 counts the bins of the new sample, random particles included
            largest = self.particles[self.core.draw(cfg.resampler, cfg.max_particles, threads=self.threads)]
            self.recovery.inject(largest, self.random_poses, self.rng)
            count = kld_count(largest, cfg.estimate.cells, res.kld_epsilon, res.kld_z, cfg.particles, cfg.max_particles)
        self.core.resample_by(self._plan, count=count, threads=self.threads)
        particles = np.array(self.particles)
        replaced = self.recovery.inject(particles, self.random_poses, self.rng)
        if replaced.size:  # a random particle weighs as much as an average one
            self.core.replace(replaced, particles[replaced])
        self.injected += replaced.size

    def estimate(self) -> Estimate:
        """The pose estimate (``estimate`` section) and its covariance, in C++."""
        est = self.config.estimate
        check_estimator(est.estimator)
        return Estimate(*self.core.estimate(est.estimator == "cluster", cell_xy=est.cluster_xy,
                                            cell_theta=est.cluster_theta, threads=self.threads))
