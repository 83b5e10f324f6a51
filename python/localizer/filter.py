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

from localizer.casters import METHODS, make_caster
from localizer.errors import LocalizerError
from localizer.estimate import ESTIMATORS, Estimate, estimate_pose
from localizer.maps import Map
from localizer.motion_model import GaussianNoise, MotionNoise, OdometryNoise, sample_motion, wrap_angle
from localizer.resampling import RESAMPLERS, effective_sample_size, resampler, should_resample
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
    particles: int = _param(5000, "number of particles N")
    method: str = _param("rm", f"ray-casting method, one of {list(METHODS)}")
    max_range: float = _param(20.0, "ray-casting range cap, metres (readings beyond count as max range)")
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
    table_width: int = _param(201, "beam model table size W (cells 0..W-1, z_max = W-1)")
    sigma_hit: float = _param(6.0, "std of the hit Gaussian, table cells (6 = 0.6 m on the 10 cm Wean map)")
    alpha_hit: float = _param(0.74, "mixture weight of hits")
    alpha_short: float = _param(0.07, "mixture weight of short readings")
    alpha_max: float = _param(0.07, "mixture weight of max-range readings")
    alpha_rand: float = _param(0.12, "mixture weight of random readings")
    short_model: str = _param("linear", f"short-reading model, one of {list(SHORT_MODELS)}")
    lambda_short: float = _param(0.05, "rate of the exponential short model, per table cell")
    metres_per_cell: float = _param(0.0, "metres per table cell; 0 = the map resolution")
    squash: float = _param(0.1, "exponent on each beam's likelihood (overconfidence guard; chosen on the Wean logs)")
    beams: int = _param(30, "beams used per scan, 0 = all")
    beam_selection: str = _param("even", f"how beams are picked, one of {list(BEAM_SELECTIONS)}")
    drop_max_range: bool = _param(False, "ignore readings >= max_range instead of scoring them")
    laser_offset: tuple[float, float, float] = _param((0.25, 0.0, 0.0), "laser pose (x, y, theta) in the robot frame, m, rad (the CMU robot's)")
    # --- resampling (Probabilistic Robotics 4.3.4)
    resampler: str = _param("systematic", f"resampling scheme, one of {list(RESAMPLERS)}")
    resample_threshold: float = _param(0.5, "resample when ESS < threshold * N (1.0 = always)")
    # --- initialization, estimate, update gates
    init_sigma_xy: float = _param(0.5, "std of x and y around an initial pose, metres")
    init_sigma_theta: float = _param(0.4, "std of the heading around an initial pose, radians")
    estimator: str = _param("cluster", f"pose estimate, one of {list(ESTIMATORS)}")
    cluster_xy: float = _param(0.5, "cluster bucket size in x and y, metres")
    cluster_theta: float = _param(float(np.deg2rad(10.0)), "cluster bucket size in heading, radians")
    update_min_d: float = _param(0.3, "sensor update only after moving this far since the last, metres")
    update_min_a: float = _param(0.3, "... or turning this much, radians")

    def __post_init__(self) -> None:
        object.__setattr__(self, "laser_offset", tuple(float(v) for v in self.laser_offset))
        checks = [
            (self.particles >= 1, "particles must be >= 1"),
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
        ]
        nonnegative = [
            "odom_alpha1", "odom_alpha2", "odom_alpha3", "odom_alpha4", "motion_sigma_x", "motion_sigma_y",
            "motion_sigma_theta", "motion_k_trans", "motion_k_rot", "init_sigma_xy", "init_sigma_theta",
            "update_min_d", "update_min_a",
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
        self._log_weights = np.empty(n)
        self._free_cells: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of particles."""
        return self.config.particles

    def _set(self, particles: np.ndarray) -> None:
        particles[:, 2] = wrap_angle(particles[:, 2])
        self.particles = particles
        self.weights = np.full(self.n, 1.0 / self.n)
        self.ess = float(self.n)

    def initialize_global(self) -> None:
        """Particles uniform over the map's free space (position uniform in free cells, any heading)."""
        if self._free_cells is None:
            self._free_cells = np.flatnonzero(self.map.free)
            if len(self._free_cells) == 0:
                raise LocalizerError("the map has no free cell to put particles in")
        cells = self._free_cells[self.rng.integers(len(self._free_cells), size=self.n)]
        rows, cols = np.divmod(cells, self.map.shape[1])
        uv = np.stack([cols, rows], axis=-1) + self.rng.random((self.n, 2))
        xy = self.map.cell_to_world(uv)
        self._set(np.column_stack([xy, self.rng.uniform(-np.pi, np.pi, self.n)]))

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
        log_w = self.sensor_model.weights(self.particles, ranges, angles, out=self._log_weights)
        with np.errstate(divide="ignore"):
            log_w += np.log(self.weights)  # weights carry over when the last update did not resample
        log_w[np.isnan(log_w)] = -np.inf
        best = log_w.max()
        if not np.isfinite(best):
            self.weight_resets += 1
            self.weights = np.full(self.n, 1.0 / self.n)
        else:
            weights = np.exp(log_w - best)
            self.weights = weights / weights.sum()
        self.ess = effective_sample_size(self.weights)
        if should_resample(self.ess, self.n, self.config.resample_threshold):
            self.resample()

    def resample(self) -> None:
        """Draw a new, equally weighted particle set with the configured resampler."""
        index = self._resample(self.weights, self.n, self.rng)
        self.particles = self.particles[index]
        self.weights = np.full(self.n, 1.0 / self.n)
        self.resamples += 1

    def estimate(self) -> Estimate:
        """The pose estimate (configured ``estimator``) and its covariance."""
        cfg = self.config
        return estimate_pose(self.particles, self.weights, cfg.estimator, cfg.cluster_xy, cfg.cluster_theta)
