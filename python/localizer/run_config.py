"""The configuration of a replay as a YAML file: the filter, the laser of CMU logs, convergence.

The file is sectioned as the models are (:mod:`localizer.core.config`): a few top-level values
(particles, seed, the ``sensor_model`` / ``motion_model`` / ``resampler`` selectors), then one
mapping per model or concern (``ray_casting:``, ``scan:``, ``beam:``, ``odometry:``, ...), then
``laser:`` (the laser of logs that do not describe it, CMU logs) and ``convergence:``.
``localizer config`` prints it with every default and a comment per parameter; ``localizer run
--config FILE`` reads such a file back (any subset of the keys; the rest take their defaults).
Files of the earlier flat layout (``sigma_hit: 5.0``, ``laser_beams: 180``, ...) are read too.

``profile: NAME`` (or ``localizer run --profile NAME``) starts from a shipped configuration file,
``localizer/profiles/NAME.yaml``, instead of the defaults: the file's other keys, and the flags,
override it. Profiles hold what one robot or map needs and others must not inherit
(``cmu-wean``: the wide hit model the Wean map's misfit needs).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from localizer.core.config import FLAT_KEYS, SECTIONS, TOP_LEVEL, FilterConfig
from localizer.core.params import Params
from localizer.errors import LocalizerError
from localizer.io.image_map import ImageMap
from localizer.io.records import LaserLayout
from localizer.io.yaml_file import read_yaml
from localizer.convergence import Convergence

#: The sections besides the filter's.
RUN_SECTIONS: dict[str, type[Params]] = {"laser": LaserLayout, "convergence": Convergence, "map": ImageMap}

#: Keys of the earlier flat layout outside the filter -> (section, key).
RUN_FLAT_KEYS: dict[str, tuple[str, str]] = {
    "laser_beams": ("laser", "beams"),
    "laser_fov": ("laser", "fov"),
    "laser_max_range": ("laser", "max_range"),
    "laser_offset": ("laser", "offset"),
    "converged_position_std": ("convergence", "position_std"),
    "converged_heading_std": ("convergence", "heading_std"),
    "converged_min_weight": ("convergence", "min_weight"),
}


def profiles() -> list[str]:
    """The names of the shipped profiles (``localizer/profiles/*.yaml``)."""
    folder = importlib.resources.files("localizer") / "profiles"
    return sorted(f.name.removesuffix(".yaml") for f in folder.iterdir() if f.name.endswith(".yaml"))


def profile_values(name: str) -> dict[str, Any]:
    """The mapping of a shipped profile.

    Raises
    ------
    LocalizerError
        For an unknown name (listing the known ones).
    """
    if not isinstance(name, str) or name not in profiles():
        raise LocalizerError(f"unknown profile {name!r}; the profiles are: {', '.join(profiles())}")
    text = (importlib.resources.files("localizer") / "profiles" / f"{name}.yaml").read_text(encoding="utf-8")
    return yaml.safe_load(text) or {}


def _over(base: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """``values`` over ``base``, section mappings merged key by key."""
    merged = dict(base)
    for key, value in values.items():
        both = isinstance(value, dict) and isinstance(merged.get(key), dict)
        merged[key] = {**merged[key], **value} if both else value
    return merged


@dataclass(frozen=True)
class RunConfig:
    """Everything a replay reads besides its inputs.

    Attributes
    ----------
    filter : FilterConfig
    laser : LaserLayout
        The laser of CMU-format logs (the files do not say which laser took them).
    convergence : Convergence
    map : ImageMap
        The resolution, origin and thresholds of a plain image map (others state their own).
    profile : str or None
        The shipped profile the values started from (:func:`profile_values`), if any.
    """

    filter: FilterConfig = field(default_factory=FilterConfig)
    laser: LaserLayout = LaserLayout()
    convergence: Convergence = Convergence()
    map: ImageMap = ImageMap()
    profile: str | None = None

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "RunConfig":
        """From a nested mapping (:meth:`to_dict`'s layout, any subset), a flat one, or a mix; with
        ``profile: NAME``, over that profile's values instead of the defaults.

        Raises
        ------
        LocalizerError
            Naming unknown keys, bad values and an unknown profile.
        """
        values = dict(values)
        profile = values.pop("profile", None)
        if profile is not None:
            values = _over(profile_values(profile), values)
        known = {*TOP_LEVEL, *SECTIONS, *FLAT_KEYS, "deterministic", *RUN_SECTIONS, *RUN_FLAT_KEYS}
        unknown = sorted(str(k) for k in set(values) - known)
        if unknown:
            raise LocalizerError(
                f"unknown configuration key(s): {', '.join(unknown)} (`localizer config` lists them all)"
            )
        run: dict[str, dict[str, Any]] = {name: {} for name in RUN_SECTIONS}
        filter_values = {}
        for key, value in values.items():
            if key in RUN_SECTIONS:
                if not isinstance(value, dict):
                    raise LocalizerError(f"{key}: expected a mapping of 'key: value' lines, got {value!r}")
                run[key].update(value)
            elif key in RUN_FLAT_KEYS:
                section, name = RUN_FLAT_KEYS[key]
                run[section][name] = value
            else:
                filter_values[key] = value
        return cls(
            FilterConfig.from_dict(filter_values),
            LaserLayout.from_dict(run["laser"]),
            Convergence.from_dict(run["convergence"]),
            ImageMap.from_dict(run["map"]),
            profile,
        )

    def to_dict(self) -> dict[str, Any]:
        """The nested mapping :meth:`from_dict` reads (every value; the profile's name for the record)."""
        values = {**self.filter.to_dict(), **{name: getattr(self, name).to_dict() for name in RUN_SECTIONS}}
        return values if self.profile is None else {"profile": self.profile, **values}

    @classmethod
    def documentation(cls) -> dict[str, str]:
        """One-line description of every value: top-level names, and ``section.name``."""
        docs = FilterConfig.documentation()
        for section, params in RUN_SECTIONS.items():
            docs.update({f"{section}.{name}": doc for name, doc in params.documentation().items()})
        return docs

    def with_filter(self, **changes: Any) -> "RunConfig":
        """A copy with some filter values changed (validated; keys as :meth:`FilterConfig.updated` takes)."""
        return dataclasses.replace(self, filter=self.filter.updated(changes))

    def with_map(self, **changes: Any) -> "RunConfig":
        """A copy with some ``map:`` values changed (validated)."""
        return dataclasses.replace(self, map=ImageMap.from_dict({**self.map.to_dict(), **changes}))


def _yaml_value(value: Any) -> str:
    """One value in YAML flow style (``[0.25, 0.0, 0.0]``, ``null``, ``rm``)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1_000_000)
    return text.removesuffix("\n...\n").strip()


def _title(params: type[Params]) -> str:
    """A section's heading: the first line of its class docstring, and where the class lives."""
    doc = (params.__doc__ or "").strip().splitlines()[0].rstrip(".")
    return f"{doc} ({params.__module__}.{params.__qualname__})"


def config_text(config: RunConfig | None = None) -> str:
    """The configuration as commented YAML, every parameter on its own line."""
    config = config if config is not None else RunConfig()
    values = config.to_dict()
    lines = [
        "# localizer configuration (YAML). `localizer run --config FILE` reads it back;",
        "# any key may be left out (it keeps its default); command-line flags override the file.",
        "",
    ]
    docs = RunConfig.documentation()
    start = f"profile: {config.profile}" if config.profile is not None else "# profile: NAME"
    lines.append(f"{start}  # start from a shipped profile, one of {profiles()} (the keys below override it)")
    lines += [f"{key}: {_yaml_value(values[key])}  # {docs[key]}" for key in TOP_LEVEL]
    for name, params in {**SECTIONS, **RUN_SECTIONS}.items():
        lines += ["", f"# --- {_title(params)}", f"{name}:"]
        lines += [f"  {key}: {_yaml_value(value)}  # {docs[f'{name}.{key}']}" for key, value in values[name].items()]
    return "\n".join(lines) + "\n"


def load_config(path: str | Path | None, profile: str | None = None, flags: dict[str, Any] | None = None) -> RunConfig:
    """Read a configuration file written like :func:`config_text` (YAML mapping).

    A command's configuration in the order every command takes it: the defaults (or the
    profile), then the file, then the command line's ``flags``.

    Parameters
    ----------
    path : path or None
        The file; None: the defaults (or ``profile``'s values).
    profile : str, optional
        Start from this profile instead of the file's ``profile:`` (``--profile`` over ``--config``).
    flags : dict, optional
        Filter values over the file's (keys as :meth:`FilterConfig.updated` takes); a value of
        None is a flag not given.

    Raises
    ------
    LocalizerError
        For a missing file, invalid YAML (with its line), a non-mapping, unknown keys, bad values.
    """
    given = {key: value for key, value in (flags or {}).items() if value is not None}
    return _read_config(path, profile).with_filter(**given)


def _read_config(path: str | Path | None, profile: str | None) -> RunConfig:
    """The file's configuration (or the defaults, or the profile's) over the profile, if given."""
    if path is None:
        return RunConfig.from_dict({} if profile is None else {"profile": profile})
    path = Path(path)
    values = read_yaml(path, "configuration")
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise LocalizerError(f"{path}: a configuration is a mapping of 'key: value' lines")
    if profile is not None:
        values["profile"] = profile
    try:
        return RunConfig.from_dict(values)
    except LocalizerError as error:
        raise LocalizerError(f"{path}: {error}") from None
