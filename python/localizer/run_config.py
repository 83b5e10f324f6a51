"""The configuration of a log replay: filter, laser and convergence parameters, as a YAML file.

One flat mapping of parameter names to values: the keys of :class:`~localizer.filter.FilterConfig`,
then the laser layout of the log (``laser_*``, besides the filter's ``laser_offset``), then the
convergence test (``converged_*``). ``localizer config`` prints it with every default and a
comment per parameter; ``localizer run --config FILE`` reads such a file back (any subset of the
keys; the rest take their defaults).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from localizer.errors import LocalizerError
from localizer.filter import FilterConfig
from localizer.logs import CMU_LASER, LaserLayout
from localizer.replay import Convergence

# Run-level keys: name -> (default, comment). The laser defaults are the CMU robot's.
LASER_KEYS: dict[str, tuple[Any, str]] = {
    "laser_beams": (CMU_LASER.beams, "readings per scan in the log"),
    "laser_fov": (CMU_LASER.fov, "field of view, radians; beam k at -fov/2 + k fov/beams"),
    "laser_max_range": (CMU_LASER.max_range, "saturation: readings at or above it hit nothing, metres"),
}
CONVERGENCE_KEYS: dict[str, tuple[Any, str]] = {
    "converged_position_std": (Convergence().position_std, "converged when the estimate's x-y std is below, metres"),
    "converged_heading_std": (Convergence().heading_std, "... and its heading std below, radians"),
    "converged_min_weight": (Convergence().min_weight, "... and its cluster holds this share of the weight"),
}


@dataclass(frozen=True)
class RunConfig:
    """Everything a replay reads besides its inputs.

    Attributes
    ----------
    filter : FilterConfig
    laser : LaserLayout
        The log's laser (its offset is ``filter.laser_offset``).
    convergence : Convergence
    """

    filter: FilterConfig = field(default_factory=FilterConfig)
    laser: LaserLayout = CMU_LASER
    convergence: Convergence = Convergence()

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "RunConfig":
        """From a flat mapping (a subset of :meth:`to_dict`'s keys).

        Raises
        ------
        LocalizerError
            Naming unknown keys and bad values.
        """
        filter_keys = set(FilterConfig.documentation())
        unknown = sorted(set(values) - filter_keys - set(LASER_KEYS) - set(CONVERGENCE_KEYS))
        if unknown:
            raise LocalizerError(
                f"unknown configuration key(s): {', '.join(map(str, unknown))} (`localizer config` lists them all)"
            )
        filter_config = FilterConfig.from_dict({k: v for k, v in values.items() if k in filter_keys})
        run = {k: _number(k, values.get(k, default), default) for k, (default, _) in {**LASER_KEYS, **CONVERGENCE_KEYS}.items()}
        if run["laser_beams"] < 1 or not run["laser_fov"] > 0 or not run["laser_max_range"] > 0:
            raise LocalizerError("bad configuration: laser_beams must be >= 1, laser_fov and laser_max_range > 0")
        if not (run["converged_position_std"] > 0 and run["converged_heading_std"] > 0 and 0 <= run["converged_min_weight"] <= 1):
            raise LocalizerError("bad configuration: converged_*_std must be > 0 and converged_min_weight in [0, 1]")
        laser = LaserLayout(run["laser_beams"], run["laser_fov"], filter_config.laser_offset, run["laser_max_range"])
        convergence = Convergence(run["converged_position_std"], run["converged_heading_std"], run["converged_min_weight"])
        return cls(filter_config, laser, convergence)

    def to_dict(self) -> dict[str, Any]:
        """The flat mapping :meth:`from_dict` reads."""
        return {
            **self.filter.to_dict(),
            "laser_beams": self.laser.beams,
            "laser_fov": self.laser.fov,
            "laser_max_range": self.laser.max_range,
            "converged_position_std": self.convergence.position_std,
            "converged_heading_std": self.convergence.heading_std,
            "converged_min_weight": self.convergence.min_weight,
        }

    def with_filter(self, **changes: Any) -> "RunConfig":
        """A copy with some filter parameters changed (validated; the laser follows laser_offset)."""
        values = {**self.filter.to_dict(), **changes}
        filter_config = FilterConfig.from_dict(values)
        return dataclasses.replace(self, filter=filter_config, laser=dataclasses.replace(self.laser, offset=filter_config.laser_offset))


def _number(name: str, value: Any, default: Any) -> Any:
    """``value`` as the type of ``default`` (int or float), or a LocalizerError naming ``name``."""
    try:
        if isinstance(value, bool):
            raise TypeError
        if isinstance(default, int):
            if float(value) != int(value):
                raise TypeError
            return int(value)
        number = float(value)
        if not math.isfinite(number):
            raise TypeError
        return number
    except (TypeError, ValueError):
        raise LocalizerError(f"configuration key {name}: bad value {value!r}") from None


def _yaml_value(value: Any) -> str:
    """One value in YAML flow style (``[0.25, 0.0, 0.0]``, ``null``, ``rm``)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1_000_000)
    return text.removesuffix("\n...\n").strip()


def config_text(config: RunConfig | None = None) -> str:
    """The configuration as commented YAML, every parameter on its own line."""
    config = config if config is not None else RunConfig()
    values = config.to_dict()
    comments = {
        **FilterConfig.documentation(),
        **{k: c for k, (_, c) in LASER_KEYS.items()},
        **{k: c for k, (_, c) in CONVERGENCE_KEYS.items()},
    }
    sections = [
        ("filter (localizer.filter.FilterConfig)", list(FilterConfig.documentation())),
        ("laser of the log (its pose on the robot is laser_offset above)", list(LASER_KEYS)),
        ("convergence test (reported in summary.json)", list(CONVERGENCE_KEYS)),
    ]
    lines = [
        "# localizer configuration (YAML). `localizer run --config FILE` reads it back;",
        "# any key may be left out (it keeps its default); command-line flags override the file.",
    ]
    for title, keys in sections:
        lines.append(f"\n# --- {title}")
        lines += [f"{key}: {_yaml_value(values[key])}  # {comments[key]}" for key in keys]
    return "\n".join(lines) + "\n"


def load_config(path: str | Path) -> RunConfig:
    """Read a configuration file written like :func:`config_text` (YAML mapping).

    Raises
    ------
    LocalizerError
        For a missing file, invalid YAML (with its line), a non-mapping, unknown keys, bad values.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise LocalizerError(f"{path}: no such configuration file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise LocalizerError(f"{path}: cannot read configuration: {error}") from None
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        problem = getattr(error, "problem", None) or str(error)
        raise LocalizerError(f"{where}: not valid YAML: {problem}") from None
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise LocalizerError(f"{path}: a configuration is a mapping of 'key: value' lines")
    try:
        return RunConfig.from_dict(values)
    except LocalizerError as error:
        raise LocalizerError(f"{path}: {error}") from None
