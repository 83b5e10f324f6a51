"""The particle filter (Monte Carlo Localization, Probabilistic Robotics sections 4.3 and 8.3).

State: particles (N, 3) and normalized weights (N,), numpy arrays owned by the filter. A step is
``predict(odometry increment)`` (motion model, section 5.4) then ``update(scan)`` (beam model,
section 6.3, through rangelib's fused ray-casting + table kernel; weights accumulated in log
space and normalized after subtracting the maximum; resampling when the effective sample size
drops below ``resample_threshold * N``). Nothing loops over particles or beams in Python.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.ndimage import distance_transform_edt

from localizer.casters import METHODS, make_caster
from localizer.errors import LocalizerError
from localizer.estimate import ESTIMATORS, Estimate, bucket_indices, cluster_labels, estimate_pose
from localizer.maps import Map
from localizer.motion_model import GaussianNoise, MotionNoise, OdometryNoise, sample_motion, wrap_angle
from localizer.recovery import RecoveryRule
from localizer.resampling import RESAMPLERS, draw_counts, effective_sample_size, resampler, should_resample
from localizer.sensor_model import BEAM_SELECTIONS, SHORT_MODELS, SensorModel

MOTION_MODELS = ("odometry", "gaussian")


def _param(default: Any, doc: str) -> Any:
    """A config field with its documentation (``FilterConfig.documentation()`` reads it)."""
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True)
class FilterConfig:
    """Every parameter of the filter, with its default. Flat: one key per parameter.

    ``from_dict`` / ``to_dict`` read and write the same flat mapping (e.g. a TOML or YAML file);
    ``documentation()`` gives each parameter's one-line description.
    """

    # --- particles, ray casting, run-time
    particles: int = _param(5000, "number of particles N (the fewest KLD-sampling keeps)")
    initial_particles_factor: float = _param(
        40.0, "a global initialization draws this many times particles, also KLD-sampling's cap (1 = fixed count)"
    )
    kld_epsilon: float = _param(0.05, "KLD-sampling: bound on the K-L distance to the true posterior")
    kld_z: float = _param(2.33, "KLD-sampling: upper standard normal quantile of the bound (2.33 = 99%)")
    method: str = _param("cddt", f"ray-casting method, one of {list(METHODS)} (cddt: 96% of rays within a cell; bl, rm: exact)")
    max_range: float = _param(81.83, "ray-casting range cap, metres (readings beyond count as max range; the CMU laser's)")
    theta_bins: int = _param(0, "heading bins of cddt / pcddt / glt, 0 = rangelib's default")
    threads: int = _param(0, "worker threads of the ray-casting kernel, 0 = all cores")
    seed: int = _param(0, "seed of the filter's random generator")
    # --- motion model (Probabilistic Robotics 5.4)
    motion_model: str = _param("odometry", f"odometry noise model, one of {list(MOTION_MODELS)}")
    deterministic: bool = _param(False, "move particles by the odometry increment without noise")
    odom_alpha1: float = _param(0.05, "odometry model: rotation variance per rotation^2 (rad^2/rad^2)")
    odom_alpha2: float = _param(0.05, "odometry model: rotation variance per translation^2 (rad^2/m^2)")
    odom_alpha3: float = _param(0.05, "odometry model: translation variance per translation^2 (m^2/m^2)")
    odom_alpha4: float = _param(0.01, "odometry model: translation variance per rotation^2 (m^2/rad^2)")
    motion_sigma_x: float = _param(0.01, "gaussian model: forward std per update, metres")
    motion_sigma_y: float = _param(0.01, "gaussian model: sideways std per update, metres")
    motion_sigma_theta: float = _param(0.01, "gaussian model: heading std per update, radians")
    motion_k_trans: float = _param(0.1, "gaussian model: x/y std per metre moved, m/m")
    motion_k_rot: float = _param(0.1, "gaussian model: heading std per radian turned, rad/rad")
    # --- sensor model (Probabilistic Robotics 6.3)
    table_width: int = _param(410, "beam model table size W (cells 0..W-1, z_max = W-1; 410 x 0.2 m covers 81.83 m)")
    sigma_hit: float = _param(5.0, "std of the hit Gaussian, table cells (5 = 1 m at 0.2 m per cell)")
    alpha_hit: float = _param(0.74, "mixture weight of hits")
    alpha_short: float = _param(0.07, "mixture weight of short readings")
    alpha_max: float = _param(0.07, "mixture weight of max-range readings")
    alpha_rand: float = _param(0.12, "mixture weight of random readings")
    short_model: str = _param("linear", f"short-reading model, one of {list(SHORT_MODELS)}")
    lambda_short: float = _param(0.05, "rate of the exponential short model, per table cell")
    metres_per_cell: float = _param(0.2, "metres per table cell; 0 = the map resolution")
    squash: float = _param(0.1, "exponent on each beam's likelihood (overconfidence guard; chosen on the Wean logs)")
    beams: int = _param(60, "beams used per scan, 0 = all")
    beam_selection: str = _param("even", f"how beams are picked, one of {list(BEAM_SELECTIONS)}")
    drop_max_range: bool = _param(False, "ignore readings >= max_range instead of scoring them")
    laser_offset: tuple[float, float, float] = _param((0.25, 0.0, 0.0), "laser pose (x, y, theta) in the robot frame, m, rad (the CMU robot's)")
    # --- resampling (Probabilistic Robotics 4.3.4)
    resampler: str = _param("systematic", f"resampling scheme, one of {list(RESAMPLERS)}")
    resample_threshold: float = _param(0.5, "resample when ESS < threshold * N (1.0 = always)")
    keep_modes: int = _param(16, "resampling keeps this many of the heaviest clusters alive, however light (0 = off)")
    mode_particles: int = _param(100, "... with at least this many particles each (at most particles / keep_modes), weighted by the cluster's share")
    mode_log_floor: float = _param(100.0, "... while a cluster's log weight is within this of the heaviest's")
    # --- initialization, estimate, update gates
    init_sigma_xy: float = _param(0.5, "std of x and y around an initial pose, metres")
    init_sigma_theta: float = _param(0.4, "std of the heading around an initial pose, radians")
    init_clearance: float = _param(0.25, "global initialization only where the nearest wall or unknown cell is this far, metres")
    recovery_alpha_slow: float = _param(0.0, "augmented MCL: rate of the long-term likelihood average, 0 = no injection")
    recovery_alpha_fast: float = _param(0.0, "augmented MCL: rate of the short-term likelihood average, 0 = no injection")
    estimator: str = _param("cluster", f"pose estimate, one of {list(ESTIMATORS)}")
    cluster_xy: float = _param(0.5, "cluster bucket size in x and y, metres")
    cluster_theta: float = _param(float(np.deg2rad(10.0)), "cluster bucket size in heading, radians")
    update_min_d: float = _param(0.3, "sensor update only after moving this far since the last, metres")
    update_min_a: float = _param(0.3, "... or turning this much, radians")

    def __post_init__(self) -> None:
        object.__setattr__(self, "laser_offset", tuple(float(v) for v in self.laser_offset))
        checks = [
            (self.particles >= 1, "particles must be >= 1"),
            (self.initial_particles_factor >= 1, "initial_particles_factor must be >= 1"),
            (0 < self.kld_epsilon and self.kld_z > 0, "kld_epsilon and kld_z must be > 0"),
            (0 <= self.recovery_alpha_slow <= 1 and 0 <= self.recovery_alpha_fast <= 1,
             "recovery_alpha_slow and recovery_alpha_fast must be in [0, 1]"),
            (self.method in METHODS, f"method must be one of {list(METHODS)}"),
            (self.max_range > 0, "max_range must be > 0"),
            (self.threads >= 0, "threads must be >= 0"),
            (self.theta_bins >= 0, "theta_bins must be >= 0"),
            (self.motion_model in MOTION_MODELS, f"motion_model must be one of {list(MOTION_MODELS)}"),
            (self.short_model in SHORT_MODELS, f"short_model must be one of {list(SHORT_MODELS)}"),
            (self.beam_selection in BEAM_SELECTIONS, f"beam_selection must be one of {list(BEAM_SELECTIONS)}"),
            (self.resampler in RESAMPLERS, f"resampler must be one of {list(RESAMPLERS)}"),
            (self.estimator in ESTIMATORS, f"estimator must be one of {list(ESTIMATORS)}"),
            (0.0 <= self.resample_threshold <= 1.0, "resample_threshold must be in [0, 1]"),
            (self.beams >= 0, "beams must be >= 0"),
            (self.squash > 0, "squash must be > 0"),
            (self.metres_per_cell >= 0, "metres_per_cell must be >= 0 (0 = the map resolution)"),
            (len(self.laser_offset) == 3, "laser_offset must be (x, y, theta)"),
            (self.cluster_xy > 0 and self.cluster_theta > 0, "cluster_xy and cluster_theta must be > 0"),
            (self.keep_modes >= 0, "keep_modes must be >= 0"),
            (self.mode_particles >= 1, "mode_particles must be >= 1"),
            (self.mode_log_floor > 0, "mode_log_floor must be > 0"),
        ]
        nonnegative = [
            "odom_alpha1", "odom_alpha2", "odom_alpha3", "odom_alpha4", "motion_sigma_x", "motion_sigma_y",
            "motion_sigma_theta", "motion_k_trans", "motion_k_rot", "init_sigma_xy", "init_sigma_theta",
            "update_min_d", "update_min_a", "init_clearance",
        ]  # fmt: skip
        checks += [(getattr(self, name) >= 0, f"{name} must be >= 0") for name in nonnegative]
        for ok, message in checks:
            if not ok:
                raise LocalizerError(f"bad filter configuration: {message}")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "FilterConfig":
        """Config from a flat mapping of parameter names to values; missing ones take the default.

        Raises
        ------
        LocalizerError
            Naming any unknown key, or a value of the wrong type or out of range.
        """
        fields = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - set(fields))
        if unknown:
            raise LocalizerError(f"unknown filter parameter(s): {', '.join(unknown)}")
        converted = {}
        for name, value in values.items():
            default = fields[name].default
            try:
                if isinstance(value, bool) != isinstance(default, bool):  # bool is an int in Python
                    raise TypeError
                if name == "laser_offset":
                    converted[name] = tuple(float(v) for v in value)
                elif isinstance(default, int) and not isinstance(default, bool):
                    if float(value) != int(value):
                        raise TypeError
                    converted[name] = int(value)
                else:
                    converted[name] = type(default)(value)
            except (TypeError, ValueError):
                raise LocalizerError(f"filter parameter {name}: bad value {value!r}") from None
        return cls(**converted)

    def to_dict(self) -> dict[str, Any]:
        """The flat mapping ``from_dict`` reads (laser_offset as a list)."""
        values = dataclasses.asdict(self)
        values["laser_offset"] = list(self.laser_offset)
        return values

    @classmethod
    def documentation(cls) -> dict[str, str]:
        """One-line description of each parameter, by name."""
        return {f.name: f.metadata["doc"] for f in dataclasses.fields(cls)}

    def update_due(self, since_update: np.ndarray) -> bool:
        """Whether the robot moved enough for a sensor update (AMCL's update_min_d / update_min_a).

        ``since_update`` (3,) is the odometry increment since the last update,
        ``relative(odom_at_last_update, odom_now)``; zero gates update on every scan.
        """
        dx, dy, dtheta = np.asarray(since_update, dtype=float).reshape(3)
        return bool(np.hypot(dx, dy) >= self.update_min_d or abs(dtheta) >= self.update_min_a)

    @property
    def max_particles(self) -> int:
        """The largest particle count: a global initialization's, KLD-sampling's cap."""
        return max(self.particles, int(round(self.particles * self.initial_particles_factor)))

    def motion_noise(self) -> MotionNoise | None:
        """The configured noise model, None when ``deterministic``."""
        if self.deterministic:
            return None
        if self.motion_model == "odometry":
            return OdometryNoise(self.odom_alpha1, self.odom_alpha2, self.odom_alpha3, self.odom_alpha4)
        return GaussianNoise(
            self.motion_sigma_x, self.motion_sigma_y, self.motion_sigma_theta, self.motion_k_trans, self.motion_k_rot
        )


class ParticleFilter:
    """Monte Carlo Localization on a :class:`~localizer.maps.Map`.

    Parameters
    ----------
    map : Map
    config : FilterConfig, optional
        Defaults to ``FilterConfig()``.
    caster : rangelib ray caster, optional
        Share a caster that is already built (it must be on ``map.grid``); else one is made
        from ``config.method`` and ``config.max_range``.

    Attributes
    ----------
    particles : ndarray, shape (N, 3)
        ``(x, y, theta)``, metres and radians, heading in ``[-pi, pi)``.
    weights : ndarray, shape (N,)
        Normalized weights.
    ess : float
        Effective sample size after the last update (before its resampling).
    weight_resets : int
        How many updates found no particle with a finite, positive weight and reset the weights
        to uniform.
    resamples : int
        How many updates resampled.
    recovery : RecoveryRule
        Augmented MCL's likelihood averages (``recovery_alpha_slow/fast``).
    injected : int
        How many random particles augmented MCL has injected.
    """

    def __init__(self, map: Map, config: FilterConfig | None = None, *, caster: Any = None) -> None:
        self.map = map
        self.config = config if config is not None else FilterConfig()
        n = self.config.particles
        self.rng = np.random.default_rng(self.config.seed)
        self.caster = caster if caster is not None else make_caster(
            map.grid, self.config.method, self.config.max_range, self.config.theta_bins
        )
        self.sensor_model = SensorModel(self.caster, self.config)
        self.motion_noise = self.config.motion_noise()
        self._resample = resampler(self.config.resampler)
        self.particles = np.zeros((n, 3))
        self.weights = np.full(n, 1.0 / n)
        self.ess = float(n)
        self.weight_resets = 0
        self.resamples = 0
        self.injected = 0
        self.recovery = RecoveryRule(self.config.recovery_alpha_slow, self.config.recovery_alpha_fast)
        self._spawn_cells: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of particles (KLD-sampling changes it at each resampling)."""
        return len(self.particles)

    def _set(self, particles: np.ndarray) -> None:
        particles[:, 2] = wrap_angle(particles[:, 2])
        self.particles = particles
        self.weights = np.full(self.n, 1.0 / self.n)
        self.ess = float(self.n)

    def spawn_cells(self) -> np.ndarray:
        """Flat indices of the free cells where a random particle may go.

        Those at least ``init_clearance`` from every cell that is not free (occupied or unknown),
        where the robot fits; all free cells if none is that far.
        """
        if self._spawn_cells is None:
            free = self.map.free
            clearance = distance_transform_edt(free) * self.map.resolution  # to the nearest non-free cell
            roomy = free & (clearance >= self.config.init_clearance)
            self._spawn_cells = np.flatnonzero(roomy if roomy.any() else free)
            if len(self._spawn_cells) == 0:
                raise LocalizerError("the map has no free cell to put particles in")
        return self._spawn_cells

    def random_poses(self, count: int) -> np.ndarray:
        """``count`` poses (count, 3) uniform over :meth:`spawn_cells`, any heading."""
        cells = self.spawn_cells()
        cells = cells[self.rng.integers(len(cells), size=count)]
        rows, cols = np.divmod(cells, self.map.shape[1])
        uv = np.stack([cols, rows], axis=-1) + self.rng.random((count, 2))
        return np.column_stack([self.map.cell_to_world(uv), self.rng.uniform(-np.pi, np.pi, count)])

    def initialize_global(self) -> None:
        """``max_particles`` particles uniform over the free space where the robot fits, any heading."""
        self._set(self.random_poses(self.config.max_particles))

    def initialize_pose(self, pose: np.ndarray, cov: np.ndarray | None = None) -> None:
        """Particles Gaussian around ``pose`` (3,) with covariance ``cov`` (3, 3).

        The default covariance is ``diag(init_sigma_xy^2, init_sigma_xy^2, init_sigma_theta^2)``.
        """
        cfg = self.config
        if cov is None:
            cov = np.diag([cfg.init_sigma_xy**2, cfg.init_sigma_xy**2, cfg.init_sigma_theta**2])
        pose = np.asarray(pose, dtype=float).reshape(3)
        cov = np.asarray(cov, dtype=float).reshape(3, 3)
        if not np.all(np.isfinite(pose)) or not np.all(np.isfinite(cov)):
            raise LocalizerError("initial pose and covariance must be finite")
        self._set(self.rng.multivariate_normal(pose, cov, size=self.n, method="eigh"))

    def predict(self, delta: np.ndarray) -> None:
        """Move the particles by the odometry increment ``delta`` (3,), ``relative(odom_prev, odom_now)``."""
        self.particles = sample_motion(self.particles, delta, self.motion_noise, self.rng)

    def update(self, ranges: np.ndarray, angles: np.ndarray) -> None:
        """Weigh the particles by a scan, then resample if the ESS is low.

        Parameters
        ----------
        ranges : array_like, shape (K,)
            Measured ranges, metres (non-finite = no reading).
        angles : array_like, shape (K,)
            Beam angles relative to the laser heading, radians.
        """
        log_w = self.sensor_model.weights(self.particles, ranges, angles)
        with np.errstate(divide="ignore"):
            log_w += np.log(self.weights)  # weights carry over when the last update did not resample
        log_w[np.isnan(log_w)] = -np.inf
        best = log_w.max()
        if not np.isfinite(best):
            self.weight_resets += 1
            self.weights = np.full(self.n, 1.0 / self.n)
        else:
            weights = np.exp(log_w - best)
            total = weights.sum()
            self.weights = weights / total
            if self.recovery.enabled:  # only a rule that injects needs the averages (and the beam count)
                observed, _ = self.sensor_model.select(ranges, angles)
                self.recovery.observe(best + np.log(total), int(np.isfinite(observed).sum()), self.config.squash)
        self.ess = effective_sample_size(self.weights)
        if should_resample(self.ess, self.n, self.config.resample_threshold):
            self.resample()

    @property
    def injection_probability(self) -> float:
        """Augmented MCL's share of random particles at the next resampling (:class:`RecoveryRule`)."""
        return self.recovery.injection_probability

    def kld_count(self, particles: np.ndarray) -> int:
        """Particles KLD-sampling wants for a cloud like ``particles`` (N, 3) (Fox 2003).

        With ``k`` occupied bins (``cluster_xy`` x ``cluster_xy`` x ``cluster_theta``), the
        count that bounds the K-L distance by ``kld_epsilon`` with probability given by
        ``kld_z``, clipped to ``[particles, max_particles]``.
        """
        cfg = self.config
        x, y, t = (bucket_indices(particles[:, axis], size)
                   for axis, size in enumerate((cfg.cluster_xy, cfg.cluster_xy, cfg.cluster_theta)))
        k = len(np.unique((x * (int(y.max()) + 1) + y) * (int(t.max()) + 1) + t))
        if k <= 1:
            return cfg.particles
        a = 2.0 / (9.0 * (k - 1))
        wanted = (k - 1) / (2.0 * cfg.kld_epsilon) * (1.0 - a + np.sqrt(a) * cfg.kld_z) ** 3
        return int(np.clip(np.ceil(wanted), cfg.particles, cfg.max_particles))

    def _inject(self, particles: np.ndarray) -> np.ndarray:
        """Replace an ``injection_probability`` share of ``particles`` (M, 3) by random poses, in place.

        Returns the indices replaced (a binomial count of them: each particle independently).
        """
        count = int(self.rng.binomial(len(particles), self.injection_probability))
        if not count:
            return np.zeros(0, dtype=np.intp)
        replaced = self.rng.choice(len(particles), count, replace=False)
        particles[replaced] = self.random_poses(count)
        return replaced

    def resample(self) -> None:
        """Draw a new particle set with the configured resampler.

        The count is KLD-sampling's when ``initial_particles_factor`` exceeds 1: :meth:`kld_count`
        of a ``max_particles`` draw with augmented MCL's share injected, so that a lost filter
        searches with up to ``max_particles`` (Fox 2003 counts the bins of the new sample, random
        particles included). Light clusters are then topped up (:meth:`_keep_modes`, the one case
        where the new weights are not all equal), and augmented MCL replaces an
        ``injection_probability`` share of the drawn particles by random free-space poses.
        """
        cfg = self.config
        count = self.n
        if cfg.max_particles > cfg.particles:
            if self.injection_probability > 0:
                largest = self.particles[self._resample(self.weights, cfg.max_particles, self.rng)]
                self._inject(largest)
            else:  # the bins a draw fills are those of the particles it picked: each one once will do
                picked = draw_counts(cfg.resampler, self.weights, cfg.max_particles, self.rng)
                largest = self.particles[np.flatnonzero(picked)]
            count = self.kld_count(largest)
        indices = self._resample(self.weights, count, self.rng)
        weights = None
        if cfg.keep_modes > 0:
            indices, weights = self._keep_modes(indices)
        count = len(indices)
        particles = self.particles[indices]
        replaced = self._inject(particles)
        if replaced.size and weights is not None:  # a random particle weighs as much as an average one
            weights[replaced] = 1.0 / count
            weights /= weights.sum()
        self.injected += replaced.size
        self.particles = particles
        self.weights = np.full(count, 1.0 / count) if weights is None else weights
        self.resamples += 1

    def _keep_modes(self, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Top up light clusters that a resampling draw ``indices`` (M,) left nearly empty.

        Of the ``keep_modes`` heaviest clusters (:func:`cluster_labels`) within
        ``mode_log_floor`` of the heaviest in log weight, each gets at least ``mode_particles``
        particles (at most ``particles / keep_modes``: the kept clusters together never take more
        than the configured count), drawn from its own members; every cluster's particles then
        share its weight equally, so the cloud still represents the same distribution (importance
        weights) while a hypothesis the recent scans disfavour survives until later scans decide
        (clustered particle filtering, Milstein et al. 2002). Returns the indices and their
        normalized weights, or the indices and None (uniform) when nothing was added.
        """
        cfg = self.config
        labels = cluster_labels(self.particles, cfg.cluster_xy, cfg.cluster_theta)
        mass = np.bincount(labels, weights=self.weights)
        heaviest = np.argsort(mass)[::-1][: cfg.keep_modes]
        with np.errstate(divide="ignore"):
            heaviest = heaviest[np.log(mass[heaviest]) >= np.log(mass[heaviest[0]]) - cfg.mode_log_floor]
        drawn = np.bincount(labels[indices], minlength=len(mass))
        extra = []
        for cluster in heaviest:
            missing = min(cfg.mode_particles, cfg.particles // cfg.keep_modes) - drawn[cluster]
            if missing > 0:
                members = np.flatnonzero(labels == cluster)
                extra.append(members[self._resample(self.weights[members] / mass[cluster], missing, self.rng)])
        if not extra:
            return indices, None
        indices = np.concatenate([indices, *extra])
        owner = labels[indices]
        weights = mass[owner] / np.bincount(owner, minlength=len(mass))[owner]
        return indices, weights / weights.sum()

    def estimate(self) -> Estimate:
        """The pose estimate (configured ``estimator``) and its covariance."""
        cfg = self.config
        return estimate_pose(self.particles, self.weights, cfg.estimator, cfg.cluster_xy, cfg.cluster_theta)
