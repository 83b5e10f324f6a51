"""The filter's configuration: the model selectors and every model's parameters, composed.

:class:`FilterConfig` holds a few top-level values (particle counts, seed, the three selectors
``sensor_model``, ``motion_model``, ``resampler``) and one parameter dataclass per section:
``ray_casting``, ``scan``, one section per registered sensor model (``beam``, ...) and motion
model (``odometry``, ``gaussian``), ``resampling``, ``initialization``, ``recovery``,
``estimate``, ``update`` and ``tempering``. As a mapping (a YAML file) it is the same nesting; files of the
earlier flat layout (``sigma_hit: 5``, ``odom_alpha1: 0.05``, ...) are read through
:data:`FLAT_KEYS`, their values meaning what they meant: that layout's beam table had 0.2 m cells
unless the file set ``metres_per_cell``, and its ``sigma_hit`` (cells) and ``lambda_short`` (per
cell) become the beam section's metres.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from localizer.core.casters import RayCasting
from localizer.core.estimate import EstimateParams
from localizer.core.initialization import InitParams
from localizer.core.landmarks import LandmarkParams
from localizer.core.motion import MOTION_MODELS, MotionNoise
from localizer.core.params import Params, convert, param
from localizer.core.recovery import RecoveryParams
from localizer.core.resampling import RESAMPLERS, ResamplingParams
from localizer.core.sensors import SENSOR_MODELS
from localizer.core.sensors.scan import ScanParams
from localizer.core.tempering import TemperingParams
from localizer.errors import LocalizerError


@dataclass(frozen=True)
class UpdateParams(Params):
    """When a scan updates the filter (AMCL update_min_d / update_min_a)."""

    section = "update"

    min_d: float = param(0.3, "sensor update only after moving this far since the last, metres")
    min_a: float = param(0.3, "... or turning this much, radians")

    def problems(self) -> list[str]:
        return [] if self.min_d >= 0 and self.min_a >= 0 else ["min_d and min_a must be >= 0"]

    def due(self, since_update: np.ndarray) -> bool:
        """Whether the robot moved enough: ``since_update`` (3,) is the odometry increment since
        the last update, ``relative(odom_at_last_update, odom_now)``; zero gates update on every scan."""
        dx, dy, dtheta = np.asarray(since_update, dtype=float).reshape(3)
        return bool(np.hypot(dx, dy) >= self.min_d or abs(dtheta) >= self.min_a)


#: The top-level values: name -> (default, documentation).
TOP_LEVEL: dict[str, tuple[Any, str]] = {
    "particles": (5000, "number of particles N (the fewest KLD-sampling keeps)"),
    "initial_particles_factor": (40.0, "a global initialization draws this many times particles, also KLD-sampling's cap (1 = fixed count)"),
    "seed": (0, "seed of the filter's random generator"),
    "sensor_model": ("beam", f"sensor model, one of {list(SENSOR_MODELS)} (its parameters: the section of that name)"),
    "motion_model": ("odometry", f"odometry noise model, one of {list(MOTION_MODELS)} (its parameters: the section of that name)"),
    "resampler": ("systematic", f"resampling scheme, one of {list(RESAMPLERS)}"),
}

#: Sections of one parameter class each: name -> class.
SECTIONS: dict[str, type[Params]] = {
    "ray_casting": RayCasting,
    "scan": ScanParams,
    **{name: entry.params for name, entry in SENSOR_MODELS.items()},
    "landmarks": LandmarkParams,
    **{name: cls for name, cls in MOTION_MODELS.items() if cls is not None},
    "resampling": ResamplingParams,
    "tempering": TemperingParams,
    "initialization": InitParams,
    "recovery": RecoveryParams,
    "estimate": EstimateParams,
    "update": UpdateParams,
}

#: Keys of the earlier flat layout -> (section, key); a section of "" is a top-level key.
FLAT_KEYS: dict[str, tuple[str, str]] = {
    "particles": ("", "particles"),
    "initial_particles_factor": ("", "initial_particles_factor"),
    "seed": ("", "seed"),
    "motion_model": ("", "motion_model"),
    "resampler": ("", "resampler"),
    "kld_epsilon": ("resampling", "kld_epsilon"),
    "kld_z": ("resampling", "kld_z"),
    "method": ("ray_casting", "method"),
    "theta_bins": ("ray_casting", "theta_bins"),
    "threads": ("ray_casting", "threads"),
    "max_range": ("scan", "max_range"),
    "beams": ("scan", "beams"),
    "beam_selection": ("scan", "beam_selection"),
    "drop_max_range": ("scan", "drop_max_range"),
    **{f"odom_alpha{i}": ("odometry", f"alpha{i}") for i in range(1, 5)},
    **{f"motion_{k}": ("gaussian", k) for k in ("sigma_x", "sigma_y", "sigma_theta", "k_trans", "k_rot")},
    **{k: ("beam", k) for k in (
        "table_width", "sigma_hit", "alpha_hit", "alpha_short", "alpha_max", "alpha_rand", "short_model",
        "lambda_short", "metres_per_cell", "squash",
    )},  # fmt: skip
    "resample_threshold": ("resampling", "threshold"),
    "keep_modes": ("resampling", "keep_modes"),
    "mode_particles": ("resampling", "mode_particles"),
    "mode_log_floor": ("resampling", "mode_log_floor"),
    "init_sigma_xy": ("initialization", "sigma_xy"),
    "init_sigma_theta": ("initialization", "sigma_theta"),
    "init_clearance": ("initialization", "clearance"),
    "recovery_alpha_slow": ("recovery", "alpha_slow"),
    "recovery_alpha_fast": ("recovery", "alpha_fast"),
    "estimator": ("estimate", "estimator"),
    "cluster_xy": ("estimate", "cluster_xy"),
    "cluster_theta": ("estimate", "cluster_theta"),
    "update_min_d": ("update", "min_d"),
    "update_min_a": ("update", "min_a"),
}


#: The flat layout's metres per beam-table cell when a file set none.
FLAT_METRES_PER_CELL = 0.2


def _flat_beam(values: dict[str, Any], nested: Mapping[str, Any]) -> dict[str, Any]:
    """The flat layout's beam keys in the beam section's units: ``sigma_hit`` in table cells
    times the metres per cell (the beam section's ``nested`` value, else the flat one), and
    ``lambda_short`` per cell divided by them; a file that set any of the cell-valued keys (these
    two, ``table_width``) and no ``metres_per_cell`` had :data:`FLAT_METRES_PER_CELL`."""
    if not values.keys() & {"sigma_hit", "lambda_short", "table_width"}:
        return values
    out = dict(values)
    out.setdefault("metres_per_cell", FLAT_METRES_PER_CELL)
    metres_per_cell = convert("metres_per_cell", nested.get("metres_per_cell", out["metres_per_cell"]), 0.0)
    in_cells = [key for key in ("sigma_hit", "lambda_short") if key in out]
    if in_cells and not metres_per_cell > 0:
        raise LocalizerError(
            f"the flat layout's {' and '.join(in_cells)} are in table cells, which metres_per_cell "
            f"{metres_per_cell} (the map's resolution, or invalid) leaves unknown here: set metres_per_cell > 0, "
            "or write them in metres in the beam section (beam: {sigma_hit: ..., lambda_short: ...})"
        )
    if "sigma_hit" in out:
        out["sigma_hit"] = convert("sigma_hit", out["sigma_hit"], 0.0) * metres_per_cell
    if "lambda_short" in out:
        out["lambda_short"] = convert("lambda_short", out["lambda_short"], 0.0) / metres_per_cell
    return out


def _default_sections() -> dict[str, Params]:
    return {name: cls() for name, cls in SECTIONS.items()}


@dataclass(frozen=True)
class FilterConfig:
    """Every parameter of the filter, with its default.

    Attributes
    ----------
    particles, initial_particles_factor, seed, sensor_model, motion_model, resampler
        The top-level values (:data:`TOP_LEVEL`).
    sections : dict of str to Params
        One parameter dataclass per section of :data:`SECTIONS`; read them as attributes
        (``config.resampling.threshold``, ``config.beam.sigma_hit``).
    """

    particles: int = TOP_LEVEL["particles"][0]
    initial_particles_factor: float = TOP_LEVEL["initial_particles_factor"][0]
    seed: int = TOP_LEVEL["seed"][0]
    sensor_model: str = TOP_LEVEL["sensor_model"][0]
    motion_model: str = TOP_LEVEL["motion_model"][0]
    resampler: str = TOP_LEVEL["resampler"][0]
    sections: Mapping[str, Params] = field(default_factory=_default_sections)

    def __post_init__(self) -> None:
        sections = {**_default_sections(), **self.sections}
        for name, value in sections.items():
            if name not in SECTIONS or type(value) is not SECTIONS[name]:
                raise LocalizerError(f"bad filter configuration: section {name!r} must be a {SECTIONS.get(name, Params).__name__}")
        object.__setattr__(self, "sections", sections)
        checks = [
            (self.particles >= 1, "particles must be >= 1"),
            (self.initial_particles_factor >= 1, "initial_particles_factor must be >= 1"),
            (self.sensor_model in SENSOR_MODELS, f"sensor_model must be one of {list(SENSOR_MODELS)}"),
            (self.motion_model in MOTION_MODELS, f"motion_model must be one of {list(MOTION_MODELS)}"),
            (self.resampler in RESAMPLERS, f"resampler must be one of {list(RESAMPLERS)}"),
        ]
        for ok, message in checks:
            if not ok:
                raise LocalizerError(f"bad filter configuration: {message}")

    def __getattr__(self, name: str) -> Any:
        sections = self.__dict__.get("sections", {})
        if name in sections:
            return sections[name]
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    @property
    def sensor(self) -> Params:
        """The parameters of the selected sensor model."""
        return self.sections[self.sensor_model]

    @property
    def motion(self) -> MotionNoise | None:
        """The selected motion noise model (its parameters), None for "none"."""
        return None if MOTION_MODELS[self.motion_model] is None else self.sections[self.motion_model]  # type: ignore[return-value]

    @property
    def max_particles(self) -> int:
        """The largest particle count: a global initialization's, KLD-sampling's cap."""
        return max(self.particles, int(round(self.particles * self.initial_particles_factor)))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "FilterConfig":
        """Config from a nested mapping (:meth:`to_dict`'s layout, any subset) or a flat one
        (:data:`FLAT_KEYS`), or a mix; missing values take the default.

        Raises
        ------
        LocalizerError
            Naming any unknown key, or a value of the wrong type or out of range.
        """
        top: dict[str, Any] = {}
        nested: dict[str, dict[str, Any]] = {}
        flat: dict[str, dict[str, Any]] = {}
        unknown = []
        for key, value in values.items():
            if key in SECTIONS and isinstance(value, dict):
                nested.setdefault(key, {}).update(value)
            elif key in TOP_LEVEL:
                top[key] = convert(key, value, TOP_LEVEL[key][0])
            elif key == "deterministic":  # flat layout: the motion model without noise
                if convert(key, value, False):
                    top["motion_model"] = "none"
            elif key in FLAT_KEYS:
                section, name = FLAT_KEYS[key]
                flat.setdefault(section, {})[name] = value
            else:
                unknown.append(str(key))
        if unknown:
            raise LocalizerError(f"unknown filter parameter(s): {', '.join(sorted(unknown))}")
        if "beam" in flat:
            flat["beam"] = _flat_beam(flat["beam"], nested.get("beam", {}))
        for section, values in flat.items():  # a nested value of the same key wins
            nested[section] = {**values, **nested.get(section, {})}
        sections = {name: SECTIONS[name].from_dict(section, name) for name, section in nested.items()}
        return cls(**top, sections=sections)

    def to_dict(self) -> dict[str, Any]:
        """The nested mapping :meth:`from_dict` reads: top-level values, then one mapping per section."""
        return {**{name: getattr(self, name) for name in TOP_LEVEL}, **{n: p.to_dict() for n, p in self.sections.items()}}

    def updated(self, changes: Mapping[str, Any]) -> "FilterConfig":
        """A copy with some values changed (validated): keys as :meth:`from_dict` takes them, or
        dotted (``"resampling.threshold"``)."""
        values = self.to_dict()
        for key, value in changes.items():
            section, dot, name = str(key).partition(".")
            if dot:
                if section not in SECTIONS:
                    raise LocalizerError(f"unknown filter section {section!r} in {key!r}")
                values[section] = {**values[section], name: value}
            elif key in SECTIONS and isinstance(value, dict):
                values[key] = {**values[key], **value}
            else:
                values[key] = value
        return type(self).from_dict(values)

    @classmethod
    def documentation(cls) -> dict[str, str]:
        """One-line description of every value: top-level names, and ``section.name``."""
        docs = {name: doc for name, (_, doc) in TOP_LEVEL.items()}
        for section, params in SECTIONS.items():
            docs.update({f"{section}.{name}": doc for name, doc in params.documentation().items()})
        return docs

